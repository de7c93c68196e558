<?xml version="1.0" encoding="UTF-8"?>
<!-- Hand-written, in the style of another exporting tool. -->
<fmiModelDescription fmiVersion="2.0" modelName="Oscillator" guid="{5a7c9e1b-3d2f-4a6b-8c0e-1f3a5b7d9c24}"
  description="mass-spring oscillator driven by a force, implicit midpoint inside doStep" generationTool="OtherTool 3.1 (hand-written C test FMU)"
  variableNamingConvention="flat">
  <CoSimulation modelIdentifier="osc" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true" canInterpolateInputs="false">
    <SourceFiles><File name="osc.c"/></SourceFiles>
  </CoSimulation>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>
  <ModelVariables>
    <ScalarVariable name="F" valueReference="0" causality="input" variability="continuous" description="force on the mass [N]">
      <Real start="0"/>
    </ScalarVariable>
    <ScalarVariable name="x" valueReference="1" causality="output" variability="continuous" initial="calculated" description="position [m]">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="v" valueReference="2" causality="output" variability="continuous" initial="calculated" description="velocity [m/s]">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="E_in" valueReference="3" causality="output" variability="continuous" initial="calculated" description="work done by F [J]">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="E_st" valueReference="4" causality="output" variability="continuous" initial="calculated" description="stored energy [J]">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="m" valueReference="5" causality="parameter" variability="tunable" description="mass [kg]">
      <Real start="1"/>
    </ScalarVariable>
    <ScalarVariable name="k" valueReference="6" causality="parameter" variability="tunable" description="stiffness [N/m]">
      <Real start="1"/>
    </ScalarVariable>
    <ScalarVariable name="x0" valueReference="7" causality="parameter" variability="fixed" description="initial position">
      <Real start="0"/>
    </ScalarVariable>
    <ScalarVariable name="v0" valueReference="8" causality="parameter" variability="fixed" description="initial velocity">
      <Real start="0"/>
    </ScalarVariable>
    <ScalarVariable name="h_int" valueReference="9" causality="parameter" variability="fixed" description="internal step [s]">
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
