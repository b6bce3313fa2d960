<?xml version="1.0" encoding="UTF-8"?>
<!-- FMI 3.0 model description of the LVCA filter for 4 robots, generated
     by models/build.py from models/LVCA/config.h: do not edit. Robots are numbered
     from 1; robot i's variables are robot<i>.<field>. -->
<fmiModelDescription
  fmiVersion="3.0"
  modelName="LVCA"
  instantiationToken="{6d0e3c2a-8f4b-4e51-a7c9-000000000004}"
  description="LVCA collision avoidance on the linear velocity only, for 4 robots (docs/method.md; paper eqs. 7-14): a zero-time block with direct feedthrough"
  generationTool="lvca-cosim models/build.py"
  variableNamingConvention="structured">

  <CoSimulation
    modelIdentifier="LVCA"
    canHandleVariableCommunicationStepSize="true"
    canBeInstantiatedOnlyOncePerProcess="false"
    canGetAndSetFMUState="true"
    canSerializeFMUState="true"
    providesDirectionalDerivatives="false"
    providesAdjointDerivatives="false"
    maxOutputDerivativeOrder="0"
    hasEventMode="false"
    providesIntermediateUpdate="false"
    canReturnEarlyAfterIntermediateUpdate="false"/>

  <UnitDefinitions>
    <Unit name="m">
      <BaseUnit m="1"/>
    </Unit>
    <Unit name="rad">
      <BaseUnit rad="1"/>
    </Unit>
    <Unit name="s">
      <BaseUnit s="1"/>
    </Unit>
    <Unit name="m/s">
      <BaseUnit m="1" s="-1"/>
    </Unit>
    <Unit name="N">
      <BaseUnit kg="1" m="1" s="-2"/>
    </Unit>
    <Unit name="N.s/m">
      <BaseUnit kg="1" s="-1"/>
    </Unit>
  </UnitDefinitions>

  <LogCategories>
    <Category name="logStatusError" description="Errors: the call returned fmi3Error; the message says why"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.01"/>

  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s"
      description="Simulation time"/>
    <Float64 name="tau" valueReference="1" causality="parameter" variability="fixed" initial="exact" start="5" unit="s"
      description="Time horizon of the velocity obstacles, &gt; 0 (paper: 5 s). +inf (no horizon, VO^inf) is set as IEEE infinity, or as 1.7976931348623157e308 (DBL_MAX) where a file or tool cannot hold inf"/>
    <Float64 name="k_v" valueReference="2" causality="parameter" variability="fixed" initial="exact" start="25" unit="N.s/m"
      description="Haptic gain of paper eq. 14 (paper: 25 N.s/m)"/>
    <Float64 name="robot1.x" valueReference="3" causality="input" variability="continuous" start="0" unit="m"
      description="x coordinate of robot 1 (its plant's output)"/>
    <Float64 name="robot1.y" valueReference="4" causality="input" variability="continuous" start="0" unit="m"
      description="y coordinate of robot 1 (its plant's output)"/>
    <Float64 name="robot1.theta" valueReference="5" causality="input" variability="continuous" start="0" unit="rad"
      description="Heading of robot 1, counter-clockwise from the x axis"/>
    <Float64 name="robot1.v" valueReference="6" causality="input" variability="continuous" start="0" unit="m/s"
      description="Measured signed forward speed of robot 1, negative when reversing"/>
    <Float64 name="robot1.v_ref" valueReference="7" causality="input" variability="continuous" start="0" unit="m/s"
      description="Linear velocity reference of robot 1's operator"/>
    <Float64 name="robot1.radius" valueReference="8" causality="parameter" variability="fixed" initial="exact" start="0.5" unit="m"
      description="Safety radius of robot 1: the disc the filter keeps apart from the others, &gt; 0"/>
    <Float64 name="robot1.v_max" valueReference="9" causality="parameter" variability="fixed" initial="exact" start="0.5" unit="m/s"
      description="Largest admissible |v| of robot 1, &gt;= 0"/>
    <Float64 name="robot1.v_new" valueReference="10" causality="output" variability="continuous" initial="calculated" unit="m/s"
      description="New linear velocity reference of robot 1 (paper eq. 13): |v_new| &lt;= |v_ref|, with the sign of v_ref or 0; omega_ref passes by the filter untouched"/>
    <Float64 name="robot1.force" valueReference="11" causality="output" variability="continuous" initial="calculated" unit="N"
      description="Haptic force for robot 1's operator, -k_v (v_ref - v_new) (paper eq. 14)"/>
    <Float64 name="robot2.x" valueReference="12" causality="input" variability="continuous" start="0" unit="m"
      description="x coordinate of robot 2 (its plant's output)"/>
    <Float64 name="robot2.y" valueReference="13" causality="input" variability="continuous" start="0" unit="m"
      description="y coordinate of robot 2 (its plant's output)"/>
    <Float64 name="robot2.theta" valueReference="14" causality="input" variability="continuous" start="0" unit="rad"
      description="Heading of robot 2, counter-clockwise from the x axis"/>
    <Float64 name="robot2.v" valueReference="15" causality="input" variability="continuous" start="0" unit="m/s"
      description="Measured signed forward speed of robot 2, negative when reversing"/>
    <Float64 name="robot2.v_ref" valueReference="16" causality="input" variability="continuous" start="0" unit="m/s"
      description="Linear velocity reference of robot 2's operator"/>
    <Float64 name="robot2.radius" valueReference="17" causality="parameter" variability="fixed" initial="exact" start="0.5" unit="m"
      description="Safety radius of robot 2: the disc the filter keeps apart from the others, &gt; 0"/>
    <Float64 name="robot2.v_max" valueReference="18" causality="parameter" variability="fixed" initial="exact" start="0.5" unit="m/s"
      description="Largest admissible |v| of robot 2, &gt;= 0"/>
    <Float64 name="robot2.v_new" valueReference="19" causality="output" variability="continuous" initial="calculated" unit="m/s"
      description="New linear velocity reference of robot 2 (paper eq. 13): |v_new| &lt;= |v_ref|, with the sign of v_ref or 0; omega_ref passes by the filter untouched"/>
    <Float64 name="robot2.force" valueReference="20" causality="output" variability="continuous" initial="calculated" unit="N"
      description="Haptic force for robot 2's operator, -k_v (v_ref - v_new) (paper eq. 14)"/>
    <Float64 name="robot3.x" valueReference="21" causality="input" variability="continuous" start="0" unit="m"
      description="x coordinate of robot 3 (its plant's output)"/>
    <Float64 name="robot3.y" valueReference="22" causality="input" variability="continuous" start="0" unit="m"
      description="y coordinate of robot 3 (its plant's output)"/>
    <Float64 name="robot3.theta" valueReference="23" causality="input" variability="continuous" start="0" unit="rad"
      description="Heading of robot 3, counter-clockwise from the x axis"/>
    <Float64 name="robot3.v" valueReference="24" causality="input" variability="continuous" start="0" unit="m/s"
      description="Measured signed forward speed of robot 3, negative when reversing"/>
    <Float64 name="robot3.v_ref" valueReference="25" causality="input" variability="continuous" start="0" unit="m/s"
      description="Linear velocity reference of robot 3's operator"/>
    <Float64 name="robot3.radius" valueReference="26" causality="parameter" variability="fixed" initial="exact" start="0.5" unit="m"
      description="Safety radius of robot 3: the disc the filter keeps apart from the others, &gt; 0"/>
    <Float64 name="robot3.v_max" valueReference="27" causality="parameter" variability="fixed" initial="exact" start="0.5" unit="m/s"
      description="Largest admissible |v| of robot 3, &gt;= 0"/>
    <Float64 name="robot3.v_new" valueReference="28" causality="output" variability="continuous" initial="calculated" unit="m/s"
      description="New linear velocity reference of robot 3 (paper eq. 13): |v_new| &lt;= |v_ref|, with the sign of v_ref or 0; omega_ref passes by the filter untouched"/>
    <Float64 name="robot3.force" valueReference="29" causality="output" variability="continuous" initial="calculated" unit="N"
      description="Haptic force for robot 3's operator, -k_v (v_ref - v_new) (paper eq. 14)"/>
    <Float64 name="robot4.x" valueReference="30" causality="input" variability="continuous" start="0" unit="m"
      description="x coordinate of robot 4 (its plant's output)"/>
    <Float64 name="robot4.y" valueReference="31" causality="input" variability="continuous" start="0" unit="m"
      description="y coordinate of robot 4 (its plant's output)"/>
    <Float64 name="robot4.theta" valueReference="32" causality="input" variability="continuous" start="0" unit="rad"
      description="Heading of robot 4, counter-clockwise from the x axis"/>
    <Float64 name="robot4.v" valueReference="33" causality="input" variability="continuous" start="0" unit="m/s"
      description="Measured signed forward speed of robot 4, negative when reversing"/>
    <Float64 name="robot4.v_ref" valueReference="34" causality="input" variability="continuous" start="0" unit="m/s"
      description="Linear velocity reference of robot 4's operator"/>
    <Float64 name="robot4.radius" valueReference="35" causality="parameter" variability="fixed" initial="exact" start="0.5" unit="m"
      description="Safety radius of robot 4: the disc the filter keeps apart from the others, &gt; 0"/>
    <Float64 name="robot4.v_max" valueReference="36" causality="parameter" variability="fixed" initial="exact" start="0.5" unit="m/s"
      description="Largest admissible |v| of robot 4, &gt;= 0"/>
    <Float64 name="robot4.v_new" valueReference="37" causality="output" variability="continuous" initial="calculated" unit="m/s"
      description="New linear velocity reference of robot 4 (paper eq. 13): |v_new| &lt;= |v_ref|, with the sign of v_ref or 0; omega_ref passes by the filter untouched"/>
    <Float64 name="robot4.force" valueReference="38" causality="output" variability="continuous" initial="calculated" unit="N"
      description="Haptic force for robot 4's operator, -k_v (v_ref - v_new) (paper eq. 14)"/>
  </ModelVariables>

  <ModelStructure>
    <Output valueReference="10" dependencies="3 4 5 6 7 12 13 14 15 21 22 23 24 30 31 32 33"/>
    <Output valueReference="11" dependencies="3 4 5 6 7 12 13 14 15 21 22 23 24 30 31 32 33"/>
    <Output valueReference="19" dependencies="3 4 5 6 12 13 14 15 16 21 22 23 24 30 31 32 33"/>
    <Output valueReference="20" dependencies="3 4 5 6 12 13 14 15 16 21 22 23 24 30 31 32 33"/>
    <Output valueReference="28" dependencies="3 4 5 6 12 13 14 15 21 22 23 24 25 30 31 32 33"/>
    <Output valueReference="29" dependencies="3 4 5 6 12 13 14 15 21 22 23 24 25 30 31 32 33"/>
    <Output valueReference="37" dependencies="3 4 5 6 12 13 14 15 21 22 23 24 30 31 32 33 34"/>
    <Output valueReference="38" dependencies="3 4 5 6 12 13 14 15 21 22 23 24 30 31 32 33 34"/>
    <InitialUnknown valueReference="10" dependencies="1 3 4 5 6 7 8 9 12 13 14 15 17 21 22 23 24 26 30 31 32 33 35"/>
    <InitialUnknown valueReference="11" dependencies="1 2 3 4 5 6 7 8 9 12 13 14 15 17 21 22 23 24 26 30 31 32 33 35"/>
    <InitialUnknown valueReference="19" dependencies="1 3 4 5 6 8 12 13 14 15 16 17 18 21 22 23 24 26 30 31 32 33 35"/>
    <InitialUnknown valueReference="20" dependencies="1 2 3 4 5 6 8 12 13 14 15 16 17 18 21 22 23 24 26 30 31 32 33 35"/>
    <InitialUnknown valueReference="28" dependencies="1 3 4 5 6 8 12 13 14 15 17 21 22 23 24 25 26 27 30 31 32 33 35"/>
    <InitialUnknown valueReference="29" dependencies="1 2 3 4 5 6 8 12 13 14 15 17 21 22 23 24 25 26 27 30 31 32 33 35"/>
    <InitialUnknown valueReference="37" dependencies="1 3 4 5 6 8 12 13 14 15 17 21 22 23 24 26 30 31 32 33 34 35 36"/>
    <InitialUnknown valueReference="38" dependencies="1 2 3 4 5 6 8 12 13 14 15 17 21 22 23 24 26 30 31 32 33 34 35 36"/>
  </ModelStructure>

</fmiModelDescription>
