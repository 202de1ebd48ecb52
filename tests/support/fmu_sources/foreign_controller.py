"""A controller FMU "from another vendor": the same law, other names, other units.

Inputs: deflection in mm, rates and angles named differently; output: torque in mN.m. A system
wires it to the plant through connections with factors, as SSP linear transformations do.
"""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

from controller import ForceController


class ForeignController(Fmi2Slave):
    description = "Force controller with foreign names and units (test FMU)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.law = ForceController()
        self.time = 0.0
        self.deflection_mm = 0.0
        self.compression_speed = 0.0
        self.shaft_angle = 0.0
        self.shaft_speed = 0.0
        for name in ("deflection_mm", "compression_speed", "shaft_angle", "shaft_speed"):
            self.register_variable(Real(name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        self.register_variable(Real("torque_mNm", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                    getter=lambda: 1000.0 * self.law(self.time, 1e-3 * self.deflection_mm,
                                                                     self.compression_speed, self.shaft_angle,
                                                                     self.shaft_speed).motor_torque))

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.time = start_time

    def do_step(self, current_time, step_size):
        self.time = current_time + step_size
        return True
