"""The robot's sensors: what a controller measures of the four quantities it reads.

A channel turns the true value x of one quantity (spring deflection [m] and its rate [m/s],
motor angle [rad] and velocity [rad/s], motor side) into a measurement at each sensor sample k:

    v = (1 + gain_error) x + offset + noise * n_k        (n_k standard normal, seeded)
    y = resolution * round(v / resolution)                (when resolution > 0)

and the controller sees y_{k - delay} (held at the first sample until ``delay`` samples exist).
An error source at zero is skipped, not computed: ideal channels hand on x bit for bit (even
the sign of a zero). The motor angle's resolution can be given as encoder counts per motor
revolution (2 pi / counts; the plant's motor angle is on the motor side of the gear). With
``rates_from_positions`` the two rates are not measured but differenced from the measured
positions, as a robot without rate sensors does: (y_k - y_{k-1}) / (t_k - t_{k-1}), zero at the
first sample; the rate channels' own error parameters are then unused.

The noise of sample k of a channel is the same number whenever and however often it is asked
for: it is drawn from a generator seeded by (seed, channel, k // 256), in blocks of 256, so it
depends on the sample's number only, never on how the run was stepped or rolled back.

Standard library only, as the rest of :mod:`plant`.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field

__all__ = ["CHANNELS", "POSITIONS", "ChannelErrors", "SensorParameters", "Sensors"]

CHANNELS = ("spring_deflection", "spring_deflection_rate", "motor_angle", "motor_velocity")
# The rate channel each position channel differences into.
POSITIONS = {"spring_deflection": "spring_deflection_rate", "motor_angle": "motor_velocity"}
_BLOCK = 256


@dataclass(frozen=True)
class ChannelErrors:
    """The errors of one channel (all zero: ideal).

    Attributes
    ----------
    offset : float
        Constant added to the measurement [channel unit].
    gain_error : float
        Relative scale error: 0.01 reads 1 % high [1].
    noise : float
        Standard deviation of white noise, one draw per sample [channel unit].
    resolution : float
        Quantization step, 0 for none [channel unit].
    delay : int
        Whole samples the measurement arrives late [1].
    """

    offset: float = 0.0
    gain_error: float = 0.0
    noise: float = 0.0
    resolution: float = 0.0
    delay: int = 0

    def check(self, name: str) -> None:
        for attribute in ("offset", "gain_error", "noise", "resolution"):
            value = getattr(self, attribute)
            if not math.isfinite(value):
                raise ValueError(f"{name}_{attribute} = {value!r} must be finite")
        if self.noise < 0 or self.resolution < 0:
            raise ValueError(f"{name}: noise ({self.noise!r}) and resolution ({self.resolution!r}) must be >= 0")
        if self.gain_error <= -1:
            raise ValueError(f"{name}_gain_error = {self.gain_error!r} must be > -1 (a gain of zero or below measures nothing)")
        if isinstance(self.delay, bool) or not isinstance(self.delay, int) or self.delay < 0:
            raise ValueError(f"{name}_delay = {self.delay!r} must be a whole number of samples >= 0")


@dataclass(frozen=True)
class SensorParameters:
    """Every channel's errors and what the channels share.

    Attributes
    ----------
    channels : dict of str to ChannelErrors
        By name of :data:`CHANNELS`; a channel left out is ideal.
    seed : int
        Seed of every channel's noise.
    encoder_counts : int
        Encoder counts per motor revolution, 0 for none; sets the motor angle's resolution to
        2 pi / counts (then its ``resolution`` must be 0).
    rates_from_positions : bool
        Difference the measured positions into the rates instead of measuring them.
    """

    channels: dict = field(default_factory=dict)
    seed: int = 0
    encoder_counts: int = 0
    rates_from_positions: bool = False

    def __post_init__(self) -> None:
        unknown = set(self.channels) - set(CHANNELS)
        if unknown:
            raise ValueError(f"no sensor channel {sorted(unknown)[0]!r}; channels: {', '.join(CHANNELS)}")
        for name in CHANNELS:
            self.channel(name).check(name)
        if isinstance(self.encoder_counts, bool) or not isinstance(self.encoder_counts, int) or self.encoder_counts < 0:
            raise ValueError(f"encoder_counts = {self.encoder_counts!r} must be a whole number >= 0")
        if self.encoder_counts and self.channels.get("motor_angle", ChannelErrors()).resolution:
            raise ValueError("give the motor angle's resolution as encoder_counts or as motor_angle_resolution, not both")

    def channel(self, name: str) -> ChannelErrors:
        errors = self.channels.get(name, ChannelErrors())
        if name == "motor_angle" and self.encoder_counts:
            return ChannelErrors(errors.offset, errors.gain_error, errors.noise, 2.0 * math.pi / self.encoder_counts, errors.delay)
        return errors

    @property
    def ideal(self) -> bool:
        return not self.rates_from_positions and all(self.channel(name) == ChannelErrors() for name in CHANNELS)


class Sensors:
    """The four channels, sample by sample.

    Parameters
    ----------
    parameters : SensorParameters
    """

    def __init__(self, parameters: SensorParameters) -> None:
        self.parameters = parameters
        self._errors = [parameters.channel(name) for name in CHANNELS]
        self._keep = [e.delay + 1 for e in self._errors]
        self._blocks: dict[tuple[int, int], list[float]] = {}
        self.reset()

    def reset(self) -> None:
        """Forget every sample (the next one is sample 0)."""
        self.count = 0
        self._history: list[list[float]] = [[] for _ in CHANNELS]
        self._last: tuple[float, list[float]] | None = None  # time and measured positions of the last sample

    # -- one sample --------------------------------------------------------------------------------
    def noise(self, channel: int, sample: int) -> float:
        """The standard normal draw of ``sample`` on ``channel`` (the same number every time)."""
        block = sample // _BLOCK
        key = (channel, block)
        values = self._blocks.get(key)
        if values is None:
            generator = random.Random(f"hopper-cosim sensors {self.parameters.seed} {channel} {block}")
            values = [generator.gauss(0.0, 1.0) for _ in range(_BLOCK)]
            if len(self._blocks) > 16:
                self._blocks.clear()
            self._blocks[key] = values
        return values[sample % _BLOCK]

    def measure(self, channel: int, value: float, sample: int) -> float:
        """Channel ``channel``'s reading of the true ``value`` at ``sample``, before any delay."""
        errors = self._errors[channel]
        if errors.gain_error:
            value = value * (1.0 + errors.gain_error)
        if errors.offset:
            value = value + errors.offset
        if errors.noise:
            value = value + errors.noise * self.noise(channel, sample)
        if errors.resolution:
            value = errors.resolution * round(value / errors.resolution)
        return value

    def sample(self, time: float, true_values: tuple[float, float, float, float]) -> tuple[float, ...]:
        """Take the next sample at ``time`` [s] of the true values (in :data:`CHANNELS` order)
        and return what the controller sees, delays applied."""
        k = self.count
        measured = [self.measure(i, x, k) for i, x in enumerate(true_values)]
        if self.parameters.rates_from_positions:
            positions = [measured[CHANNELS.index(p)] for p in POSITIONS]
            for (position, rate), now in zip(POSITIONS.items(), positions):
                if self._last is None or time <= self._last[0]:
                    measured[CHANNELS.index(rate)] = 0.0
                else:
                    before = self._last[1][list(POSITIONS).index(position)]
                    measured[CHANNELS.index(rate)] = (now - before) / (time - self._last[0])
            self._last = (time, positions)
        self.count = k + 1
        seen = []
        for i, value in enumerate(measured):
            history = self._history[i]
            history.append(value)
            del history[:-self._keep[i]]
            seen.append(history[0] if len(history) < self._keep[i] else history[-self._keep[i]])
        return tuple(seen)

    def preview(self, time: float, true_values: tuple[float, float, float, float]) -> tuple[float, ...]:
        """What :meth:`sample` would return now, without taking the sample."""
        state = self.state()
        try:
            return self.sample(time, true_values)
        finally:
            self.restore(state)

    # -- state -------------------------------------------------------------------------------------
    def state(self) -> tuple:
        """Everything that changes from sample to sample, for :meth:`restore`."""
        return (self.count, [list(h) for h in self._history], None if self._last is None else (self._last[0], list(self._last[1])))

    def restore(self, state: tuple) -> None:
        self.count = state[0]
        self._history = [list(h) for h in state[1]]
        self._last = None if state[2] is None else (state[2][0], list(state[2][1]))
