<?xml version="1.0" encoding="UTF-8"?>
<!-- Hand-written, in the style of another exporting tool. -->
<fmiModelDescription fmiVersion="2.0" modelName="Feedthrough" guid="{0b5d7c2e-1f8a-4c3b-8e6d-9a4f2b1c0d77}"
  description="Each output is its input" generationTool="OtherTool 3.1 (hand-written C test FMU)"
  variableNamingConvention="structured">
  <CoSimulation modelIdentifier="feedthrough" canHandleVariableCommunicationStepSize="true">
    <SourceFiles><File name="feedthrough.c"/></SourceFiles>
  </CoSimulation>
  <DefaultExperiment startTime="0" stopTime="2" stepSize="0.5"/>
  <VendorAnnotations>
    <Tool name="OtherTool"><Layout x="1" y="2"/></Tool>
  </VendorAnnotations>
  <ModelVariables>
    <ScalarVariable name="real_in" valueReference="0" causality="input" variability="continuous" description="Real input">
      <Real start="0"/>
    </ScalarVariable>
    <ScalarVariable name="real_out" valueReference="1" causality="output" variability="continuous" initial="calculated" description="Real output = real_in">
      <Real/>
      <Annotations><Tool name="OtherTool"><Display color="red"/></Tool></Annotations>
    </ScalarVariable>
    <ScalarVariable name="int_in" valueReference="0" causality="input" variability="discrete">
      <Integer start="0"/>
    </ScalarVariable>
    <ScalarVariable name="int_out" valueReference="1" causality="output" variability="discrete" initial="calculated">
      <Integer/>
    </ScalarVariable>
    <ScalarVariable name="bool_in" valueReference="0" causality="input" variability="discrete">
      <Boolean start="false"/>
    </ScalarVariable>
    <ScalarVariable name="bool_out" valueReference="1" causality="output" variability="discrete" initial="calculated">
      <Boolean/>
    </ScalarVariable>
    <ScalarVariable name="string_in" valueReference="0" causality="input" variability="discrete">
      <String start=""/>
    </ScalarVariable>
    <ScalarVariable name="string_out" valueReference="1" causality="output" variability="discrete" initial="calculated">
      <String/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies="1" dependenciesKind="dependent"/>
      <Unknown index="4" dependencies="3" dependenciesKind="dependent"/>
      <Unknown index="6" dependencies="5" dependenciesKind="dependent"/>
      <Unknown index="8" dependencies="7" dependenciesKind="dependent"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="2" dependencies="1"/>
      <Unknown index="4" dependencies="3"/>
      <Unknown index="6" dependencies="5"/>
      <Unknown index="8" dependencies="7"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
