"""Every sample of a set of reference runs, bit for bit, against digests recorded from them.

Work that must not change behaviour (the loader serving values from C, the couplings' redesign,
speed work) changes none of these digests. Each digest is the SHA-256 of a run's column names
and the raw float64 bytes of its time and every column, so a change in the last bit of one
sample, or in the instant of one event, fails the case that shows it. The runs cover both
explicit couplings, the iterative one, multi-rate, FMI 2 and FMI 3, each force law and the
passive hopper, with and without the Sensors FMU, in process (the compiled pass and the Python
one) and isolated.

After a deliberate change of behaviour, record the digests again (and say why in the commit):

    python tests/engine/test_golden_outputs.py --record
"""

from __future__ import annotations

import argparse
import hashlib
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

DIGESTS = Path(__file__).resolve().parents[1] / "data" / "golden_digests.json"

# name: (prepare_system's words, Master's options, step multiples by instance)
CASES = {
    "drop-force-gauss-seidel": (dict(scenario="drop", controller="force"), {}, {}),
    "drop-force-jacobi": (dict(scenario="drop", controller="force", coupling="jacobi"), {}, {}),
    "soft-force-iterative": (dict(scenario="soft", controller="force", coupling="iterative", stop_time=0.6), {}, {}),
    "drop-force-python-pass": (dict(scenario="drop", controller="force", stop_time=0.6), dict(compiled=False), {}),
    "soft-force-fmi3-gauss-seidel": (dict(scenario="soft", controller="force", fmi_version="3"), {}, {}),
    "soft-force-fmi3-jacobi": (dict(scenario="soft", controller="force", coupling="jacobi", fmi_version="3"), {}, {}),
    "soft-force-multi-rate": (dict(scenario="soft", controller="force"), {}, {"controller": 2, "plant": 1}),
    "soft-force-multi-rate-jacobi": (dict(scenario="soft", controller="force", coupling="jacobi"), {}, {"controller": 3}),
    "soft-predictive-sensors": (dict(scenario="soft", controller="predictive", sensors=True), {}, {}),
    "drop-adaptive-sensors": (dict(scenario="drop", controller="adaptive", sensors=True), {}, {}),
    "random-passive": (dict(scenario="random", controller="passive"), {}, {}),
    "drop-force-isolated-controller": (dict(scenario="drop", controller="force", isolate=("controller",), stop_time=0.4),
                                       {}, {}),
    "soft-force-discard-retries": (dict(scenario="soft", controller="force", stop_time=0.6), dict(discard_retries=2), {}),
}


def run_digest(name: str) -> str:
    """The digest of case ``name``'s result (see the module's docstring)."""
    from cosim.engine.master import Master
    from cosim.hopper.systems import prepare_system

    words, options, multiples = CASES[name]
    system = prepare_system(**words)
    if multiples:
        system = replace(system, components=tuple(replace(c, step_multiple=multiples.get(c.name, 1))
                                                  for c in system.components))
    result = Master(system, **options).run()
    assert result.complete, name
    digest = hashlib.sha256()
    digest.update(np.ascontiguousarray(result.time, dtype=np.float64).tobytes())
    for column in sorted(result.columns):
        digest.update(column.encode() + b"\0")
        digest.update(np.ascontiguousarray(result.columns[column], dtype=np.float64).tobytes())
    return digest.hexdigest()


@pytest.mark.parametrize("name", sorted(CASES))
def test_every_sample_is_the_recorded_one(name):
    recorded = json.loads(DIGESTS.read_text())
    assert name in recorded, f"no digest recorded for {name}: python {Path(__file__).name} --record"
    assert run_digest(name) == recorded[name], f"{name}: the run's samples are not the recorded ones"


def test_every_case_has_a_digest_and_no_digest_is_stale():
    assert sorted(json.loads(DIGESTS.read_text())) == sorted(CASES)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--record", action="store_true", help=f"write the digests of every case to {DIGESTS.name}")
    arguments = parser.parse_args()
    digests = {name: run_digest(name) for name in sorted(CASES)}
    for name, value in digests.items():
        print(f"{value[:16]}  {name}")
    if arguments.record:
        DIGESTS.write_text(json.dumps(digests, indent=1, sort_keys=True) + "\n")
        print(f"recorded {len(digests)} digests in {DIGESTS}")
