<?xml version="1.0" encoding="UTF-8"?>
<!-- FMI 2.0 model description of the LVCA filter for 4 robots, generated
     by models/build.py from models/LVCA/config.h: do not edit. Robots are numbered
     from 1; robot i's variables are robot<i>.<field>. -->
<fmiModelDescription
  fmiVersion="2.0"
  modelName="LVCA"
  guid="{6d0e3c2a-8f4b-4e51-a7c9-000000000004}"
  description="LVCA collision avoidance on the linear velocity only, for 4 robots (docs/method.md; paper eqs. 7-14): a zero-time block with direct feedthrough"
  generationTool="lvca-cosim models/build.py"
  variableNamingConvention="structured"
  numberOfEventIndicators="0">

  <CoSimulation
    modelIdentifier="LVCA"
    canHandleVariableCommunicationStepSize="true"
    canInterpolateInputs="false"
    maxOutputDerivativeOrder="0"
    canRunAsynchronuously="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    providesDirectionalDerivative="false">
    <SourceFiles>
      <File name="fmi2Functions.c"/>
      <File name="instance.c"/>
      <File name="model.c"/>
      <File name="lvca_kernel.c"/>
    </SourceFiles>
  </CoSimulation>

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
    <Category name="logStatusError" description="Errors: the call returned fmi2Error; the message says why"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.01"/>

  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="time" valueReference="0" causality="independent" description="Simulation time">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="tau" valueReference="1" causality="parameter" variability="fixed" initial="exact" description="Time horizon of the velocity obstacles, &gt; 0 (paper: 5 s). +inf (no horizon, VO^inf) is set as IEEE infinity, or as 1.7976931348623157e308 (DBL_MAX) where a file or tool cannot hold inf">
      <Real unit="s" start="5"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="k_v" valueReference="2" causality="parameter" variability="fixed" initial="exact" description="Haptic gain of paper eq. 14 (paper: 25 N.s/m)">
      <Real unit="N.s/m" start="25"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="robot1.x" valueReference="3" causality="input" variability="continuous" description="x coordinate of robot 1 (its plant's output)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="robot1.y" valueReference="4" causality="input" variability="continuous" description="y coordinate of robot 1 (its plant's output)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="robot1.theta" valueReference="5" causality="input" variability="continuous" description="Heading of robot 1, counter-clockwise from the x axis">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="robot1.v" valueReference="6" causality="input" variability="continuous" description="Measured signed forward speed of robot 1, negative when reversing">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="robot1.v_ref" valueReference="7" causality="input" variability="continuous" description="Linear velocity reference of robot 1's operator">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="robot1.radius" valueReference="8" causality="parameter" variability="fixed" initial="exact" description="Safety radius of robot 1: the disc the filter keeps apart from the others, &gt; 0">
      <Real unit="m" start="0.5"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="robot1.v_max" valueReference="9" causality="parameter" variability="fixed" initial="exact" description="Largest admissible |v| of robot 1, &gt;= 0">
      <Real unit="m/s" start="0.5"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="robot1.v_new" valueReference="10" causality="output" variability="continuous" initial="calculated" description="New linear velocity reference of robot 1 (paper eq. 13): |v_new| &lt;= |v_ref|, with the sign of v_ref or 0; omega_ref passes by the filter untouched">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="robot1.force" valueReference="11" causality="output" variability="continuous" initial="calculated" description="Haptic force for robot 1's operator, -k_v (v_ref - v_new) (paper eq. 14)">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="robot2.x" valueReference="12" causality="input" variability="continuous" description="x coordinate of robot 2 (its plant's output)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="robot2.y" valueReference="13" causality="input" variability="continuous" description="y coordinate of robot 2 (its plant's output)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 15 -->
    <ScalarVariable name="robot2.theta" valueReference="14" causality="input" variability="continuous" description="Heading of robot 2, counter-clockwise from the x axis">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- index 16 -->
    <ScalarVariable name="robot2.v" valueReference="15" causality="input" variability="continuous" description="Measured signed forward speed of robot 2, negative when reversing">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- index 17 -->
    <ScalarVariable name="robot2.v_ref" valueReference="16" causality="input" variability="continuous" description="Linear velocity reference of robot 2's operator">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- index 18 -->
    <ScalarVariable name="robot2.radius" valueReference="17" causality="parameter" variability="fixed" initial="exact" description="Safety radius of robot 2: the disc the filter keeps apart from the others, &gt; 0">
      <Real unit="m" start="0.5"/>
    </ScalarVariable>
    <!-- index 19 -->
    <ScalarVariable name="robot2.v_max" valueReference="18" causality="parameter" variability="fixed" initial="exact" description="Largest admissible |v| of robot 2, &gt;= 0">
      <Real unit="m/s" start="0.5"/>
    </ScalarVariable>
    <!-- index 20 -->
    <ScalarVariable name="robot2.v_new" valueReference="19" causality="output" variability="continuous" initial="calculated" description="New linear velocity reference of robot 2 (paper eq. 13): |v_new| &lt;= |v_ref|, with the sign of v_ref or 0; omega_ref passes by the filter untouched">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 21 -->
    <ScalarVariable name="robot2.force" valueReference="20" causality="output" variability="continuous" initial="calculated" description="Haptic force for robot 2's operator, -k_v (v_ref - v_new) (paper eq. 14)">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- index 22 -->
    <ScalarVariable name="robot3.x" valueReference="21" causality="input" variability="continuous" description="x coordinate of robot 3 (its plant's output)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 23 -->
    <ScalarVariable name="robot3.y" valueReference="22" causality="input" variability="continuous" description="y coordinate of robot 3 (its plant's output)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 24 -->
    <ScalarVariable name="robot3.theta" valueReference="23" causality="input" variability="continuous" description="Heading of robot 3, counter-clockwise from the x axis">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- index 25 -->
    <ScalarVariable name="robot3.v" valueReference="24" causality="input" variability="continuous" description="Measured signed forward speed of robot 3, negative when reversing">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- index 26 -->
    <ScalarVariable name="robot3.v_ref" valueReference="25" causality="input" variability="continuous" description="Linear velocity reference of robot 3's operator">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- index 27 -->
    <ScalarVariable name="robot3.radius" valueReference="26" causality="parameter" variability="fixed" initial="exact" description="Safety radius of robot 3: the disc the filter keeps apart from the others, &gt; 0">
      <Real unit="m" start="0.5"/>
    </ScalarVariable>
    <!-- index 28 -->
    <ScalarVariable name="robot3.v_max" valueReference="27" causality="parameter" variability="fixed" initial="exact" description="Largest admissible |v| of robot 3, &gt;= 0">
      <Real unit="m/s" start="0.5"/>
    </ScalarVariable>
    <!-- index 29 -->
    <ScalarVariable name="robot3.v_new" valueReference="28" causality="output" variability="continuous" initial="calculated" description="New linear velocity reference of robot 3 (paper eq. 13): |v_new| &lt;= |v_ref|, with the sign of v_ref or 0; omega_ref passes by the filter untouched">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 30 -->
    <ScalarVariable name="robot3.force" valueReference="29" causality="output" variability="continuous" initial="calculated" description="Haptic force for robot 3's operator, -k_v (v_ref - v_new) (paper eq. 14)">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- index 31 -->
    <ScalarVariable name="robot4.x" valueReference="30" causality="input" variability="continuous" description="x coordinate of robot 4 (its plant's output)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 32 -->
    <ScalarVariable name="robot4.y" valueReference="31" causality="input" variability="continuous" description="y coordinate of robot 4 (its plant's output)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 33 -->
    <ScalarVariable name="robot4.theta" valueReference="32" causality="input" variability="continuous" description="Heading of robot 4, counter-clockwise from the x axis">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- index 34 -->
    <ScalarVariable name="robot4.v" valueReference="33" causality="input" variability="continuous" description="Measured signed forward speed of robot 4, negative when reversing">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- index 35 -->
    <ScalarVariable name="robot4.v_ref" valueReference="34" causality="input" variability="continuous" description="Linear velocity reference of robot 4's operator">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- index 36 -->
    <ScalarVariable name="robot4.radius" valueReference="35" causality="parameter" variability="fixed" initial="exact" description="Safety radius of robot 4: the disc the filter keeps apart from the others, &gt; 0">
      <Real unit="m" start="0.5"/>
    </ScalarVariable>
    <!-- index 37 -->
    <ScalarVariable name="robot4.v_max" valueReference="36" causality="parameter" variability="fixed" initial="exact" description="Largest admissible |v| of robot 4, &gt;= 0">
      <Real unit="m/s" start="0.5"/>
    </ScalarVariable>
    <!-- index 38 -->
    <ScalarVariable name="robot4.v_new" valueReference="37" causality="output" variability="continuous" initial="calculated" description="New linear velocity reference of robot 4 (paper eq. 13): |v_new| &lt;= |v_ref|, with the sign of v_ref or 0; omega_ref passes by the filter untouched">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 39 -->
    <ScalarVariable name="robot4.force" valueReference="38" causality="output" variability="continuous" initial="calculated" description="Haptic force for robot 4's operator, -k_v (v_ref - v_new) (paper eq. 14)">
      <Real unit="N"/>
    </ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="11" dependencies="4 5 6 7 8 13 14 15 16 22 23 24 25 31 32 33 34"/>
      <Unknown index="12" dependencies="4 5 6 7 8 13 14 15 16 22 23 24 25 31 32 33 34"/>
      <Unknown index="20" dependencies="4 5 6 7 13 14 15 16 17 22 23 24 25 31 32 33 34"/>
      <Unknown index="21" dependencies="4 5 6 7 13 14 15 16 17 22 23 24 25 31 32 33 34"/>
      <Unknown index="29" dependencies="4 5 6 7 13 14 15 16 22 23 24 25 26 31 32 33 34"/>
      <Unknown index="30" dependencies="4 5 6 7 13 14 15 16 22 23 24 25 26 31 32 33 34"/>
      <Unknown index="38" dependencies="4 5 6 7 13 14 15 16 22 23 24 25 31 32 33 34 35"/>
      <Unknown index="39" dependencies="4 5 6 7 13 14 15 16 22 23 24 25 31 32 33 34 35"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="11" dependencies="2 4 5 6 7 8 9 10 13 14 15 16 18 22 23 24 25 27 31 32 33 34 36"/>
      <Unknown index="12" dependencies="2 3 4 5 6 7 8 9 10 13 14 15 16 18 22 23 24 25 27 31 32 33 34 36"/>
      <Unknown index="20" dependencies="2 4 5 6 7 9 13 14 15 16 17 18 19 22 23 24 25 27 31 32 33 34 36"/>
      <Unknown index="21" dependencies="2 3 4 5 6 7 9 13 14 15 16 17 18 19 22 23 24 25 27 31 32 33 34 36"/>
      <Unknown index="29" dependencies="2 4 5 6 7 9 13 14 15 16 18 22 23 24 25 26 27 28 31 32 33 34 36"/>
      <Unknown index="30" dependencies="2 3 4 5 6 7 9 13 14 15 16 18 22 23 24 25 26 27 28 31 32 33 34 36"/>
      <Unknown index="38" dependencies="2 4 5 6 7 9 13 14 15 16 18 22 23 24 25 27 31 32 33 34 35 36 37"/>
      <Unknown index="39" dependencies="2 3 4 5 6 7 9 13 14 15 16 18 22 23 24 25 27 31 32 33 34 35 36 37"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>
