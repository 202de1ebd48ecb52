"""The metrics' fallback paths run on purpose: a result without events or event counters (a
recorded run from another tool) has its touchdowns, liftoffs and apexes found between samples."""

from __future__ import annotations

import numpy as np
from support.physics_loop import run_sampled

from controller import NominalHopper
from cosim.analysis.metrics import compute_metrics
from cosim.result import SimulationResult
from ground import scenario
from plant import PlantParameters

H = 1e-3
NOMINAL = NominalHopper()


def _without_events(run: dict) -> SimulationResult:
    """The passive run as another tool would record it: plant columns, no events, no counters."""
    columns = {f"plant.{name}": run[name] for name in ("body_height", "body_velocity", "motor_angle", "motor_velocity", "spring_force",
                                                        "mechanical_energy", "motor_work")}
    columns["plant.in_contact"] = (run["spring_force"] > 0.0).astype(float)
    zero = np.zeros_like(run["time"])
    # The locked motor does no work; the spring's power and deflection follow from its force.
    columns.update({"plant.motor_power": zero, "plant.applied_motor_torque": zero,
                    "plant.spring_deflection": run["spring_force"] / 1e4,
                    "plant.spring_power": run["spring_force"] * np.gradient(run["spring_force"] / 1e4, run["time"]),
                    "plant.stance_peak_force": np.maximum.accumulate(run["spring_force"])})
    return SimulationResult(run["time"], columns, [])


def test_apexes_without_event_counters_are_the_first_samples_past_the_true_apex():
    """The passive hopper's apexes are known exactly (the nominal hopper's); found from the samples,
    each is the first sample at or after it, never one before."""
    run = run_sampled(PlantParameters(motor_locked=True), scenario("undisturbed"), None, H, int(3 * NOMINAL.period / H))
    result = _without_events(run)
    assert not [c for c in result.columns if c.endswith("_count") or c.startswith("plant.last_")]
    metrics = compute_metrics(result, NOMINAL)
    apexes = [hop.apex_time for hop in metrics.hops if np.isfinite(hop.apex_time)]
    assert len(apexes) == 2
    for index, found in enumerate(apexes, start=1):
        late = found - NOMINAL.apex_time(index)
        assert 0.0 <= late < H, (index, late)
    for hop in metrics.hops:  # and each touchdown the first sample in contact
        nearest = min((NOMINAL.touchdown_time(k) for k in range(4)), key=lambda t: abs(t - hop.touchdown_time))
        assert 0.0 <= hop.touchdown_time - nearest < H, hop
