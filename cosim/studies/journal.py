"""A sweep's journal: every finished run kept in the output folder the moment it finishes, so a
sweep whose process was killed resumes where it stopped.

The journal is the folder ``journal/`` beside the table: ``arguments.json`` (what the sweep was
asked: scenario, controller, grid, seeds, steps, coupling, start values, the FMUs' digest) and
one file per finished run, ``run-NNNNNN.pickle``, each written to a temporary name and renamed
(:mod:`toolchain.atomic`), so a file there is always whole. A run whose worker died is not
journaled: a resumed sweep runs it again. The journal is removed once the table and figure
are written.
"""

from __future__ import annotations

import json
import pickle
import shutil
from pathlib import Path

from cosim.errors import SystemDescriptionError
from toolchain.atomic import write_atomically

__all__ = ["Journal", "JOURNAL_FOLDER"]

JOURNAL_FOLDER = "journal"


class Journal:
    """The journal of one sweep in ``out_dir``.

    Parameters
    ----------
    out_dir : Path
        The sweep's output folder.
    arguments : dict
        What identifies the sweep (JSON-serializable); a resumed sweep must give the same.
    """

    def __init__(self, out_dir: Path, arguments: dict) -> None:
        self.folder = Path(out_dir) / JOURNAL_FOLDER
        self.arguments = json.loads(json.dumps(arguments))  # as it reads back from the file

    @staticmethod
    def exists_in(out_dir: Path) -> bool:
        return (Path(out_dir) / JOURNAL_FOLDER / "arguments.json").exists()

    def finished_runs(self) -> int:
        return sum(1 for _ in self.folder.glob("run-*.pickle")) if self.folder.is_dir() else 0

    def differences(self) -> list[str]:
        """What the journal's sweep was asked that this one is not: one line per argument."""
        recorded = json.loads((self.folder / "arguments.json").read_text())
        lines = []
        for key in sorted(set(recorded) | set(self.arguments)):
            if recorded.get(key) != self.arguments.get(key):
                lines.append(f"{key}: journal {_said(recorded.get(key))}, now {_said(self.arguments.get(key))}")
        return lines

    def start(self, resume: bool) -> None:
        """Begin a fresh journal, or (``resume``) check that the one there is this sweep's.

        Raises
        ------
        SystemDescriptionError
            On ``resume`` without a journal, or with one from different arguments (saying what differs).
        """
        if resume:
            if not self.exists_in(self.folder.parent):
                raise SystemDescriptionError(f"--resume: no journal of an interrupted sweep in {self.folder.parent}")
            differences = self.differences()
            if differences:
                raise SystemDescriptionError(
                    [f"--resume: the journal in {self.folder} is of a sweep with other arguments:"]
                    + [f"  {line}" for line in differences] + ["give the same arguments, or drop --resume (with --force) to start over"])
            return
        shutil.rmtree(self.folder, ignore_errors=True)
        self.folder.mkdir(parents=True)
        write_atomically(self.folder / "arguments.json", json.dumps(self.arguments, indent=1, sort_keys=True) + "\n")

    def load(self, tasks: list) -> dict[int, object]:
        """The journaled results of ``tasks``, by position (a file of another task is ignored)."""
        done = {}
        for index, task in enumerate(tasks):
            path = self._path(index)
            if path.exists():
                stored_task, result = pickle.loads(path.read_bytes())
                if stored_task == task:
                    done[index] = result
        return done

    def record(self, index: int, task, result) -> None:
        """Keep the result of the task at position ``index``, whole or not at all."""
        write_atomically(self._path(index), pickle.dumps((task, result), protocol=pickle.HIGHEST_PROTOCOL))

    def remove(self) -> None:
        shutil.rmtree(self.folder, ignore_errors=True)

    def _path(self, index: int) -> Path:
        return self.folder / f"run-{index:06d}.pickle"


def _said(value) -> str:
    return "(none)" if value is None else json.dumps(value)
