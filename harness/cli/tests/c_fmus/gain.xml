<?xml version="1.0" encoding="UTF-8"?>
<!-- Hand-written, in the style of another exporting tool. -->
<fmiModelDescription fmiVersion="2.0" modelName="Gain" guid="{3c1f5e2a-7b4d-4e8a-9c61-0d2e4f6a8b13}"
  description="y = k u + c + r t, direct feedthrough" generationTool="OtherTool 3.1 (hand-written C test FMU)"
  variableNamingConvention="flat">
  <CoSimulation modelIdentifier="gain" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true" canInterpolateInputs="false">
    <SourceFiles><File name="gain.c"/></SourceFiles>
  </CoSimulation>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous" description="input">
      <Real start="0"/>
    </ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output" variability="continuous" initial="calculated" description="output k u + c + r t">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="k" valueReference="2" causality="parameter" variability="tunable" description="gain">
      <Real start="1"/>
    </ScalarVariable>
    <ScalarVariable name="c" valueReference="3" causality="parameter" variability="tunable" description="offset">
      <Real start="0"/>
    </ScalarVariable>
    <ScalarVariable name="r" valueReference="4" causality="parameter" variability="tunable" description="rate of the offset [1/s]">
      <Real start="0"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies="1"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="2"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
