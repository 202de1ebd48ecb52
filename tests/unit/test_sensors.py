"""The sensor model, channel by channel, against what each error source means."""

from __future__ import annotations

import math
import statistics

import pytest

from plant.sensors import CHANNELS, ChannelErrors, SensorParameters, Sensors

TRUE = (1.25e-3, -0.07, 0.4, -3.5)  # deflection [m], its rate [m/s], motor angle [rad], velocity [rad/s]


def sensors(**channels) -> Sensors:
    return Sensors(SensorParameters({name: ChannelErrors(**errors) for name, errors in channels.items()}))


def test_ideal_sensors_hand_on_every_value_bit_for_bit_even_the_sign_of_zero():
    ideal = Sensors(SensorParameters())
    assert SensorParameters().ideal
    for k, values in enumerate([TRUE, (-0.0, 0.0, -0.0, 1e-300), (math.pi, -math.e, 1e9, -1e-9)]):
        seen = ideal.sample(1e-3 * k, values)
        assert [math.copysign(1, v) for v in seen] == [math.copysign(1, v) for v in values] and seen == values


def test_offset_and_gain_error():
    model = sensors(spring_deflection={"offset": 1e-4}, motor_velocity={"gain_error": 0.02})
    seen = model.sample(0.0, TRUE)
    assert seen[0] == pytest.approx(TRUE[0] + 1e-4, rel=1e-15)
    assert seen[3] == pytest.approx(TRUE[3] * 1.02, rel=1e-15)
    assert seen[1:3] == TRUE[1:3]


def test_noise_has_its_standard_deviation_is_white_and_is_the_same_for_the_same_seed():
    sigma = 5e-5
    draws = [sensors(spring_deflection={"noise": sigma}).sample(0.0, (0.0, 0.0, 0.0, 0.0))[0]]  # sample 0 of a fresh model
    model = sensors(spring_deflection={"noise": sigma})
    values = [model.sample(1e-3 * k, (0.0, 0.0, 0.0, 0.0))[0] for k in range(20000)]
    assert values[0] == draws[0]
    n = len(values)
    assert abs(statistics.fmean(values)) < 4 * sigma / math.sqrt(n)  # 4 standard errors
    # The sample standard deviation of 20000 normal draws is within 2 % of sigma (4 of its standard errors, 0.5 %).
    assert statistics.stdev(values) == pytest.approx(sigma, rel=0.02)
    lag1 = sum(a * b for a, b in zip(values, values[1:])) / (n - 1) / sigma**2
    assert abs(lag1) < 4 / math.sqrt(n)  # white: no correlation from one sample to the next
    again = sensors(spring_deflection={"noise": sigma})
    assert [again.sample(1e-3 * k, (0.0,) * 4)[0] for k in range(300)] == values[:300]
    other = Sensors(SensorParameters({"spring_deflection": ChannelErrors(noise=sigma)}, seed=1))
    assert [other.sample(1e-3 * k, (0.0,) * 4)[0] for k in range(300)] != values[:300]
    # Channels draw apart: the same seed does not put the same noise on two channels.
    both = sensors(spring_deflection={"noise": 1.0}, motor_angle={"noise": 1.0})
    pairs = [both.sample(0.0, (0.0,) * 4) for _ in range(50)]
    assert [p[0] for p in pairs] != [p[2] for p in pairs]


def test_the_noise_of_a_sample_depends_on_its_number_only():
    model = sensors(motor_angle={"noise": 1e-3})
    first = [model.sample(1e-3 * k, TRUE)[2] for k in range(600)]
    # Rolled back to sample 300 and redone: the same numbers (blocks of 256 are crossed).
    model.reset()
    for k in range(300):
        model.sample(1e-3 * k, TRUE)
    saved = model.state()
    model.preview(0.3, TRUE)
    again = [model.sample(1e-3 * k, TRUE)[2] for k in range(300, 600)]
    model.restore(saved)
    assert again == first[300:] == [model.sample(1e-3 * k, TRUE)[2] for k in range(300, 600)]


def test_quantization_rounds_to_the_resolution_and_encoder_counts_set_the_angle_resolution():
    model = sensors(spring_deflection={"resolution": 1e-5})
    assert model.sample(0.0, (1.26e-5, 0.0, 0.0, 0.0))[0] == pytest.approx(1e-5)
    assert model.sample(0.0, (-1.26e-5, 0.0, 0.0, 0.0))[0] == pytest.approx(-1e-5)
    encoder = Sensors(SensorParameters(encoder_counts=4096))
    step = 2 * math.pi / 4096
    for angle in (0.0, 0.4, -1.23456, 10 * step + 0.49 * step):
        measured = encoder.sample(0.0, (0.0, 0.0, angle, 0.0))[2]
        assert abs(measured - angle) <= step / 2 * (1 + 1e-12)
        assert measured / step == pytest.approx(round(measured / step), abs=1e-9)
    with pytest.raises(ValueError, match="not both"):
        SensorParameters({"motor_angle": ChannelErrors(resolution=1e-3)}, encoder_counts=4096)


def test_a_delay_of_d_samples_shows_sample_k_minus_d_and_the_first_until_then():
    model = sensors(motor_angle={"delay": 2})
    seen = [model.sample(1e-3 * k, (0.0, 0.0, float(k), 0.0))[2] for k in range(6)]
    assert seen == [0.0, 0.0, 0.0, 1.0, 2.0, 3.0]


def test_rates_from_positions_difference_the_measured_positions():
    model = Sensors(SensorParameters({"spring_deflection": ChannelErrors(resolution=1e-4)}, rates_from_positions=True))
    first = model.sample(0.0, (1.0e-3, 9.0, 0.0, 9.0))
    assert first[1] == 0.0 and first[3] == 0.0  # nothing to difference yet; the true rates are not read
    second = model.sample(2e-3, (1.26e-3, 9.0, 0.01, 9.0))
    assert second[1] == pytest.approx((1.3e-3 - 1.0e-3) / 2e-3)
    assert second[3] == pytest.approx(0.01 / 2e-3)


@pytest.mark.parametrize("errors, fragment", [
    ({"noise": -1.0}, "must be >= 0"), ({"resolution": -1e-3}, "must be >= 0"), ({"gain_error": -1.0}, "must be > -1"),
    ({"delay": -1}, "whole number of samples"), ({"offset": math.inf}, "must be finite"),
])
def test_bad_errors_are_refused_naming_the_channel(errors, fragment):
    with pytest.raises(ValueError, match=fragment):
        SensorParameters({"motor_velocity": ChannelErrors(**errors)})
    with pytest.raises(ValueError, match="no sensor channel 'toe_force'"):
        SensorParameters({"toe_force": ChannelErrors()})
    assert CHANNELS == ("spring_deflection", "spring_deflection_rate", "motor_angle", "motor_velocity")
