"""The nominal profile and the force-control law as a sampled function."""

import math

import pytest

from controller import (
    FLIGHT_MODE,
    FORCE_MODE,
    ForceController,
    ForceControllerParameters,
    NominalHopper,
    bandwidth_of_gains,
    critically_damped_gains,
)

NOMINAL = NominalHopper()
J = 1.0 / 17.25**2
RHO = 0.4 / 17.25


def test_profile_is_zero_outside_the_window_and_continuous_at_its_edges():
    tf, ts, T = NOMINAL.fall_time, NOMINAL.stance_duration, NOMINAL.period
    assert NOMINAL.desired_force(0.5 * tf) == 0.0
    assert NOMINAL.desired_force(tf + 1e-9) == pytest.approx(0.0, abs=1e-4)
    assert NOMINAL.desired_force(tf + ts - 1e-9) == pytest.approx(0.0, abs=1e-4)
    assert NOMINAL.desired_force(tf + 0.5 * ts) == pytest.approx(NOMINAL.peak_force, rel=1e-12)
    assert NOMINAL.desired_force(2 * T + tf + 0.5 * ts) == pytest.approx(NOMINAL.peak_force, rel=1e-12)
    # Rate at touchdown is k v: the spring starts compressing at the touchdown speed.
    assert NOMINAL.desired_force_rate(tf + 1e-12) == pytest.approx(1e4 * NOMINAL.touchdown_speed, rel=1e-9)


def test_nominal_trajectory_is_continuous_and_periodic():
    tf, ts, T = NOMINAL.fall_time, NOMINAL.stance_duration, NOMINAL.period
    for edge in (tf, tf + ts):
        assert NOMINAL.body_height(edge - 1e-12) == pytest.approx(NOMINAL.body_height(edge + 1e-12), abs=1e-10)
        assert NOMINAL.body_velocity(edge - 1e-12) == pytest.approx(NOMINAL.body_velocity(edge + 1e-12), abs=1e-8)
    assert NOMINAL.body_height(tf + 0.5 * ts) == pytest.approx(NOMINAL.minimum_body_height, abs=1e-15)
    assert NOMINAL.body_height(1.3) == pytest.approx(NOMINAL.body_height(1.3 + 4 * T), abs=1e-12)


def test_impulse_of_the_profile_balances_gravity_over_a_period():
    n = 20000
    ts = NOMINAL.stance_duration
    impulse = sum(NOMINAL.stance_force((i + 0.5) * ts / n) for i in range(n)) * ts / n
    assert impulse == pytest.approx(NOMINAL.stance_impulse, rel=1e-8)


def test_gains_are_critically_damped_on_the_rotor_inertia():
    kp, kd = critically_damped_gains(J, 40.0)
    w = 2 * math.pi * 40.0
    assert kp == pytest.approx(J * w * w) and kd == pytest.approx(2 * J * w)
    assert kd**2 == pytest.approx(4 * J * kp)  # discriminant zero: double pole
    assert bandwidth_of_gains(J, kp) == pytest.approx(40.0)
    with pytest.raises(ValueError, match="bandwidth_hz"):
        critically_damped_gains(J, 0.0)
    p = ForceControllerParameters().with_bandwidths(20.0, 5.0)
    assert p.force_kp == pytest.approx(J * (2 * math.pi * 20.0) ** 2)
    assert p.retract_kd == pytest.approx(2 * J * 2 * math.pi * 5.0)


def test_on_the_nominal_profile_the_command_only_compensates_the_spring():
    law = ForceController()
    tf = NOMINAL.fall_time
    for s in (0.01, 0.05, 0.1):
        t = tf + s
        x = NOMINAL.compression(s)
        xdot = NOMINAL.stance_force_rate(s) / 1e4
        out = law(t, x, xdot, 0.0, 0.0)
        assert out.mode == FORCE_MODE
        assert out.desired_force == pytest.approx(1e4 * x)
        assert out.motor_torque == pytest.approx(RHO * 1e4 * x, rel=1e-12)


def test_force_error_extends_the_leg_and_flight_retracts_it():
    law = ForceController()
    t = NOMINAL.fall_time + 0.03
    # Less force than desired and the toe unloaded (ground dropped away): push the leg out.
    assert law(t, 0.0, 0.0, 0.0, 0.0).motor_torque > 0.0
    # Flight outside the window: PD back to theta0.
    out = law(0.05, 0.0, 0.0, 0.2, 0.0)
    assert out.mode == FLIGHT_MODE and out.desired_force == 0.0
    p = law.parameters
    assert out.motor_torque == pytest.approx(max(-p.motor_torque_limit, -p.retract_kp * 0.2))
    assert law(0.05, 0.0, 0.0, 0.0, 0.0).motor_torque == 0.0


def test_command_is_saturated():
    law = ForceController()
    assert law(NOMINAL.fall_time + 0.05, 0.0, 0.0, 0.0, 0.0).motor_torque == 25.0
    assert law(0.05, 0.0, 0.0, 100.0, 0.0).motor_torque == -25.0


@pytest.mark.parametrize("name, value", [("force_kp", -1.0), ("body_mass", 0.0), ("gear_ratio", math.nan), ("retract_kd", math.inf)])
def test_invalid_controller_parameters_are_refused(name, value):
    with pytest.raises(ValueError, match=name):
        ForceControllerParameters(**{name: value})


def test_nominal_hopper_must_start_in_flight():
    with pytest.raises(ValueError, match="initial_body_height"):
        NominalHopper(initial_body_height=0.1)


def test_array_forms_equal_the_scalar_ones():
    import numpy as np

    t = np.linspace(0.0, 3 * NOMINAL.period, 5001)
    assert NOMINAL.desired_force_array(t) == pytest.approx([NOMINAL.desired_force(v) for v in t], abs=1e-9)
    assert NOMINAL.body_height_array(t) == pytest.approx([NOMINAL.body_height(v) for v in t], abs=1e-12)


# ---- the law's size, against docs/physics.md section 3 computed here from the raw numbers ----------
# Nothing below comes from the controller package except the law under test: the defaults are
# docs/physics.md's parameters and the README's bandwidths (12 Hz force loop, 10 Hz retract loop).
_K, _R, _G, _M, _GRAVITY = 1.0e4, 0.40, 17.25, 10.0, 9.81
_J = 1.0 / _G**2  # I = 1 kg.m2 reflected to the output, J = I / G^2 on the motor side
_KP, _KD = _J * (2 * math.pi * 12.0) ** 2, 2 * _J * (2 * math.pi * 12.0)
_KPR, _KDR = _J * (2 * math.pi * 10.0) ** 2, 2 * _J * (2 * math.pi * 10.0)
_RHO = _R / _G


def _nominal_force_and_rate(s: float) -> tuple[float, float]:
    """F*(s) and its rate s after the nominal touchdown (docs/physics.md section 2)."""
    fall = math.sqrt(2 * (0.2275 - 0.15) / _GRAVITY)
    w = math.sqrt(_K / _M)
    static = _GRAVITY / w**2
    speed = _GRAVITY * fall
    amplitude, phase = math.hypot(static, speed / w), math.atan2(static, speed / w)
    return _K * (static + amplitude * math.sin(w * s - phase)), _K * amplitude * w * math.cos(w * s - phase)


def _fall_time() -> float:
    return math.sqrt(2 * (0.2275 - 0.15) / _GRAVITY)


def test_the_default_gains_are_the_readmes_bandwidths_on_the_rotor_inertia():
    p = ForceControllerParameters()
    for name, expected in (("force_kp", _KP), ("force_kd", _KD), ("retract_kp", _KPR), ("retract_kd", _KDR)):
        assert getattr(p, name) == pytest.approx(expected, rel=1e-12), name
    assert (round(_KP, 1), round(_KD, 3), round(_KPR, 1), round(_KDR, 3)) == (19.1, 0.507, 13.3, 0.422)  # as the README


def test_force_mode_with_a_force_error_and_a_rate_error_has_the_size_model_md_gives():
    s = 0.03  # 30 ms into the stance window
    desired, desired_rate = _nominal_force_and_rate(s)
    x, x_rate = desired / _K - 5e-4, desired_rate / _K + 0.01  # 5 N too little force, 100 N/s too fast
    measured = _K * x
    error = (_G / _R) * (desired - measured) / _K  # motor angle that would correct the spring
    error_rate = (_G / _R) * (desired_rate - _K * x_rate) / _K
    expected = _RHO * measured + _KP * error + _KD * error_rate
    assert abs(_KP * error) > 0.1 and abs(_KD * error_rate) > 0.1 and abs(expected) < 25.0  # both matter, unsaturated
    out = ForceController()(_fall_time() + s, x, x_rate, 0.3, -4.0)  # motor angle and speed play no part
    assert out.mode == FORCE_MODE and out.desired_force == pytest.approx(desired, rel=1e-12)
    assert out.motor_torque == pytest.approx(expected, rel=1e-12)


def test_flight_mode_retracts_with_the_retract_gains_alone():
    theta, omega = 0.1, -2.0
    out = ForceController()(0.05, 0.0, 0.3, theta, omega)  # before the first touchdown, unloaded
    assert out.mode == FLIGHT_MODE and out.desired_force == 0.0
    assert out.motor_torque == pytest.approx(_KPR * (0.0 - theta) - _KDR * omega, rel=1e-12)


def test_a_loaded_leg_outside_the_window_switches_to_force_mode_towards_zero_force():
    x, x_rate = 0.004, -0.1  # F_m = 40 N while F_d = 0 (the ground came early)
    out = ForceController()(0.05, x, x_rate, 0.1, 1.0)
    expected = _RHO * _K * x + _KP * (_G / _R) * (0.0 - _K * x) / _K + _KD * (_G / _R) * (0.0 - _K * x_rate) / _K
    assert out.mode == FORCE_MODE and out.desired_force == 0.0
    assert out.motor_torque == pytest.approx(expected, rel=1e-12)


def test_the_command_saturates_at_the_torque_limit_in_both_directions():
    law = ForceController()
    assert law(_fall_time() + 0.05, 0.0, -5.0, 0.0, 0.0).motor_torque == 25.0  # F_d far above F_m, rising
    assert law(0.05, 0.0, 0.0, 10.0, 0.0).motor_torque == -25.0  # a big retract error


def test_with_bandwidths_sets_all_four_gains():
    p = ForceControllerParameters(reflected_inertia=0.5).with_bandwidths(20.0, 30.0)
    rotor = 0.5 / 17.25**2
    assert (p.force_kp, p.force_kd) == pytest.approx(critically_damped_gains(rotor, 20.0), rel=1e-15)
    assert (p.retract_kp, p.retract_kd) == pytest.approx(critically_damped_gains(rotor, 30.0), rel=1e-15)


def test_the_nominal_leg_includes_the_actuator_at_the_start_angle():
    # theta0 = 0.5 rad extends the actuator by r/G * 0.5 = 11.6 mm: a shorter fall.
    nominal = ForceControllerParameters(initial_motor_angle=0.5).nominal()
    assert nominal.leg_length == pytest.approx(0.15 + RHO * 0.5, rel=1e-15)
    assert nominal.initial_body_height == 0.2275
    assert nominal.fall_time == pytest.approx(math.sqrt(2 * (0.2275 - 0.15 - RHO * 0.5) / 9.81), rel=1e-15)


def test_force_mode_starts_with_the_window_even_while_the_desired_force_is_tiny():
    law = ForceController()
    just_inside = NOMINAL.fall_time + 1e-7  # F_d about 1.2 mN: force mode, with its rate
    out = law(just_inside, 0.0, 0.0, 0.0, 0.0)
    assert 0.0 < out.desired_force < 1e-2 and out.mode == FORCE_MODE


def test_the_nominal_trajectory_repeats_every_period_at_the_analytic_values():
    T = NOMINAL.period
    for t in (0.05, NOMINAL.fall_time + 0.03, NOMINAL.fall_time + NOMINAL.stance_duration + 0.02):
        for hop in (0, 1, 4):
            assert NOMINAL.body_height(t + hop * T) == pytest.approx(NOMINAL.body_height(t), abs=1e-12)
    assert NOMINAL.body_height(3 * T + 0.05) == pytest.approx(0.2275 - 0.5 * 9.81 * 0.05**2, abs=1e-12)
    assert NOMINAL.desired_force(2 * T + NOMINAL.fall_time + NOMINAL.stance_duration / 2) == pytest.approx(
        NOMINAL.peak_force, rel=1e-3)


@pytest.mark.parametrize("build, message", [
    (lambda: NominalHopper(body_mass=-1.0), "NominalHopper.body_mass must be a finite number > 0, got -1.0"),
    (lambda: ForceControllerParameters(force_kd=-0.1), "ForceControllerParameters.force_kd must be >= 0, got -0.1"),
    (lambda: ForceControllerParameters(force_kp="1"), "ForceControllerParameters.force_kp must be a finite number, got '1'"),
    (lambda: critically_damped_gains(0.0, 10.0), "critically_damped_gains: rotor_inertia must be a finite number > 0, got 0.0"),
    (lambda: critically_damped_gains(1.0, math.nan), "critically_damped_gains: bandwidth_hz must be a finite number > 0, got nan"),
])
def test_invalid_numbers_are_named_with_their_value(build, message):
    with pytest.raises(ValueError) as error:
        build()
    assert str(error.value) == message
    assert ForceControllerParameters(force_kd=0.0).force_kd == 0.0  # zero gains are allowed
    assert NominalHopper(initial_body_height=0.150001).fall_time > 0.0  # any apex above the leg
