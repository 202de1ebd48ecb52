"""The reference's analytic Jacobian is the derivative of its right-hand side.

Radau's Newton iterations use it: a wrong entry still converges, more slowly, so the results
would not show it. Here each mode's Jacobian is compared with central differences of the
right-hand side it belongs to (state: y, y', theta, theta', motor work).
"""

import numpy as np
import pytest

from controller import ForceControllerParameters, PredictiveControllerParameters
from cosim.analysis.reference.law import FLIGHT, FORCE
from cosim.analysis.reference.model import HopperOde, Mode
from plant import PlantParameters

STATE = np.array([0.17, -0.4, 0.012, 1.3, 0.02])  # in a stance, moving


def differences(ode, t, s, mode, step=1e-7):
    columns = []
    for j in range(5):
        delta = np.zeros(5)
        delta[j] = step * max(1.0, abs(s[j]))
        columns.append((np.array(ode.rhs(t, s + delta, mode)) - np.array(ode.rhs(t, s - delta, mode))) / (2 * delta[j]))
    return np.array(columns).T


@pytest.mark.parametrize("case, plant, controller, mode", [
    ("thesis law, stance on soft ground", PlantParameters(motor_locked=False), ForceControllerParameters(),
     Mode(True, FORCE, 0, 0.0, 2e-4, window_start=0.3)),
    ("thesis law, stance outside the nominal window", PlantParameters(motor_locked=False), ForceControllerParameters(),
     Mode(True, FORCE, 0, -0.05, 0.0)),
    ("thesis law, flight, retracting", PlantParameters(motor_locked=False), ForceControllerParameters(), Mode(False, FLIGHT, 0, 0.0, 0.0)),
    ("thesis law, saturated", PlantParameters(motor_locked=False), ForceControllerParameters(), Mode(True, FORCE, -1, 0.0, 0.0, 0.3)),
    ("sampled law, held torque", PlantParameters(motor_locked=False), PredictiveControllerParameters(),
     Mode(True, FORCE, 0, 0.0, 1e-4, held=3.5)),
    ("passive hopper", PlantParameters(), None, Mode(True, FLIGHT, 0, 0.0, 0.0)),
])
def test_the_jacobian_is_the_derivative_of_the_right_hand_side(case, plant, controller, mode):
    ode = HopperOde(plant, controller)
    t = 0.33
    analytic, numeric = ode.jacobian(t, STATE, mode), differences(ode, t, STATE, mode)
    scale = np.maximum(np.abs(numeric), 1.0)
    assert np.all(np.abs(analytic - numeric) <= 1e-6 * scale), f"{case}:\n{analytic}\n{numeric}"
