<?xml version="1.0" encoding="UTF-8"?>
<!-- FMI 2.0 model description of the KinematicLag plant. Value references must
     match the enum in config.h (checked by models/build.py and the tests);
     variables are listed in value-reference order, so index = valueReference + 1.
     The interface imitates a foreign FMU: km/h, degrees, no yaw-rate output. -->
<fmiModelDescription
  fmiVersion="2.0"
  modelName="KinematicLag"
  guid="{5d0f3c1e-8a47-4b2e-9c61-2f7e0b9a4d13}"
  description="Kinematic unicycle with first-order lags on the forward speed (with speed saturation and an acceleration limit) and on the yaw rate; speeds in km/h, angles in degrees"
  generationTool="lvca-cosim models/build.py"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">

  <CoSimulation
    modelIdentifier="KinematicLag"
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
    </SourceFiles>
  </CoSimulation>

  <UnitDefinitions>
    <Unit name="m">
      <BaseUnit m="1"/>
    </Unit>
    <Unit name="s">
      <BaseUnit s="1"/>
    </Unit>
    <!-- value in rad = 0.017453292519943295 (pi/180) * value in deg -->
    <Unit name="deg">
      <BaseUnit rad="1" factor="0.017453292519943295"/>
    </Unit>
    <Unit name="deg/s">
      <BaseUnit s="-1" rad="1" factor="0.017453292519943295"/>
    </Unit>
    <Unit name="m/s">
      <BaseUnit m="1" s="-1"/>
    </Unit>
    <!-- value in m/s = 0.2777777777777778 (1/3.6) * value in km/h -->
    <Unit name="km/h">
      <BaseUnit m="1" s="-1" factor="0.2777777777777778"/>
    </Unit>
    <Unit name="m/s2">
      <BaseUnit m="1" s="-2"/>
    </Unit>
  </UnitDefinitions>

  <LogCategories>
    <Category name="logStatusError" description="Errors: the call returned fmi2Error; the message says why"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.001"/>

  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="time" valueReference="0" causality="independent" description="Simulation time">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="speed_cmd" valueReference="1" causality="input" variability="continuous" description="Commanded forward speed, saturated to +-v_limit, held constant over each communication step">
      <Real unit="km/h" start="0"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="yaw_rate_cmd" valueReference="2" causality="input" variability="continuous" description="Commanded yaw rate, counter-clockwise positive, held constant over each communication step">
      <Real unit="deg/s" start="0"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="pos_x" valueReference="3" causality="output" variability="continuous" initial="calculated" description="x coordinate of the robot's reference point">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="pos_y" valueReference="4" causality="output" variability="continuous" initial="calculated" description="y coordinate of the robot's reference point">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="heading" valueReference="5" causality="output" variability="continuous" initial="calculated" description="Heading, counter-clockwise from the x axis; continuous, not wrapped to (-180, 180]">
      <Real unit="deg"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="speed" valueReference="6" causality="output" variability="continuous" initial="calculated" description="Forward speed">
      <Real unit="km/h"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="accel" valueReference="7" causality="output" variability="continuous" initial="calculated" description="Forward acceleration dv/dt, after the limit to +-a_max">
      <Real unit="m/s2"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="start_x" valueReference="8" causality="parameter" variability="fixed" initial="exact" description="Initial x coordinate">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="start_y" valueReference="9" causality="parameter" variability="fixed" initial="exact" description="Initial y coordinate">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="start_heading" valueReference="10" causality="parameter" variability="fixed" initial="exact" description="Initial heading, counter-clockwise from the x axis">
      <Real unit="deg" start="0"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="T_v" valueReference="11" causality="parameter" variability="fixed" initial="exact" description="Time constant of the first-order lag of the forward speed">
      <Real unit="s" start="0.3"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="T_w" valueReference="12" causality="parameter" variability="fixed" initial="exact" description="Time constant of the first-order lag of the yaw rate">
      <Real unit="s" start="0.1"/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="a_max" valueReference="13" causality="parameter" variability="fixed" initial="exact" description="Largest forward acceleration magnitude |dv/dt|">
      <Real unit="m/s2" start="0.5"/>
    </ScalarVariable>
    <!-- index 15 -->
    <ScalarVariable name="v_limit" valueReference="14" causality="parameter" variability="fixed" initial="exact" description="Largest forward speed magnitude: speed_cmd is saturated to +-v_limit">
      <Real unit="m/s" start="1"/>
    </ScalarVariable>
    <!-- index 16 -->
    <ScalarVariable name="h_int" valueReference="15" causality="parameter" variability="fixed" initial="exact" description="Internal RK4 step: a communication step h takes ceil(h/h_int) equal sub-steps">
      <Real unit="s" start="0.001"/>
    </ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="4" dependencies=""/>
      <Unknown index="5" dependencies=""/>
      <Unknown index="6" dependencies=""/>
      <Unknown index="7" dependencies=""/>
      <Unknown index="8" dependencies="2"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="4" dependencies="9"/>
      <Unknown index="5" dependencies="10"/>
      <Unknown index="6" dependencies="11"/>
      <Unknown index="7" dependencies=""/>
      <Unknown index="8" dependencies="2 12 14 15"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>
