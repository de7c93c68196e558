<?xml version="1.0" encoding="UTF-8"?>
<!-- Hand-written, in the style of another exporting tool. -->
<fmiModelDescription fmiVersion="2.0" modelName="Lag" guid="{8e2d4a6c-1b3f-4d5e-a7c9-2f4b6d8e0a35}"
  description="first-order lag with explicit Euler inside doStep; fmi2Discard above h_max" generationTool="OtherTool 3.1 (hand-written C test FMU)"
  variableNamingConvention="flat">
  <CoSimulation modelIdentifier="lag" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true" canInterpolateInputs="false">
    <SourceFiles><File name="lag.c"/></SourceFiles>
  </CoSimulation>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous" description="input">
      <Real start="0"/>
    </ScalarVariable>
    <ScalarVariable name="x" valueReference="1" causality="output" variability="continuous" initial="calculated" description="state">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="tau" valueReference="2" causality="parameter" variability="tunable" description="time constant [s]">
      <Real start="1"/>
    </ScalarVariable>
    <ScalarVariable name="x0" valueReference="3" causality="parameter" variability="fixed" description="initial state">
      <Real start="0"/>
    </ScalarVariable>
    <ScalarVariable name="h_int" valueReference="4" causality="parameter" variability="fixed" description="internal Euler step [s]">
      <Real start="0.01"/>
    </ScalarVariable>
    <ScalarVariable name="h_max" valueReference="5" causality="parameter" variability="fixed" description="largest communication step accepted [s]">
      <Real start="1e300"/>
    </ScalarVariable>
    <ScalarVariable name="t_strict" valueReference="6" causality="parameter" variability="fixed" description="steps starting before this time are accepted whatever their size [s]">
      <Real start="0"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="2"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
