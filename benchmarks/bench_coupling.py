"""Beyond explicit coupling, measured side by side on the two-mass oscillator (C test FMUs of
tests/support/c_test_fmus.py, against its monolithic solution):

- the algebraic loop (mc = 0.8): Jacobi against the iterative coupling, error and wall time
  at three steps, iterations per step with Aitken relaxation and with the plain fixed point;
- the error estimate against the true error (a run at h / 64), RMS and largest, at three steps,
  on the oscillator and on the hopper's soft run (the body height);
- step control against the finest fixed step: largest error, macro steps, rejected steps.

    python benchmarks/bench_coupling.py
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import machine

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from support.c_test_fmus import build_oscillator_fmus  # noqa: E402

from cosim.engine.coupling.iterative import LoopSettings  # noqa: E402
from cosim.engine.coupling.step_control import StepControl  # noqa: E402
from cosim.engine.master import Master  # noqa: E402
from cosim.system.spec import load_system  # noqa: E402


def system(folder: Path, fmus: dict, mass: str, loop: bool, start: str = "") -> object:
    text = (f'[experiment]\nstop = 10.0\nstep = 0.01\n\n[[components]]\nname = "a"\nfmu = "{fmus[mass]}"\n\n'
            f'[[components]]\nname = "b"\nfmu = "{fmus["Coupler"]}"\n{start}\n')
    for source, target in [("a.x1", "b.x1"), ("a.v1", "b.v1"), ("b.F", "a.F")] + ([("a.a1", "b.a1")] if loop else []):
        text += f'\n[[connections]]\nfrom = "{source}"\nto = "{target}"\n'
    path = folder / f"{mass}-{loop}.toml"
    path.write_text(text)
    return load_system(path)


def monolithic(times, mc=0.0, d=0.1):
    from scipy.linalg import expm

    m1, m2, k1, k2, kc, dc = 1.0 + mc, 1.0, 10.0, 10.0, 100.0, 1.0
    a = np.array([[0, 1, 0, 0], [-(k1 + kc) / m1, -(d + dc) / m1, kc / m1, dc / m1],
                  [0, 0, 0, 1], [kc / m2, dc / m2, -(k2 + kc) / m2, -(d + dc) / m2]])
    return np.array([(expm(a * t) @ np.array([0.1, 0, 0, 0]))[0] for t in times])


def timed(master: Master):
    started = time.perf_counter()
    result = master.run()
    return result, time.perf_counter() - started


def main() -> None:
    print(f"machine: {machine()}")
    folder = Path(tempfile.mkdtemp())
    fmus = build_oscillator_fmus(folder)
    loop = system(folder, fmus, "MassAcc", True, "start = { mc = 0.8 }")
    print("\nalgebraic loop (mc = 0.8), largest error of x1 [m] against the monolithic solution, 10 s")
    print(f"{'step [s]':>9} {'jacobi':>11} {'iterative':>11} {'ratio':>7} {'jacobi':>9} {'iterative':>10} {'iter/step':>10}")
    for h in (0.01, 0.005, 0.0025):
        jacobi, t_j = timed(Master(loop.with_experiment(coupling="jacobi", step=h)))
        iterative, t_i = timed(Master(loop.with_experiment(coupling="iterative", step=h)))
        e_j = np.max(np.abs(jacobi["a.x1"] - monolithic(jacobi.time, 0.8)))
        e_i = np.max(np.abs(iterative["a.x1"] - monolithic(iterative.time, 0.8)))
        print(f"{h:9g} {e_j:11.3e} {e_i:11.3e} {e_j / e_i:7.0f} {1e3 * t_j:7.1f}ms {1e3 * t_i:8.1f}ms "
              f"{np.mean(iterative.metadata['iterations']):10.2f}")
    for relaxation in ("aitken", "none"):
        master = Master(loop.with_experiment(coupling="iterative"))
        master.initialize()
        master.algorithm.settings = LoopSettings(1e-10, 500, relaxation)
        result, _ = timed(master)
        print(f"relaxation {relaxation}: {np.mean(result.metadata['iterations']):.2f} iterations per step on average")

    plain = system(folder, fmus, "Mass", False)
    print("\nerror estimate of x1 against the true error (a run at h / 64)")
    print(f"{'step [s]':>9} {'RMS ratio':>10} {'max ratio':>10} {'plain run':>10} {'estimating':>11}")
    for h in (0.01, 0.005, 0.0025):
        estimated, t_e = timed(Master(plain.with_experiment(step=h), error_estimate=True))
        _, t_p = timed(Master(plain.with_experiment(step=h)))
        reference = Master(plain.with_experiment(step=h / 64)).run()
        true = estimated["a.x1"] - reference["a.x1"][::64]
        est = estimated["a.x1:error"]
        print(f"{h:9g} {np.sqrt(np.mean(est**2) / np.mean(true**2)):10.3f} {np.max(np.abs(est)) / np.max(np.abs(true)):10.3f} "
              f"{1e3 * t_p:8.1f}ms {1e3 * t_e:9.1f}ms")

    from cosim.hopper.systems import prepare_system

    print("\nerror estimate of the hopper's soft run, plant.body_height, against a run at h / 64")
    for h in (2e-3, 1e-3, 5e-4):
        run = prepare_system("soft", step_size=h)
        estimated = Master(run, error_estimate=True).run()
        reference = Master(prepare_system("soft", step_size=h / 64, stop_time=run.experiment.stop)).run()
        true = estimated["plant.body_height"] - np.interp(estimated.time, reference.time, reference["plant.body_height"])
        est = estimated["plant.body_height:error"]
        print(f"{h:9g} {np.sqrt(np.mean(est**2) / np.mean(true**2)):10.3f} {np.max(np.abs(est)) / np.max(np.abs(true)):10.3f}")

    damped = system(folder, fmus, "Mass", False, "start = { d2 = 3.0 }").with_start_values({"a.d1": 3.0}).with_experiment(step=1e-3)
    fine, t_f = timed(Master(damped))
    finest = np.max(np.abs(fine["a.x1"] - monolithic(fine.time, d=3.0)))
    print("\nstep control on the settling oscillator (damping 3 N.s/m on each mass), 10 s")
    print(f"fixed 1 ms: largest error {finest:.3e} m, {len(fine.time) - 1} macro steps, {1e3 * t_f:.0f} ms")
    for tolerance in (3e-3, 1e-3, 3e-4):
        controlled, t_c = timed(Master(damped, step_control=StepControl(tolerance, 64)))
        error = np.max(np.abs(controlled["a.x1"] - monolithic(controlled.time, d=3.0)))
        print(f"TOL {tolerance:g}: largest error {error:.3e} m, {len(controlled.metadata['macro_multiples'])} macro steps, "
              f"{len(controlled.metadata['rejected_steps'])} rejected, longest {max(controlled.metadata['macro_multiples'])} ms, "
              f"{1e3 * t_c:.0f} ms")


if __name__ == "__main__":
    main()
