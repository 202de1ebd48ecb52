"""What fewer FMI calls per step would save, measured on the force-controlled soft run at 1 kHz.

Two candidates:

- **skipping a set call whose values did not change** since the component's last one: counted on
  the inputs the Python pass writes in the run itself (the compiled pass skips them since this
  was measured: the saving is what those calls cost the pass that makes them);
- **reading only the connected outputs**, not every recorded one: what a get of the connected
  outputs costs against a get of all of them.

The cost of the calls is timed on the FMUs' own entry points (through ctypes, as the compiled
pass calls them), and each saving is printed as a share of the whole run (best of 7).

    python benchmarks/bench_fmi_calls.py
"""

from __future__ import annotations

import ctypes
import time

from _common import best_of, machine

from cosim.engine.master import Master
from cosim.engine.stepping.general import GeneralExecutor
from cosim.engine.stepping.native.gauss_seidel import ELEMENT_TYPES
from cosim.hopper.systems import prepare_system

CALLS = 20_000


def _timed_calls(version: int, element: str, function: int, instance: int, vrs: list[int], values: list) -> float:
    """Seconds per call of one get or set entry point with these value references."""
    ctype = ELEMENT_TYPES[element][1]
    vr_array = (ctypes.c_uint * len(vrs))(*vrs)
    buffer = (ctype * len(vrs))(*values)
    if version == 3:
        prototype = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t,
                                     ctypes.POINTER(ctype), ctypes.c_size_t)
        call = prototype(function)
        arguments = (ctypes.c_void_p(instance), vr_array, len(vrs), buffer, len(vrs))
    else:
        prototype = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t,
                                     ctypes.POINTER(ctype))
        call = prototype(function)
        arguments = (ctypes.c_void_p(instance), vr_array, len(vrs), buffer)
    best = float("inf")
    for _ in range(3):
        started = time.perf_counter()
        for _ in range(CALLS):
            call(*arguments)
        best = min(best, (time.perf_counter() - started) / CALLS)
    return best


def _written_inputs(system) -> dict[str, list[list]]:
    """Per component, the input values the Python pass wrote at each step of the run."""
    master = Master(system, compiled=False)
    master.initialize()
    written: dict[str, list[list]] = {}
    for name, port in master.ports.items():
        if port.write is not None:
            # The defaults bind this port's writer and log when the spy is made (one per port).
            def spy(values, write=port.write, log=written.setdefault(name, [])):  # noqa: B008
                log.append(list(values))
                write(values)
            port.write = spy
    master.stepper = GeneralExecutor(master.algorithm)  # it calls port.write at each step; the hoisted executor bound it already
    master.run()
    return written


def main() -> None:
    print(f"machine: {machine()}")
    system = prepare_system("soft", "force", step_size=1e-3)
    Master(system).run()  # build and warm up
    whole = best_of(lambda: Master(system).run(), 7)
    steps = round((system.experiment.stop - system.experiment.start) / system.experiment.step)
    print(f"soft/force, 1 kHz, {steps} steps: whole run (compiled pass) {1e3 * whole:.1f} ms")
    written = _written_inputs(system)

    master = Master(system)
    master.initialize()
    connected = {(c.source_instance, c.source_variable) for c in system.connections}
    skippable_cost = get_saving = 0.0
    print(f"{'component':<12} {'call':<24} {'us/call':>8} {'unchanged':>10}")
    for name, port in master.ports.items():
        calls = port.component.native_calls(port.outputs, port.inputs)
        log = written.get(name, [])
        for element, function, vrs, positions in calls.set:
            values = [log[0][p] for p in positions]
            cost = _timed_calls(calls.version, element, function, calls.instance, vrs, values)
            unchanged = sum(all(now[p] == before[p] for p in positions) for before, now in zip(log, log[1:]))
            skippable_cost += unchanged * cost
            print(f"{name:<12} {'set ' + element + ' x' + str(len(vrs)):<24} {1e6 * cost:8.2f} {unchanged:>6} of {len(log) - 1}")
        for element, function, vrs, positions in calls.get:
            values = [0] * len(vrs)
            every = _timed_calls(calls.version, element, function, calls.instance, vrs, values)
            wanted = [vr for vr, p in zip(vrs, positions) if (name, port.outputs[p]) in connected]
            needed = _timed_calls(calls.version, element, function, calls.instance, wanted, [0] * len(wanted)) if wanted else 0.0
            get_saving += steps * (every - needed)
            print(f"{name:<12} {'get ' + element + ' x' + str(len(vrs)):<24} {1e6 * every:8.2f}   "
                  f"connected only (x{len(wanted)}): {1e6 * needed:.2f} us")
    master.close()
    print()
    print(f"unchanged sets (the compiled pass skips them) cost {1e3 * skippable_cost:.2f} ms "
          f"({100 * skippable_cost / whole:.2f} % of the run)")
    print(f"reading only connected outputs would save {1e3 * get_saving:.2f} ms ({100 * get_saving / whole:.2f} % of the run),"
          " and leave the other outputs unrecorded")


if __name__ == "__main__":
    main()
