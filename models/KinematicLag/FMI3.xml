<?xml version="1.0" encoding="UTF-8"?>
<!-- FMI 3.0 model description of the KinematicLag plant. Value references must
     match the enum in config.h (checked by models/build.py and the tests).
     The interface imitates a foreign FMU: km/h, degrees, no yaw-rate output. -->
<fmiModelDescription
  fmiVersion="3.0"
  modelName="KinematicLag"
  instantiationToken="{5d0f3c1e-8a47-4b2e-9c61-2f7e0b9a4d13}"
  description="Kinematic unicycle with first-order lags on the forward speed (with speed saturation and an acceleration limit) and on the yaw rate; speeds in km/h, angles in degrees"
  generationTool="lvca-cosim models/build.py"
  variableNamingConvention="flat">

  <CoSimulation
    modelIdentifier="KinematicLag"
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
    <Category name="logStatusError" description="Errors: the call returned fmi3Error; the message says why"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.001"/>

  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s"
      description="Simulation time"/>
    <Float64 name="speed_cmd" valueReference="1" causality="input" variability="continuous" start="0" unit="km/h"
      description="Commanded forward speed, saturated to +-v_limit, held constant over each communication step"/>
    <Float64 name="yaw_rate_cmd" valueReference="2" causality="input" variability="continuous" start="0" unit="deg/s"
      description="Commanded yaw rate, counter-clockwise positive, held constant over each communication step"/>
    <Float64 name="pos_x" valueReference="3" causality="output" variability="continuous" initial="calculated" unit="m"
      description="x coordinate of the robot's reference point"/>
    <Float64 name="pos_y" valueReference="4" causality="output" variability="continuous" initial="calculated" unit="m"
      description="y coordinate of the robot's reference point"/>
    <Float64 name="heading" valueReference="5" causality="output" variability="continuous" initial="calculated" unit="deg"
      description="Heading, counter-clockwise from the x axis; continuous, not wrapped to (-180, 180]"/>
    <Float64 name="speed" valueReference="6" causality="output" variability="continuous" initial="calculated" unit="km/h"
      description="Forward speed"/>
    <Float64 name="accel" valueReference="7" causality="output" variability="continuous" initial="calculated" unit="m/s2"
      description="Forward acceleration dv/dt, after the limit to +-a_max"/>
    <Float64 name="start_x" valueReference="8" causality="parameter" variability="fixed" initial="exact" start="0" unit="m"
      description="Initial x coordinate"/>
    <Float64 name="start_y" valueReference="9" causality="parameter" variability="fixed" initial="exact" start="0" unit="m"
      description="Initial y coordinate"/>
    <Float64 name="start_heading" valueReference="10" causality="parameter" variability="fixed" initial="exact" start="0" unit="deg"
      description="Initial heading, counter-clockwise from the x axis"/>
    <Float64 name="T_v" valueReference="11" causality="parameter" variability="fixed" initial="exact" start="0.3" unit="s"
      description="Time constant of the first-order lag of the forward speed"/>
    <Float64 name="T_w" valueReference="12" causality="parameter" variability="fixed" initial="exact" start="0.1" unit="s"
      description="Time constant of the first-order lag of the yaw rate"/>
    <Float64 name="a_max" valueReference="13" causality="parameter" variability="fixed" initial="exact" start="0.5" unit="m/s2"
      description="Largest forward acceleration magnitude |dv/dt|"/>
    <Float64 name="v_limit" valueReference="14" causality="parameter" variability="fixed" initial="exact" start="1" unit="m/s"
      description="Largest forward speed magnitude: speed_cmd is saturated to +-v_limit"/>
    <Float64 name="h_int" valueReference="15" causality="parameter" variability="fixed" initial="exact" start="0.001" unit="s"
      description="Internal RK4 step: a communication step h takes ceil(h/h_int) equal sub-steps"/>
  </ModelVariables>

  <ModelStructure>
    <Output valueReference="3" dependencies=""/>
    <Output valueReference="4" dependencies=""/>
    <Output valueReference="5" dependencies=""/>
    <Output valueReference="6" dependencies=""/>
    <Output valueReference="7" dependencies="1"/>
    <InitialUnknown valueReference="3" dependencies="8"/>
    <InitialUnknown valueReference="4" dependencies="9"/>
    <InitialUnknown valueReference="5" dependencies="10"/>
    <InitialUnknown valueReference="6" dependencies=""/>
    <InitialUnknown valueReference="7" dependencies="1 11 13 14"/>
  </ModelStructure>

</fmiModelDescription>
