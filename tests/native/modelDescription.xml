<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="native_counter" guid="{5f1c8a2e-9d53-4c1a-b0f7-3e2b6a4d9c10}"
  description="Native test FMU: gain, step counter, failure injection" generationTool="hand-written" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="native_counter" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions>
    <Unit name="V"><BaseUnit kg="1" m="2" s="-3" A="-1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.001"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous" description="signal in"><Real start="0" unit="V"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output" variability="continuous" initial="exact" description="gain times u"><Real start="0" unit="V"/></ScalarVariable>
    <ScalarVariable name="gain" valueReference="2" causality="parameter" variability="tunable" initial="exact" description="gain"><Real start="2"/></ScalarVariable>
    <ScalarVariable name="count" valueReference="3" causality="output" variability="discrete" initial="exact" description="steps taken plus offset"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="positive" valueReference="4" causality="output" variability="discrete" initial="exact" description="u above zero"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="label" valueReference="5" causality="parameter" variability="fixed" initial="exact" description="a label"><String start="native"/></ScalarVariable>
    <ScalarVariable name="fail_time" valueReference="6" causality="parameter" variability="fixed" initial="exact" description="time of the injected failure"><Real start="1e300"/></ScalarVariable>
    <ScalarVariable name="fail_status" valueReference="7" causality="parameter" variability="fixed" initial="exact" description="2 Discard, 3 Error, 4 Fatal, 5 NaN"><Integer start="3"/></ScalarVariable>
    <ScalarVariable name="offset" valueReference="8" causality="input" variability="discrete" description="added to count"><Integer start="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2"/>
      <Unknown index="4"/>
      <Unknown index="5"/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
