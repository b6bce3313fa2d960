<?xml version="1.0" encoding="UTF-8"?>
<!-- FMI 2.0 model description of the LVCA filter for 4 robots, generated
     by models/build.py from models/LVCA/config.h: do not edit. Robots are numbered
     from 1; robot i's variables are robot<i>.<field>. -->
<fmiModelDescription
  fmiVersion="2.0"
  modelName="LVCA"
  guid="{6d0e3c2a-8f4b-4e51-a7c9-000000000004}"
  description="LVCA collision avoidance on the linear velocity only, for 4 robots (docs/method.md; paper eqs. 7-14): a zero-time block with direct feedthrough; variant = 1 runs the safe variant, whose hold state each doStep advances"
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
      <File name="lvca_safe.c"/>
      <File name="lvca_obstacles.c"/>
    </SourceFiles>
  </CoSimulation>

  <UnitDefinitions>
    <Unit name="1">
      <BaseUnit />
    </Unit>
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
    <Unit name="m/s2">
      <BaseUnit m="1" s="-2"/>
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
    <ScalarVariable name="variant" valueReference="3" causality="parameter" variability="fixed" initial="exact" description="The filter: 0, the paper's (the default); 1, the safe variant (docs/method.md, 'The safe variant'), which needs every robot's footprint_radius and braking model brake_* and keeps a hold state that each doStep advances">
      <Real unit="1" start="0"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="h" valueReference="4" causality="parameter" variability="fixed" initial="exact" description="Communication step the safe variant's bound assumes: a command holds for h; doStep refuses a longer step, &gt; 0">
      <Real unit="s" start="0.01"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="robot1.x" valueReference="5" causality="input" variability="continuous" description="x coordinate of robot 1 (its plant's output)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="robot1.y" valueReference="6" causality="input" variability="continuous" description="y coordinate of robot 1 (its plant's output)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="robot1.theta" valueReference="7" causality="input" variability="continuous" description="Heading of robot 1, counter-clockwise from the x axis">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="robot1.v" valueReference="8" causality="input" variability="continuous" description="Measured signed forward speed of robot 1, negative when reversing">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="robot1.v_ref" valueReference="9" causality="input" variability="continuous" description="Linear velocity reference of robot 1's operator">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="robot1.radius" valueReference="10" causality="parameter" variability="fixed" initial="exact" description="Safety radius of robot 1: the disc the filter keeps apart from the others, &gt; 0">
      <Real unit="m" start="0.5"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="robot1.v_max" valueReference="11" causality="parameter" variability="fixed" initial="exact" description="Largest admissible |v| of robot 1, &gt;= 0">
      <Real unit="m/s" start="0.5"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="robot1.v_new" valueReference="12" causality="output" variability="continuous" initial="calculated" description="New linear velocity reference of robot 1 (paper eq. 13): |v_new| &lt;= |v_ref|, with the sign of v_ref or 0; omega_ref passes by the filter untouched">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="robot1.force" valueReference="13" causality="output" variability="continuous" initial="calculated" description="Haptic force for robot 1's operator, -k_v (v_ref - v_new) (paper eq. 14)">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- index 15 -->
    <ScalarVariable name="robot1.footprint_radius" valueReference="14" causality="parameter" variability="fixed" initial="exact" description="Real radius of robot 1, which the safe variant keeps apart from the others' and from obstacles, &gt; 0">
      <Real unit="m" start="0.3"/>
    </ScalarVariable>
    <!-- index 16 -->
    <ScalarVariable name="robot1.brake_lag" valueReference="15" causality="parameter" variability="fixed" initial="exact" description="Braking model of robot 1 (lvca analyze): the stopping path from speed v is lag |v| + v^2 / (2 decel); lag &gt;= 0">
      <Real unit="s" start="0"/>
    </ScalarVariable>
    <!-- index 17 -->
    <ScalarVariable name="robot1.brake_decel" valueReference="16" causality="parameter" variability="fixed" initial="exact" description="Braking model of robot 1: its deceleration, &gt; 0; no limit is IEEE infinity or 1.7976931348623157e308 (DBL_MAX), which the getter answers as infinity">
      <Real unit="m/s2" start="1.7976931348623157e+308"/>
    </ScalarVariable>
    <!-- index 18 -->
    <ScalarVariable name="robot1.brake_delay" valueReference="17" causality="parameter" variability="fixed" initial="exact" description="Loop delay of robot 1 (command and feedback), whose travel at v_max the safe variant reserves, &gt;= 0">
      <Real unit="s" start="0"/>
    </ScalarVariable>
    <!-- index 19 -->
    <ScalarVariable name="robot1.brake_creep" valueReference="18" causality="parameter" variability="fixed" initial="exact" description="Creep of robot 1: the largest speed its plant creeps at while commanded 0 and turning, &gt;= 0">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- index 20 -->
    <ScalarVariable name="robot2.x" valueReference="19" causality="input" variability="continuous" description="x coordinate of robot 2 (its plant's output)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 21 -->
    <ScalarVariable name="robot2.y" valueReference="20" causality="input" variability="continuous" description="y coordinate of robot 2 (its plant's output)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 22 -->
    <ScalarVariable name="robot2.theta" valueReference="21" causality="input" variability="continuous" description="Heading of robot 2, counter-clockwise from the x axis">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- index 23 -->
    <ScalarVariable name="robot2.v" valueReference="22" causality="input" variability="continuous" description="Measured signed forward speed of robot 2, negative when reversing">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- index 24 -->
    <ScalarVariable name="robot2.v_ref" valueReference="23" causality="input" variability="continuous" description="Linear velocity reference of robot 2's operator">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- index 25 -->
    <ScalarVariable name="robot2.radius" valueReference="24" causality="parameter" variability="fixed" initial="exact" description="Safety radius of robot 2: the disc the filter keeps apart from the others, &gt; 0">
      <Real unit="m" start="0.5"/>
    </ScalarVariable>
    <!-- index 26 -->
    <ScalarVariable name="robot2.v_max" valueReference="25" causality="parameter" variability="fixed" initial="exact" description="Largest admissible |v| of robot 2, &gt;= 0">
      <Real unit="m/s" start="0.5"/>
    </ScalarVariable>
    <!-- index 27 -->
    <ScalarVariable name="robot2.v_new" valueReference="26" causality="output" variability="continuous" initial="calculated" description="New linear velocity reference of robot 2 (paper eq. 13): |v_new| &lt;= |v_ref|, with the sign of v_ref or 0; omega_ref passes by the filter untouched">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 28 -->
    <ScalarVariable name="robot2.force" valueReference="27" causality="output" variability="continuous" initial="calculated" description="Haptic force for robot 2's operator, -k_v (v_ref - v_new) (paper eq. 14)">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- index 29 -->
    <ScalarVariable name="robot2.footprint_radius" valueReference="28" causality="parameter" variability="fixed" initial="exact" description="Real radius of robot 2, which the safe variant keeps apart from the others' and from obstacles, &gt; 0">
      <Real unit="m" start="0.3"/>
    </ScalarVariable>
    <!-- index 30 -->
    <ScalarVariable name="robot2.brake_lag" valueReference="29" causality="parameter" variability="fixed" initial="exact" description="Braking model of robot 2 (lvca analyze): the stopping path from speed v is lag |v| + v^2 / (2 decel); lag &gt;= 0">
      <Real unit="s" start="0"/>
    </ScalarVariable>
    <!-- index 31 -->
    <ScalarVariable name="robot2.brake_decel" valueReference="30" causality="parameter" variability="fixed" initial="exact" description="Braking model of robot 2: its deceleration, &gt; 0; no limit is IEEE infinity or 1.7976931348623157e308 (DBL_MAX), which the getter answers as infinity">
      <Real unit="m/s2" start="1.7976931348623157e+308"/>
    </ScalarVariable>
    <!-- index 32 -->
    <ScalarVariable name="robot2.brake_delay" valueReference="31" causality="parameter" variability="fixed" initial="exact" description="Loop delay of robot 2 (command and feedback), whose travel at v_max the safe variant reserves, &gt;= 0">
      <Real unit="s" start="0"/>
    </ScalarVariable>
    <!-- index 33 -->
    <ScalarVariable name="robot2.brake_creep" valueReference="32" causality="parameter" variability="fixed" initial="exact" description="Creep of robot 2: the largest speed its plant creeps at while commanded 0 and turning, &gt;= 0">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- index 34 -->
    <ScalarVariable name="robot3.x" valueReference="33" causality="input" variability="continuous" description="x coordinate of robot 3 (its plant's output)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 35 -->
    <ScalarVariable name="robot3.y" valueReference="34" causality="input" variability="continuous" description="y coordinate of robot 3 (its plant's output)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 36 -->
    <ScalarVariable name="robot3.theta" valueReference="35" causality="input" variability="continuous" description="Heading of robot 3, counter-clockwise from the x axis">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- index 37 -->
    <ScalarVariable name="robot3.v" valueReference="36" causality="input" variability="continuous" description="Measured signed forward speed of robot 3, negative when reversing">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- index 38 -->
    <ScalarVariable name="robot3.v_ref" valueReference="37" causality="input" variability="continuous" description="Linear velocity reference of robot 3's operator">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- index 39 -->
    <ScalarVariable name="robot3.radius" valueReference="38" causality="parameter" variability="fixed" initial="exact" description="Safety radius of robot 3: the disc the filter keeps apart from the others, &gt; 0">
      <Real unit="m" start="0.5"/>
    </ScalarVariable>
    <!-- index 40 -->
    <ScalarVariable name="robot3.v_max" valueReference="39" causality="parameter" variability="fixed" initial="exact" description="Largest admissible |v| of robot 3, &gt;= 0">
      <Real unit="m/s" start="0.5"/>
    </ScalarVariable>
    <!-- index 41 -->
    <ScalarVariable name="robot3.v_new" valueReference="40" causality="output" variability="continuous" initial="calculated" description="New linear velocity reference of robot 3 (paper eq. 13): |v_new| &lt;= |v_ref|, with the sign of v_ref or 0; omega_ref passes by the filter untouched">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 42 -->
    <ScalarVariable name="robot3.force" valueReference="41" causality="output" variability="continuous" initial="calculated" description="Haptic force for robot 3's operator, -k_v (v_ref - v_new) (paper eq. 14)">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- index 43 -->
    <ScalarVariable name="robot3.footprint_radius" valueReference="42" causality="parameter" variability="fixed" initial="exact" description="Real radius of robot 3, which the safe variant keeps apart from the others' and from obstacles, &gt; 0">
      <Real unit="m" start="0.3"/>
    </ScalarVariable>
    <!-- index 44 -->
    <ScalarVariable name="robot3.brake_lag" valueReference="43" causality="parameter" variability="fixed" initial="exact" description="Braking model of robot 3 (lvca analyze): the stopping path from speed v is lag |v| + v^2 / (2 decel); lag &gt;= 0">
      <Real unit="s" start="0"/>
    </ScalarVariable>
    <!-- index 45 -->
    <ScalarVariable name="robot3.brake_decel" valueReference="44" causality="parameter" variability="fixed" initial="exact" description="Braking model of robot 3: its deceleration, &gt; 0; no limit is IEEE infinity or 1.7976931348623157e308 (DBL_MAX), which the getter answers as infinity">
      <Real unit="m/s2" start="1.7976931348623157e+308"/>
    </ScalarVariable>
    <!-- index 46 -->
    <ScalarVariable name="robot3.brake_delay" valueReference="45" causality="parameter" variability="fixed" initial="exact" description="Loop delay of robot 3 (command and feedback), whose travel at v_max the safe variant reserves, &gt;= 0">
      <Real unit="s" start="0"/>
    </ScalarVariable>
    <!-- index 47 -->
    <ScalarVariable name="robot3.brake_creep" valueReference="46" causality="parameter" variability="fixed" initial="exact" description="Creep of robot 3: the largest speed its plant creeps at while commanded 0 and turning, &gt;= 0">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- index 48 -->
    <ScalarVariable name="robot4.x" valueReference="47" causality="input" variability="continuous" description="x coordinate of robot 4 (its plant's output)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 49 -->
    <ScalarVariable name="robot4.y" valueReference="48" causality="input" variability="continuous" description="y coordinate of robot 4 (its plant's output)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 50 -->
    <ScalarVariable name="robot4.theta" valueReference="49" causality="input" variability="continuous" description="Heading of robot 4, counter-clockwise from the x axis">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- index 51 -->
    <ScalarVariable name="robot4.v" valueReference="50" causality="input" variability="continuous" description="Measured signed forward speed of robot 4, negative when reversing">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- index 52 -->
    <ScalarVariable name="robot4.v_ref" valueReference="51" causality="input" variability="continuous" description="Linear velocity reference of robot 4's operator">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- index 53 -->
    <ScalarVariable name="robot4.radius" valueReference="52" causality="parameter" variability="fixed" initial="exact" description="Safety radius of robot 4: the disc the filter keeps apart from the others, &gt; 0">
      <Real unit="m" start="0.5"/>
    </ScalarVariable>
    <!-- index 54 -->
    <ScalarVariable name="robot4.v_max" valueReference="53" causality="parameter" variability="fixed" initial="exact" description="Largest admissible |v| of robot 4, &gt;= 0">
      <Real unit="m/s" start="0.5"/>
    </ScalarVariable>
    <!-- index 55 -->
    <ScalarVariable name="robot4.v_new" valueReference="54" causality="output" variability="continuous" initial="calculated" description="New linear velocity reference of robot 4 (paper eq. 13): |v_new| &lt;= |v_ref|, with the sign of v_ref or 0; omega_ref passes by the filter untouched">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 56 -->
    <ScalarVariable name="robot4.force" valueReference="55" causality="output" variability="continuous" initial="calculated" description="Haptic force for robot 4's operator, -k_v (v_ref - v_new) (paper eq. 14)">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- index 57 -->
    <ScalarVariable name="robot4.footprint_radius" valueReference="56" causality="parameter" variability="fixed" initial="exact" description="Real radius of robot 4, which the safe variant keeps apart from the others' and from obstacles, &gt; 0">
      <Real unit="m" start="0.3"/>
    </ScalarVariable>
    <!-- index 58 -->
    <ScalarVariable name="robot4.brake_lag" valueReference="57" causality="parameter" variability="fixed" initial="exact" description="Braking model of robot 4 (lvca analyze): the stopping path from speed v is lag |v| + v^2 / (2 decel); lag &gt;= 0">
      <Real unit="s" start="0"/>
    </ScalarVariable>
    <!-- index 59 -->
    <ScalarVariable name="robot4.brake_decel" valueReference="58" causality="parameter" variability="fixed" initial="exact" description="Braking model of robot 4: its deceleration, &gt; 0; no limit is IEEE infinity or 1.7976931348623157e308 (DBL_MAX), which the getter answers as infinity">
      <Real unit="m/s2" start="1.7976931348623157e+308"/>
    </ScalarVariable>
    <!-- index 60 -->
    <ScalarVariable name="robot4.brake_delay" valueReference="59" causality="parameter" variability="fixed" initial="exact" description="Loop delay of robot 4 (command and feedback), whose travel at v_max the safe variant reserves, &gt;= 0">
      <Real unit="s" start="0"/>
    </ScalarVariable>
    <!-- index 61 -->
    <ScalarVariable name="robot4.brake_creep" valueReference="60" causality="parameter" variability="fixed" initial="exact" description="Creep of robot 4: the largest speed its plant creeps at while commanded 0 and turning, &gt;= 0">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- index 62 -->
    <ScalarVariable name="n_circles" valueReference="61" causality="parameter" variability="fixed" initial="exact" description="How many of the circles circle&lt;c&gt; are obstacles, a whole number from 0 to this build's capacity; the others are ignored">
      <Real unit="1" start="0"/>
    </ScalarVariable>
    <!-- index 63 -->
    <ScalarVariable name="n_segments" valueReference="62" causality="parameter" variability="fixed" initial="exact" description="How many of the segments segment&lt;s&gt; are obstacles (walls, polygon edges), a whole number from 0 to this build's capacity; the others are ignored">
      <Real unit="1" start="0"/>
    </ScalarVariable>
    <!-- index 64 -->
    <ScalarVariable name="circle1.cx" valueReference="63" causality="parameter" variability="fixed" initial="exact" description="x of the centre of circle 1 (a static obstacle)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 65 -->
    <ScalarVariable name="circle1.cy" valueReference="64" causality="parameter" variability="fixed" initial="exact" description="y of the centre of circle 1">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 66 -->
    <ScalarVariable name="circle1.r" valueReference="65" causality="parameter" variability="fixed" initial="exact" description="Radius of circle 1, &gt; 0">
      <Real unit="m" start="1"/>
    </ScalarVariable>
    <!-- index 67 -->
    <ScalarVariable name="circle2.cx" valueReference="66" causality="parameter" variability="fixed" initial="exact" description="x of the centre of circle 2 (a static obstacle)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 68 -->
    <ScalarVariable name="circle2.cy" valueReference="67" causality="parameter" variability="fixed" initial="exact" description="y of the centre of circle 2">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 69 -->
    <ScalarVariable name="circle2.r" valueReference="68" causality="parameter" variability="fixed" initial="exact" description="Radius of circle 2, &gt; 0">
      <Real unit="m" start="1"/>
    </ScalarVariable>
    <!-- index 70 -->
    <ScalarVariable name="circle3.cx" valueReference="69" causality="parameter" variability="fixed" initial="exact" description="x of the centre of circle 3 (a static obstacle)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 71 -->
    <ScalarVariable name="circle3.cy" valueReference="70" causality="parameter" variability="fixed" initial="exact" description="y of the centre of circle 3">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 72 -->
    <ScalarVariable name="circle3.r" valueReference="71" causality="parameter" variability="fixed" initial="exact" description="Radius of circle 3, &gt; 0">
      <Real unit="m" start="1"/>
    </ScalarVariable>
    <!-- index 73 -->
    <ScalarVariable name="circle4.cx" valueReference="72" causality="parameter" variability="fixed" initial="exact" description="x of the centre of circle 4 (a static obstacle)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 74 -->
    <ScalarVariable name="circle4.cy" valueReference="73" causality="parameter" variability="fixed" initial="exact" description="y of the centre of circle 4">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 75 -->
    <ScalarVariable name="circle4.r" valueReference="74" causality="parameter" variability="fixed" initial="exact" description="Radius of circle 4, &gt; 0">
      <Real unit="m" start="1"/>
    </ScalarVariable>
    <!-- index 76 -->
    <ScalarVariable name="segment1.ax" valueReference="75" causality="parameter" variability="fixed" initial="exact" description="x of end a of segment 1 (a static obstacle: a wall, a polygon's edge)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 77 -->
    <ScalarVariable name="segment1.ay" valueReference="76" causality="parameter" variability="fixed" initial="exact" description="y of end a of segment 1">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 78 -->
    <ScalarVariable name="segment1.bx" valueReference="77" causality="parameter" variability="fixed" initial="exact" description="x of end b of segment 1; |b - a| &gt;= 1e-9 m">
      <Real unit="m" start="1"/>
    </ScalarVariable>
    <!-- index 79 -->
    <ScalarVariable name="segment1.by" valueReference="78" causality="parameter" variability="fixed" initial="exact" description="y of end b of segment 1">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 80 -->
    <ScalarVariable name="segment2.ax" valueReference="79" causality="parameter" variability="fixed" initial="exact" description="x of end a of segment 2 (a static obstacle: a wall, a polygon's edge)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 81 -->
    <ScalarVariable name="segment2.ay" valueReference="80" causality="parameter" variability="fixed" initial="exact" description="y of end a of segment 2">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 82 -->
    <ScalarVariable name="segment2.bx" valueReference="81" causality="parameter" variability="fixed" initial="exact" description="x of end b of segment 2; |b - a| &gt;= 1e-9 m">
      <Real unit="m" start="1"/>
    </ScalarVariable>
    <!-- index 83 -->
    <ScalarVariable name="segment2.by" valueReference="82" causality="parameter" variability="fixed" initial="exact" description="y of end b of segment 2">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 84 -->
    <ScalarVariable name="segment3.ax" valueReference="83" causality="parameter" variability="fixed" initial="exact" description="x of end a of segment 3 (a static obstacle: a wall, a polygon's edge)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 85 -->
    <ScalarVariable name="segment3.ay" valueReference="84" causality="parameter" variability="fixed" initial="exact" description="y of end a of segment 3">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 86 -->
    <ScalarVariable name="segment3.bx" valueReference="85" causality="parameter" variability="fixed" initial="exact" description="x of end b of segment 3; |b - a| &gt;= 1e-9 m">
      <Real unit="m" start="1"/>
    </ScalarVariable>
    <!-- index 87 -->
    <ScalarVariable name="segment3.by" valueReference="86" causality="parameter" variability="fixed" initial="exact" description="y of end b of segment 3">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 88 -->
    <ScalarVariable name="segment4.ax" valueReference="87" causality="parameter" variability="fixed" initial="exact" description="x of end a of segment 4 (a static obstacle: a wall, a polygon's edge)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 89 -->
    <ScalarVariable name="segment4.ay" valueReference="88" causality="parameter" variability="fixed" initial="exact" description="y of end a of segment 4">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 90 -->
    <ScalarVariable name="segment4.bx" valueReference="89" causality="parameter" variability="fixed" initial="exact" description="x of end b of segment 4; |b - a| &gt;= 1e-9 m">
      <Real unit="m" start="1"/>
    </ScalarVariable>
    <!-- index 91 -->
    <ScalarVariable name="segment4.by" valueReference="90" causality="parameter" variability="fixed" initial="exact" description="y of end b of segment 4">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 92 -->
    <ScalarVariable name="segment5.ax" valueReference="91" causality="parameter" variability="fixed" initial="exact" description="x of end a of segment 5 (a static obstacle: a wall, a polygon's edge)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 93 -->
    <ScalarVariable name="segment5.ay" valueReference="92" causality="parameter" variability="fixed" initial="exact" description="y of end a of segment 5">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 94 -->
    <ScalarVariable name="segment5.bx" valueReference="93" causality="parameter" variability="fixed" initial="exact" description="x of end b of segment 5; |b - a| &gt;= 1e-9 m">
      <Real unit="m" start="1"/>
    </ScalarVariable>
    <!-- index 95 -->
    <ScalarVariable name="segment5.by" valueReference="94" causality="parameter" variability="fixed" initial="exact" description="y of end b of segment 5">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 96 -->
    <ScalarVariable name="segment6.ax" valueReference="95" causality="parameter" variability="fixed" initial="exact" description="x of end a of segment 6 (a static obstacle: a wall, a polygon's edge)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 97 -->
    <ScalarVariable name="segment6.ay" valueReference="96" causality="parameter" variability="fixed" initial="exact" description="y of end a of segment 6">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 98 -->
    <ScalarVariable name="segment6.bx" valueReference="97" causality="parameter" variability="fixed" initial="exact" description="x of end b of segment 6; |b - a| &gt;= 1e-9 m">
      <Real unit="m" start="1"/>
    </ScalarVariable>
    <!-- index 99 -->
    <ScalarVariable name="segment6.by" valueReference="98" causality="parameter" variability="fixed" initial="exact" description="y of end b of segment 6">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 100 -->
    <ScalarVariable name="segment7.ax" valueReference="99" causality="parameter" variability="fixed" initial="exact" description="x of end a of segment 7 (a static obstacle: a wall, a polygon's edge)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 101 -->
    <ScalarVariable name="segment7.ay" valueReference="100" causality="parameter" variability="fixed" initial="exact" description="y of end a of segment 7">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 102 -->
    <ScalarVariable name="segment7.bx" valueReference="101" causality="parameter" variability="fixed" initial="exact" description="x of end b of segment 7; |b - a| &gt;= 1e-9 m">
      <Real unit="m" start="1"/>
    </ScalarVariable>
    <!-- index 103 -->
    <ScalarVariable name="segment7.by" valueReference="102" causality="parameter" variability="fixed" initial="exact" description="y of end b of segment 7">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 104 -->
    <ScalarVariable name="segment8.ax" valueReference="103" causality="parameter" variability="fixed" initial="exact" description="x of end a of segment 8 (a static obstacle: a wall, a polygon's edge)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 105 -->
    <ScalarVariable name="segment8.ay" valueReference="104" causality="parameter" variability="fixed" initial="exact" description="y of end a of segment 8">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 106 -->
    <ScalarVariable name="segment8.bx" valueReference="105" causality="parameter" variability="fixed" initial="exact" description="x of end b of segment 8; |b - a| &gt;= 1e-9 m">
      <Real unit="m" start="1"/>
    </ScalarVariable>
    <!-- index 107 -->
    <ScalarVariable name="segment8.by" valueReference="106" causality="parameter" variability="fixed" initial="exact" description="y of end b of segment 8">
      <Real unit="m" start="0"/>
    </ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="13" dependencies="6 7 8 9 10 20 21 22 23 34 35 36 37 48 49 50 51"/>
      <Unknown index="14" dependencies="6 7 8 9 10 20 21 22 23 34 35 36 37 48 49 50 51"/>
      <Unknown index="27" dependencies="6 7 8 9 20 21 22 23 24 34 35 36 37 48 49 50 51"/>
      <Unknown index="28" dependencies="6 7 8 9 20 21 22 23 24 34 35 36 37 48 49 50 51"/>
      <Unknown index="41" dependencies="6 7 8 9 20 21 22 23 34 35 36 37 38 48 49 50 51"/>
      <Unknown index="42" dependencies="6 7 8 9 20 21 22 23 34 35 36 37 38 48 49 50 51"/>
      <Unknown index="55" dependencies="6 7 8 9 20 21 22 23 34 35 36 37 48 49 50 51 52"/>
      <Unknown index="56" dependencies="6 7 8 9 20 21 22 23 34 35 36 37 48 49 50 51 52"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="13" dependencies="2 4 5 6 7 8 9 10 11 12 15 16 17 18 19 20 21 22 23 25 26 29 30 31 32 33 34 35 36 37 39 40 43 44 45 46 47 48 49 50 51 53 54 57 58 59 60 61 62 63 64 65 66 67 68 69 70 71 72 73 74 75 76 77 78 79 80 81 82 83 84 85 86 87 88 89 90 91 92 93 94 95 96 97 98 99 100 101 102 103 104 105 106 107"/>
      <Unknown index="14" dependencies="2 3 4 5 6 7 8 9 10 11 12 15 16 17 18 19 20 21 22 23 25 26 29 30 31 32 33 34 35 36 37 39 40 43 44 45 46 47 48 49 50 51 53 54 57 58 59 60 61 62 63 64 65 66 67 68 69 70 71 72 73 74 75 76 77 78 79 80 81 82 83 84 85 86 87 88 89 90 91 92 93 94 95 96 97 98 99 100 101 102 103 104 105 106 107"/>
      <Unknown index="27" dependencies="2 4 5 6 7 8 9 11 12 15 16 17 18 19 20 21 22 23 24 25 26 29 30 31 32 33 34 35 36 37 39 40 43 44 45 46 47 48 49 50 51 53 54 57 58 59 60 61 62 63 64 65 66 67 68 69 70 71 72 73 74 75 76 77 78 79 80 81 82 83 84 85 86 87 88 89 90 91 92 93 94 95 96 97 98 99 100 101 102 103 104 105 106 107"/>
      <Unknown index="28" dependencies="2 3 4 5 6 7 8 9 11 12 15 16 17 18 19 20 21 22 23 24 25 26 29 30 31 32 33 34 35 36 37 39 40 43 44 45 46 47 48 49 50 51 53 54 57 58 59 60 61 62 63 64 65 66 67 68 69 70 71 72 73 74 75 76 77 78 79 80 81 82 83 84 85 86 87 88 89 90 91 92 93 94 95 96 97 98 99 100 101 102 103 104 105 106 107"/>
      <Unknown index="41" dependencies="2 4 5 6 7 8 9 11 12 15 16 17 18 19 20 21 22 23 25 26 29 30 31 32 33 34 35 36 37 38 39 40 43 44 45 46 47 48 49 50 51 53 54 57 58 59 60 61 62 63 64 65 66 67 68 69 70 71 72 73 74 75 76 77 78 79 80 81 82 83 84 85 86 87 88 89 90 91 92 93 94 95 96 97 98 99 100 101 102 103 104 105 106 107"/>
      <Unknown index="42" dependencies="2 3 4 5 6 7 8 9 11 12 15 16 17 18 19 20 21 22 23 25 26 29 30 31 32 33 34 35 36 37 38 39 40 43 44 45 46 47 48 49 50 51 53 54 57 58 59 60 61 62 63 64 65 66 67 68 69 70 71 72 73 74 75 76 77 78 79 80 81 82 83 84 85 86 87 88 89 90 91 92 93 94 95 96 97 98 99 100 101 102 103 104 105 106 107"/>
      <Unknown index="55" dependencies="2 4 5 6 7 8 9 11 12 15 16 17 18 19 20 21 22 23 25 26 29 30 31 32 33 34 35 36 37 39 40 43 44 45 46 47 48 49 50 51 52 53 54 57 58 59 60 61 62 63 64 65 66 67 68 69 70 71 72 73 74 75 76 77 78 79 80 81 82 83 84 85 86 87 88 89 90 91 92 93 94 95 96 97 98 99 100 101 102 103 104 105 106 107"/>
      <Unknown index="56" dependencies="2 3 4 5 6 7 8 9 11 12 15 16 17 18 19 20 21 22 23 25 26 29 30 31 32 33 34 35 36 37 39 40 43 44 45 46 47 48 49 50 51 52 53 54 57 58 59 60 61 62 63 64 65 66 67 68 69 70 71 72 73 74 75 76 77 78 79 80 81 82 83 84 85 86 87 88 89 90 91 92 93 94 95 96 97 98 99 100 101 102 103 104 105 106 107"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>
