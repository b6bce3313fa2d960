<?xml version="1.0" encoding="UTF-8"?>
<!-- FMI 2.0 model description of FaultPlant, the fault-injection plant of the
     tests. Value references must match the enum in config.h (checked by
     models/build.py); variables are listed in value-reference order, so
     index = valueReference + 1. -->
<fmiModelDescription
  fmiVersion="2.0"
  modelName="FaultPlant"
  guid="{7c1f4a52-93de-4b08-a6e1-5f2d8c0b7e34}"
  description="Kinematic unicycle with first-order lags on v and omega that fails on purpose (NaN, error status, segfault, abort, hang, refused parameter) at times set by parameters"
  generationTool="lvca-cosim models/build.py"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">

  <CoSimulation
    modelIdentifier="FaultPlant"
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
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="rad/s"><BaseUnit rad="1" s="-1"/></Unit>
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
    <ScalarVariable name="v_ref" valueReference="1" causality="input" variability="continuous" description="Commanded forward speed, held constant over each communication step">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="omega_ref" valueReference="2" causality="input" variability="continuous" description="Commanded yaw rate, held constant over each communication step">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="x" valueReference="3" causality="output" variability="continuous" initial="calculated" description="x coordinate; NaN from nan_at on">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="y" valueReference="4" causality="output" variability="continuous" initial="calculated" description="y coordinate; NaN from nan_at on">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="theta" valueReference="5" causality="output" variability="continuous" initial="calculated" description="Heading, unwrapped; NaN from nan_at on">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="v" valueReference="6" causality="output" variability="continuous" initial="calculated" description="Forward speed; NaN from nan_at on">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="omega" valueReference="7" causality="output" variability="continuous" initial="calculated" description="Yaw rate; NaN from nan_at on">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="x0" valueReference="8" causality="parameter" variability="fixed" initial="exact" description="Initial x coordinate">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="y0" valueReference="9" causality="parameter" variability="fixed" initial="exact" description="Initial y coordinate">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="theta0" valueReference="10" causality="parameter" variability="fixed" initial="exact" description="Initial heading">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="T_v" valueReference="11" causality="parameter" variability="fixed" initial="exact" description="Time constant of the first-order lag of v, > 0">
      <Real unit="s" start="0.1"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="T_w" valueReference="12" causality="parameter" variability="fixed" initial="exact" description="Time constant of the first-order lag of omega, > 0">
      <Real unit="s" start="0.1"/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="h_int" valueReference="13" causality="parameter" variability="fixed" initial="exact" description="Internal RK4 step: ceil(h/h_int) sub-steps per communication step">
      <Real unit="s" start="0.001"/>
    </ScalarVariable>
    <!-- index 15 -->
    <ScalarVariable name="m" valueReference="14" causality="parameter" variability="fixed" initial="exact" description="Mass; unused by the kinematics, refused unless > 0">
      <Real unit="kg" start="1"/>
    </ScalarVariable>
    <!-- index 16 -->
    <ScalarVariable name="nan_at" valueReference="15" causality="parameter" variability="fixed" initial="exact" description="Outputs read NaN from this time on; negative: never">
      <Real unit="s" start="-1"/>
    </ScalarVariable>
    <!-- index 17 -->
    <ScalarVariable name="error_at" valueReference="16" causality="parameter" variability="fixed" initial="exact" description="The doStep starting at or after this time returns fmi2Error; negative: never">
      <Real unit="s" start="-1"/>
    </ScalarVariable>
    <!-- index 18 -->
    <ScalarVariable name="segfault_at" valueReference="17" causality="parameter" variability="fixed" initial="exact" description="The doStep starting at or after this time writes through NULL (SIGSEGV); negative: never">
      <Real unit="s" start="-1"/>
    </ScalarVariable>
    <!-- index 19 -->
    <ScalarVariable name="abort_at" valueReference="18" causality="parameter" variability="fixed" initial="exact" description="The doStep starting at or after this time calls abort() (SIGABRT); negative: never">
      <Real unit="s" start="-1"/>
    </ScalarVariable>
    <!-- index 20 -->
    <ScalarVariable name="hang_at" valueReference="19" causality="parameter" variability="fixed" initial="exact" description="The doStep starting at or after this time sleeps forever; negative: never">
      <Real unit="s" start="-1"/>
    </ScalarVariable>
    <!-- index 21 -->
    <ScalarVariable name="refuse" valueReference="20" causality="parameter" variability="fixed" initial="exact" description="Setting it to anything but 0 is refused with a logged message">
      <Real start="0"/>
    </ScalarVariable>
    <!-- index 22 -->
    <ScalarVariable name="arm_x0_above" valueReference="21" causality="parameter" variability="fixed" initial="exact" description="The time faults are armed only when x0 > arm_x0_above">
      <Real unit="m" start="-1e+300"/>
    </ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="4" dependencies=""/>
      <Unknown index="5" dependencies=""/>
      <Unknown index="6" dependencies=""/>
      <Unknown index="7" dependencies=""/>
      <Unknown index="8" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="4" dependencies="9 16 22"/>
      <Unknown index="5" dependencies="10 16 22"/>
      <Unknown index="6" dependencies="11 16 22"/>
      <Unknown index="7" dependencies="16 22"/>
      <Unknown index="8" dependencies="16 22"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>
