<?xml version="1.0" encoding="UTF-8"?>
<!-- Hand-written, in the style of another exporting tool: vendor annotations,
     source file lists and variable annotations that the harness must skip. -->
<fmiModelDescription
  fmiVersion="2.0"
  modelName="Dahlquist"
  guid="{6f3b2a1e-0d4c-4b8e-9a57-2c1d0e9f8a11}"
  description="Dahlquist test equation x' = -k x with explicit Euler inside doStep"
  generationTool="OtherTool 3.1 (hand-written C test FMU)"
  generationDateAndTime="2024-01-01T00:00:00Z"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <CoSimulation
    modelIdentifier="dahlquist"
    canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    canNotUseMemoryManagementFunctions="false">
    <SourceFiles>
      <File name="dahlquist.c"/>
    </SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
    <Unit name="1/s"><BaseUnit s="-1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="Steps"/>
    <Category name="logStatusError" description="Errors"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.1"/>
  <VendorAnnotations>
    <Tool name="OtherTool">
      <Settings solver="explicitEuler" fixedStep="true"/>
    </Tool>
  </VendorAnnotations>
  <ModelVariables>
    <!-- 1 -->
    <ScalarVariable name="x" valueReference="0" description="the state, as output" causality="output" variability="continuous" initial="calculated">
      <Real/>
      <Annotations>
        <Tool name="OtherTool"><Display plot="true"/></Tool>
      </Annotations>
    </ScalarVariable>
    <!-- 2 -->
    <ScalarVariable name="k" valueReference="1" description="decay rate" causality="parameter" variability="tunable">
      <Real unit="1/s" start="1"/>
    </ScalarVariable>
    <!-- 3 -->
    <ScalarVariable name="x0" valueReference="2" description="initial value of x" causality="parameter" variability="fixed">
      <Real start="1"/>
    </ScalarVariable>
    <!-- 4 -->
    <ScalarVariable name="h_int" valueReference="3" description="internal Euler step" causality="parameter" variability="fixed">
      <Real unit="s" min="0" start="0.01"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="1" dependencies="3"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
