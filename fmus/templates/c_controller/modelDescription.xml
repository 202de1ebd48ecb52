<?xml version="1.0" encoding="UTF-8"?>
<!-- The controller of hold_controller.c: keep each valueReference equal to its index in the
     C file's variable table, and the guid equal to its MODEL_GUID. -->
<fmiModelDescription fmiVersion="2.0" modelName="HoldControllerC" guid="{5f0c2a8e-4b1d-4e7a-9c3f-6d2b8a1e0f47}"
    description="Holds the motor at its start angle: spring torque fed forward plus a PD loop (C)"
    generationTool="hopper-cosim's C controller template" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="HoldControllerC" canHandleVariableCommunicationStepSize="true"
      canGetAndSetFMUstate="true" canSerializeFMUstate="true"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
    <Unit name="rad/s"><BaseUnit rad="1" s="-1"/></Unit>
    <Unit name="N/m"><BaseUnit kg="1" s="-2"/></Unit>
    <Unit name="N.m"><BaseUnit kg="1" m="2" s="-2"/></Unit>
    <Unit name="N.m/rad"><BaseUnit kg="1" m="2" s="-2" rad="-1"/></Unit>
    <Unit name="N.m.s/rad"><BaseUnit kg="1" m="2" s="-1" rad="-1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="Errors: unknown value references, inputs that are not finite"/>
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="1.0" stepSize="0.001"/>
  <ModelVariables>
    <ScalarVariable name="spring_stiffness" valueReference="0" causality="parameter" variability="fixed" initial="exact"
        description="leg spring stiffness k [N/m]"><Real start="10000.0" unit="N/m"/></ScalarVariable>
    <ScalarVariable name="output_radius" valueReference="1" causality="parameter" variability="fixed" initial="exact"
        description="transmission output radius r [m]"><Real start="0.4" unit="m"/></ScalarVariable>
    <ScalarVariable name="gear_ratio" valueReference="2" causality="parameter" variability="fixed" initial="exact"
        description="gear ratio G [-]"><Real start="17.25"/></ScalarVariable>
    <ScalarVariable name="kp" valueReference="3" causality="parameter" variability="fixed" initial="exact"
        description="PD gain on the motor angle [N.m/rad]"><Real start="100.0" unit="N.m/rad"/></ScalarVariable>
    <ScalarVariable name="kd" valueReference="4" causality="parameter" variability="fixed" initial="exact"
        description="PD gain on the motor velocity [N.m.s/rad]"><Real start="1.2" unit="N.m.s/rad"/></ScalarVariable>
    <ScalarVariable name="spring_deflection" valueReference="5" causality="input" variability="continuous"
        description="compression of the leg spring [m]"><Real start="0.0" unit="m"/></ScalarVariable>
    <ScalarVariable name="spring_deflection_rate" valueReference="6" causality="input" variability="continuous"
        description="its rate [m/s]"><Real start="0.0" unit="m/s"/></ScalarVariable>
    <ScalarVariable name="motor_angle" valueReference="7" causality="input" variability="continuous"
        description="motor-side angle theta [rad]"><Real start="0.0" unit="rad"/></ScalarVariable>
    <ScalarVariable name="motor_velocity" valueReference="8" causality="input" variability="continuous"
        description="its rate [rad/s]"><Real start="0.0" unit="rad/s"/></ScalarVariable>
    <ScalarVariable name="motor_torque" valueReference="9" causality="output" variability="continuous" initial="exact"
        description="torque command, held over the next step [N.m]"><Real start="0.0" unit="N.m"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <!-- Computed in doStep from the inputs set before it: no direct feedthrough. -->
      <Unknown index="10" dependencies=""/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
