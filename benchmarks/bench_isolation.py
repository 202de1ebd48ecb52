"""What hosting an FMU in a process of its own costs (``isolate = true``, ``--isolate INSTANCE``).

Two measurements, side by side in one run:

- **per FMI call**: reading the plant's seven measurement outputs, and one doStep of 1 ms,
  in process and isolated (a round trip over the socket pair each); setting inputs is not
  answered, so it costs only the send;
- **the hopper's real-time factor**: the drop run at 1 kHz, the whole ``Master.run`` (which
  starts each isolated FMU's process: a Python interpreter importing the FMU) and the stepping
  alone, in process with the compiled pass, in process with the Python pass (what an isolated
  system steps with), with the plant isolated, and with plant, ground and controller isolated.

    python benchmarks/bench_isolation.py
"""

from __future__ import annotations

import time

from _common import best_of, machine, stepping_time

from cosim.engine.master import Master
from cosim.fmi import open_fmu_component
from cosim.fmi.builtin import resolve_builtin
from cosim.fmi.isolation import IsolatedComponent
from cosim.hopper.systems import prepare_system

OUTPUTS = ["spring_deflection", "spring_deflection_rate", "motor_angle", "motor_velocity", "body_height", "body_velocity",
           "spring_force"]


def per_call(component, calls: int = 5000) -> tuple[float, float, float]:
    """Mean cost of a read of OUTPUTS, of a write of the torque, and of a 1 ms doStep [s]."""
    component.instantiate()
    component.setup_experiment(0.0, 100.0)
    component.enter_initialization()
    component.exit_initialization()
    read = component.reader(OUTPUTS)
    write = component.writer(["motor_torque"])
    started = time.perf_counter()
    for _ in range(calls):
        read()
    reading = (time.perf_counter() - started) / calls
    started = time.perf_counter()
    for _ in range(calls):
        write([0.0])
    read()  # the writes are answered with the next call: wait for them
    writing = (time.perf_counter() - started) / calls
    started = time.perf_counter()
    t = 0.0
    for _ in range(calls):
        component.do_step(t, 1e-3)
        t += 1e-3
    stepping = (time.perf_counter() - started) / calls
    component.terminate()
    component.free()
    return reading, writing, stepping


def main() -> None:
    print(f"machine: {machine()}")
    plant = resolve_builtin("builtin:HopperPlant")
    local = per_call(open_fmu_component("plant", plant))
    isolated = per_call(IsolatedComponent("plant", plant))
    print(f"{'HopperPlant call':<28} {'in process':>12} {'isolated':>12} {'extra':>10}")
    for label, a, b in zip(("read 7 outputs", "set 1 input", "doStep 1 ms"), local, isolated):
        print(f"{label:<28} {1e6 * a:9.1f} us {1e6 * b:9.1f} us {1e6 * (b - a):7.1f} us")
    print()
    print(f"{'drop, 1 kHz, 3 hops (1.1 s)':<40} {'whole run':>10} {'RTF':>7} {'stepping':>10} {'RTF':>7}")
    cases = (("in process, compiled pass", (), True), ("in process, Python pass", (), False),
             ("plant isolated (Python pass)", ("plant",), True),
             ("plant, ground, controller isolated", ("plant", "ground", "controller"), True))
    for label, isolate, compiled in cases:
        system = prepare_system("drop", isolate=isolate)
        Master(system, compiled=compiled).run()  # build, warm up
        whole = best_of(lambda system=system, compiled=compiled: Master(system, compiled=compiled).run(), 3)
        stepping = min(stepping_time(system, compiled) for _ in range(3))
        simulated = system.experiment.stop - system.experiment.start
        print(f"{label:<40} {1e3 * whole:7.1f} ms {simulated / whole:6.1f}x {1e3 * stepping:7.1f} ms {simulated / stepping:6.1f}x")
    print("whole run: opening, instantiating (an isolated FMU's process starts there), stepping, freeing; stepping: the steps alone")


if __name__ == "__main__":
    main()
