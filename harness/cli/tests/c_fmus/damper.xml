<?xml version="1.0" encoding="UTF-8"?>
<!-- Hand-written, in the style of another exporting tool. -->
<fmiModelDescription fmiVersion="2.0" modelName="Damper" guid="{9b1d3f5a-7c2e-4b8d-a0f6-3e5c7a9b1d46}"
  description="Maxwell damper: velocity in, force out" generationTool="OtherTool 3.1 (hand-written C test FMU)"
  variableNamingConvention="flat">
  <CoSimulation modelIdentifier="damper" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true" canInterpolateInputs="false">
    <SourceFiles><File name="damper.c"/></SourceFiles>
  </CoSimulation>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>
  <ModelVariables>
    <ScalarVariable name="v" valueReference="0" causality="input" variability="continuous" description="velocity [m/s]">
      <Real start="0"/>
    </ScalarVariable>
    <ScalarVariable name="F" valueReference="1" causality="output" variability="continuous" initial="calculated" description="force on the attached body [N]">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="E_in" valueReference="2" causality="output" variability="continuous" initial="calculated" description="energy taken in (-F v) [J]">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="E_st" valueReference="3" causality="output" variability="continuous" initial="calculated" description="energy in the series spring [J]">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="E_dis" valueReference="4" causality="output" variability="continuous" initial="calculated" description="energy dissipated [J]">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="d" valueReference="5" causality="parameter" variability="tunable" description="damping [N s/m]">
      <Real start="1"/>
    </ScalarVariable>
    <ScalarVariable name="kd" valueReference="6" causality="parameter" variability="tunable" description="series stiffness [N/m]">
      <Real start="100"/>
    </ScalarVariable>
    <ScalarVariable name="F0" valueReference="7" causality="parameter" variability="fixed" description="initial force">
      <Real start="0"/>
    </ScalarVariable>
    <ScalarVariable name="h_int" valueReference="8" causality="parameter" variability="fixed" description="internal step [s]">
      <Real start="0.001"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies=""/>
      <Unknown index="3" dependencies=""/>
      <Unknown index="4" dependencies=""/>
      <Unknown index="5" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="2"/>
      <Unknown index="3"/>
      <Unknown index="4"/>
      <Unknown index="5"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
