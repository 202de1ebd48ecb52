"""A pythonfmu FMU that fails on purpose, for the master's failure tests.

``behaviour``: 0 fine, 1 Discard from ``fail_time`` on, 2 raise (Fatal), 3 NaN output,
4 hang (sleep) in doStep. Output ``y`` is the time at the end of each step.
"""

import math
import time

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status


class Misbehaving(Fmi2Slave):
    description = "Test FMU that misbehaves on purpose"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.behaviour = 0
        self.fail_time = 0.5
        self.u = 0.0
        self.y = 0.0
        self.register_variable(Integer("behaviour", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("fail_time", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        self.register_variable(Real("y", causality=Fmi2Causality.output, variability=Fmi2Variability.continuous))

    def do_step(self, current_time, step_size):
        if current_time >= self.fail_time - 1e-12:
            if self.behaviour == 1:
                self.log(f"refusing the step at t = {current_time}", Fmi2Status.error)
                return False
            if self.behaviour == 2:
                raise RuntimeError(f"deliberate failure at t = {current_time}")
            if self.behaviour == 3:
                self.y = math.nan
                return True
            if self.behaviour == 4:
                time.sleep(60)
        self.y = current_time + step_size
        return True
