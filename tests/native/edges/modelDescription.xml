<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="native_edges" guid="{a3f0c6d2-51e8-4b7a-9c2d-7e41b08f5a63}"
  description="Native test FMU: echoes of every variable type, unit conversions, a terminate request" generationTool="hand-written" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="native_edges" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions>
    <Unit name="rad/s"><BaseUnit s="-1" rad="1"/></Unit>
    <Unit name="rpm"><BaseUnit s="-1" rad="1" factor="0.10471975511965977"/></Unit>
    <Unit name="K"><BaseUnit K="1"/></Unit>
    <Unit name="degC"><BaseUnit K="1" offset="273.15"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Gear"><Enumeration><Item name="low" value="1"/><Item name="mid" value="2"/><Item name="high" value="3"/></Enumeration></SimpleType>
  </TypeDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.1"/>
  <ModelVariables>
    <ScalarVariable name="w" valueReference="0" causality="output" variability="continuous" initial="exact" description="time at the end of the step, as a speed"><Real start="0" unit="rad/s"/></ScalarVariable>
    <ScalarVariable name="w_in" valueReference="1" causality="input" variability="continuous" description="a speed in"><Real start="0" unit="rpm"/></ScalarVariable>
    <ScalarVariable name="w_echo" valueReference="2" causality="output" variability="continuous" initial="exact" description="w_in as received"><Real start="0" unit="rpm"/></ScalarVariable>
    <ScalarVariable name="temp" valueReference="3" causality="output" variability="continuous" initial="exact" description="20 + t"><Real start="20" unit="degC"/></ScalarVariable>
    <ScalarVariable name="temp_in" valueReference="4" causality="input" variability="continuous" description="a temperature in"><Real start="273.15" unit="K"/></ScalarVariable>
    <ScalarVariable name="temp_echo" valueReference="5" causality="output" variability="continuous" initial="exact" description="temp_in as received"><Real start="273.15" unit="K"/></ScalarVariable>
    <ScalarVariable name="length_in" valueReference="6" causality="input" variability="continuous" description="a length in"><Real start="0" unit="m"/></ScalarVariable>
    <ScalarVariable name="limit" valueReference="7" causality="parameter" variability="fixed" initial="exact" description="a bounded parameter"><Real start="1" min="0" max="10"/></ScalarVariable>
    <ScalarVariable name="end_fraction" valueReference="8" causality="parameter" variability="fixed" initial="exact" description="part of the last step done when the run ends"><Real start="1" min="0" max="1"/></ScalarVariable>
    <ScalarVariable name="level_in" valueReference="20" causality="input" variability="discrete" description="an integer in"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="level" valueReference="21" causality="output" variability="discrete" initial="exact" description="level_in as received"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="gear_in" valueReference="22" causality="input" variability="discrete" description="an enumeration in"><Enumeration declaredType="Gear" start="1"/></ScalarVariable>
    <ScalarVariable name="gear" valueReference="23" causality="output" variability="discrete" initial="exact" description="gear_in as received"><Enumeration declaredType="Gear" start="1"/></ScalarVariable>
    <ScalarVariable name="count" valueReference="24" causality="output" variability="discrete" initial="exact" description="steps taken"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="end_count" valueReference="25" causality="parameter" variability="fixed" initial="exact" description="ask to end the run at this step (0: never)"><Integer start="0" min="0"/></ScalarVariable>
    <ScalarVariable name="flag_in" valueReference="40" causality="input" variability="discrete" description="a boolean in"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="flag" valueReference="41" causality="output" variability="discrete" initial="exact" description="flag_in as received"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="text_in" valueReference="60" causality="input" variability="discrete" description="a string in"><String start="none"/></ScalarVariable>
    <ScalarVariable name="text" valueReference="61" causality="output" variability="discrete" initial="exact" description="text_in as received"><String start="none"/></ScalarVariable>
    <ScalarVariable name="tag" valueReference="62" causality="parameter" variability="tunable" initial="exact" description="a label"><String start="edges"/></ScalarVariable>
    <ScalarVariable name="warn_from" valueReference="26" causality="parameter" variability="fixed" initial="exact" description="fmi2GetReal returns fmi2Warning from this step on (0: never)"><Integer start="0" min="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1"/>
      <Unknown index="3"/>
      <Unknown index="4"/>
      <Unknown index="6"/>
      <Unknown index="11"/>
      <Unknown index="13"/>
      <Unknown index="14"/>
      <Unknown index="17"/>
      <Unknown index="19"/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
