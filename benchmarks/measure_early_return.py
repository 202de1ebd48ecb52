"""Would FMI 3's early return at touchdown and liftoff change what a user of the sampled
controllers sees? Measured on the physics objects, side by side, in one run.

FMI 3 lets an FMU end a ``doStep`` early at an event (``earlyReturnAllowed``), so the master
exchanges values at the event itself instead of at the next communication point. For the plant
that would be its touchdowns and liftoffs. The controllers here are sampled at a fixed rate and
keep that semantics: an extra communication point hands the plant's outputs to the ground (and
the ground's surface back to the plant), never to the controller, which still reads and acts on
its 1 ms grid.

Each run is made twice, by the Gauss-Seidel loop of the co-simulation (plant steps, then ground
and controller read its outputs at the grid point):

- **grid**: as the master runs it today;
- **early return**: when a plant step crosses a touchdown or a liftoff, the plant stops at the
  event (exactly located, as it is inside a step), the ground takes a sample there, and the
  plant goes on to the grid point with the new surface and the held torque.

It prints, per law and scenario, the largest difference on the grid of the body height, the
motor angle and the torque command, the largest difference of the touchdown times, and how much
earlier the ground changed its surface.

    python benchmarks/measure_early_return.py
"""

from __future__ import annotations

from _common import machine

from controller import AdaptiveForceController, ForceController, PredictiveForceController
from cosim.analysis.cases import reference_case
from ground import GroundModel
from plant import HopperPlant

LAWS = {"force": ForceController, "predictive": PredictiveForceController, "adaptive": AdaptiveForceController}
EVENTS = ("touchdown", "liftoff")


def run(kind: str, scenario: str, step: float, hops: float, early_return: bool) -> dict:
    """One run of ``hops`` nominal periods; the grid samples, the touchdown times and the times
    the ground changed its surface."""
    case = reference_case(scenario, kind)
    plant, ground = HopperPlant(case.plant), GroundModel(case.schedule)
    law = LAWS[kind](case.controller)
    sampled = kind != "force"
    surface = ground.update(0.0, False, plant.outputs().toe_height)
    plant.reset(None, surface.height, surface.compliance)
    samples, touchdowns, changes = [], [], []
    steps = int(round(hops * case.nominal.period / step))
    for n in range(steps + 1):
        t = n * step
        out = plant.outputs()
        before = surface
        surface = ground.update(t, out.in_contact, out.toe_height)
        if surface != before:
            changes.append(t)
        measured = (out.spring_deflection, out.spring_deflection_rate, out.motor_angle, out.motor_velocity)
        command = law.evaluate(t, *measured) if sampled else law(t, *measured)
        samples.append((out.body_height, out.motor_angle, command.motor_torque))
        if n == steps:
            break
        saved = plant.snapshot()
        events = plant.step(step, command.motor_torque, surface.height, surface.compliance)
        touchdowns += [e.time for e in events if e.kind == "touchdown"]
        crossed = [e for e in events if e.kind in EVENTS]
        if early_return and crossed:
            # Stop at each event, sample the ground there, then go on with the held torque.
            plant.restore(saved)
            now, end = t, t + step
            for event in crossed:
                plant.step(event.time - now, command.motor_torque, surface.height, surface.compliance)
                now = event.time
                at = plant.outputs()
                before = surface
                surface = ground.update(now, at.in_contact, at.toe_height)
                if surface != before:
                    changes.append(now)
            plant.step(end - now, command.motor_torque, surface.height, surface.compliance)
        if sampled:
            law.advance(t, step)
    return {"samples": samples, "touchdowns": touchdowns, "changes": changes}


def largest(a: list, b: list) -> float:
    return max((abs(x - y) for x, y in zip(a, b)), default=0.0)


def differences(kind: str, scenario: str) -> dict:
    """The grid run against the early-return run of one law and scenario: the largest difference
    of the body height [m], the motor angle [rad], the torque [N.m] and the touchdown times [s]
    (inf when their counts differ), and how much earlier each change of the ground came [s]."""
    grid, early = (run(kind, scenario, 1e-3, 6.0, flag) for flag in (False, True))
    columns = [largest([s[i] for s in grid["samples"]], [s[i] for s in early["samples"]]) for i in range(3)]
    touchdowns = largest(grid["touchdowns"], early["touchdowns"])
    if len(grid["touchdowns"]) != len(early["touchdowns"]):
        touchdowns = float("inf")
    return {"body_height": columns[0], "motor_angle": columns[1], "torque": columns[2], "touchdowns": touchdowns,
            "earlier": [g - e for g, e in zip(grid["changes"], early["changes"])]}


def main() -> None:
    print(f"machine: {machine()}")
    print("early return at touchdown and liftoff against the 1 ms grid, 6 nominal periods; largest differences on the grid")
    print(f"{'law':<11} {'scenario':<12} {'body height [m]':>16} {'motor angle [rad]':>18} {'torque [N.m]':>13} "
          f"{'touchdowns [s]':>15} {'ground changes':>28}")
    for kind in LAWS:
        for scenario in ("undisturbed", "drop", "soft"):
            found = differences(kind, scenario)
            moved = found["earlier"]
            changes = (f"{len(moved)}, earlier by {1e3 * min(moved):.3f}-{1e3 * max(moved):.3f} ms" if moved else "none")
            print(f"{kind:<11} {scenario:<12} {found['body_height']:16.3g} {found['motor_angle']:18.3g} {found['torque']:13.3g} "
                  f"{found['touchdowns']:15.3g} {changes:>28}")


if __name__ == "__main__":
    main()
