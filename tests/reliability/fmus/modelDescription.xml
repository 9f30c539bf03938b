<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Misbehave" guid="{5b1d7a52-0c1e-4f3e-9a57-6d1f0c0ffee0}"
                     description="Damped oscillator y'' = u - 2y' - y that misbehaves on purpose (test FMU)"
                     generationTool="hand-written" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Misbehave" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous">
      <Real start="0"/>
    </ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="v" valueReference="2" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="fail_at" valueReference="3" causality="parameter" variability="fixed">
      <Real start="-1"/>
    </ScalarVariable>
    <ScalarVariable name="mode" valueReference="0" causality="parameter" variability="fixed">
      <Integer start="0"/>
    </ScalarVariable>
    <ScalarVariable name="fail_trial" valueReference="1" causality="parameter" variability="fixed">
      <Integer start="1"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2"/>
      <Unknown index="3"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="2"/>
      <Unknown index="3"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
