"""Where the runs of a study execute: worker processes on this machine, or a Dask cluster.

One interface (:class:`SweepExecutor`), two implementations, used by every study (step-size
and grid sweeps, the reproduction's reference runs and gain sweeps). A task function is called
as ``function(task, fmu_folder)``. With a bundle, the FMUs themselves are shipped to the
workers as bytes, once per worker: a worker writes them into its own scratch folder (removed
when it exits, :mod:`cosim.scratch`) and never needs the client's checkout, build folder or
working directory; without one, ``fmu_folder`` is None. The same tasks give the same numbers
on either.
"""

from __future__ import annotations

import functools
import hashlib
import os
from abc import ABC, abstractmethod
from collections.abc import Callable
from concurrent.futures import as_completed
from pathlib import Path
from typing import TYPE_CHECKING

from cosim import interruption
from cosim.errors import SystemDescriptionError
from cosim.scratch import scratch_folder
from cosim.studies.workers import WorkerLost, WorkerPool

if TYPE_CHECKING:
    from cosim.studies.journal import Journal

__all__ = ["FmuBundle", "Progress", "SweepExecutor", "LocalExecutor", "DaskExecutor", "bundle_fmus", "install_bundle",
           "make_executor", "default_processes", "scheduler_answers", "LostRun", "WorkerLost"]

FmuBundle = dict  # {"digest": str, "files": {file name: bytes}}

_INSTALLED: dict[str, Path] = {}
_BUNDLE: FmuBundle | None = None


def default_processes() -> int:
    """Worker processes to use when not told: ``$HOPPER_COSIM_PROCESSES`` when set (1 runs every
    task in this process), else the cores there are, at most 2 (this project's machines).

    Raises
    ------
    SystemDescriptionError
        When ``HOPPER_COSIM_PROCESSES`` is not an integer >= 1.
    """
    text = os.environ.get("HOPPER_COSIM_PROCESSES", "").strip()
    if text:
        if not text.isdigit() or int(text) < 1:
            raise SystemDescriptionError(f"HOPPER_COSIM_PROCESSES={text!r}: must be an integer >= 1 (the worker processes "
                                         f"a study uses when --processes is not given)")
        return int(text)
    return min(2, os.cpu_count() or 1)


def bundle_fmus(paths: list[Path], named: dict[str, Path] | None = None) -> FmuBundle:
    """The FMU files as bytes, with a digest that names this exact set; ``named`` adds files
    under names of their own (an external FMU swapped into every run)."""
    files = {Path(p).name: Path(p).read_bytes() for p in paths}
    files.update({name: Path(path).read_bytes() for name, path in (named or {}).items()})
    digest = hashlib.sha256(b"".join(name.encode() + data for name, data in sorted(files.items()))).hexdigest()
    return {"digest": digest, "files": files}


def install_bundle(bundle: FmuBundle | None) -> Path | None:
    """Write a bundle into this process's scratch folder (once per digest); returns the folder
    (None for no bundle)."""
    if bundle is None:
        return None
    folder = _INSTALLED.get(bundle["digest"])
    if folder is None or not folder.exists():
        folder = scratch_folder("worker")
        for name, data in bundle["files"].items():
            (folder / name).write_bytes(data)
        _INSTALLED[bundle["digest"]] = folder
    return folder


def _initialize_worker(bundle: FmuBundle | None) -> None:
    global _BUNDLE
    _BUNDLE = bundle


def _call_with_installed_bundle(function: Callable, task):
    return function(task, install_bundle(_BUNDLE))


def _call_with_bundle(task, function: Callable, bundle: FmuBundle | None):
    return function(task, install_bundle(bundle))


class _Deferred:
    """A task run in this process when its result is first asked for (``submit`` without workers)."""

    def __init__(self, call: Callable) -> None:
        self._call, self._done, self._value = call, False, None

    def result(self, timeout: float | None = None):
        if not self._done:
            self._value, self._done = self._call(), True
            # A Ctrl-C inside an FMU's Python code ended this run as a failure: stop the study.
            interruption.raise_if_requested()
        return self._value


Progress = Callable[[int, int, object], None]  # (tasks done, tasks in this map, the result just done)
LostRun = Callable[[object, str], object]  # (task, why its worker died) -> the result to record


class SweepExecutor(ABC):
    """Runs ``function(task, fmu_folder)`` for tasks; results in task order.

    Attributes
    ----------
    progress : Progress or None
        Called by :meth:`map` and :meth:`gather` after each task finishes (in the order they
        finish) with the number done, the number mapped and that task's result.
    journal : Journal or None
        When set, :meth:`map` takes the results it already holds from it and records each new
        one as it arrives (:mod:`cosim.studies.journal`).
    lost : LostRun or None
        When set, a task whose worker died on every attempt gets ``lost(task, reason)`` as its
        result (not journaled, so a resumed sweep runs it again); else :meth:`map` raises
        :class:`WorkerLost`.
    """

    progress: Progress | None = None
    journal: Journal | None = None
    lost: LostRun | None = None

    def _report(self, done: int, total: int, result) -> None:
        if self.progress is not None:
            self.progress(done, total, result)

    def map(self, function: Callable, tasks: list) -> list:
        """Every task, results in task order."""
        results = self.journal.load(tasks) if self.journal is not None else {}
        for done, index in enumerate(sorted(results), 1):
            self._report(done, len(tasks), results[index])
        pending = {self._start(function, tasks[i]): i for i in range(len(tasks)) if i not in results}
        try:
            for future, value, lost in self._finished(list(pending)):
                index = pending[future]
                if lost is not None:
                    if self.lost is None:
                        lost.task = tasks[index]
                        raise lost
                    value = self.lost(tasks[index], lost.reason)
                elif self.journal is not None:
                    self.journal.record(index, tasks[index], value)
                results[index] = value
                self._report(len(results), len(tasks), value)
        except BaseException:
            self._cancel(list(pending))
            raise
        return [results[i] for i in range(len(tasks))]

    @abstractmethod
    def _start(self, function: Callable, task):
        """Start one task for :meth:`map`; returns its future."""

    @abstractmethod
    def _finished(self, futures: list):
        """Yield ``(future, result, None)`` as each finishes, ``(future, None, WorkerLost)`` for
        one whose worker died on every attempt; a task that raised raises here."""

    def _cancel(self, futures: list) -> None:
        for future in futures:
            future.cancel()

    @abstractmethod
    def submit(self, function: Callable, task):
        """One task, started now (at once on workers, else when its result is asked for);
        returns an object whose ``result()`` gives what ``function`` returned."""

    def gather(self, futures: list) -> list:
        """The results of ``futures`` (each from :meth:`submit`), in their order; ``progress``
        is told of each as it finishes. Work submitted up front this way keeps the workers busy
        across what would otherwise be separate maps, each ending with idle workers."""
        results = []
        for future in futures:
            results.append(future.result())
            self._report(len(results), len(futures), results[-1])
        return results

    def close(self, cancel: bool = False) -> None:  # noqa: B027 (an executor without workers has none to release)
        """Release workers (``cancel``: at once, stopping what runs)."""

    def __enter__(self) -> SweepExecutor:
        return self

    def __exit__(self, kind, error, traceback) -> None:
        self.close(cancel=kind is not None)


class LocalExecutor(SweepExecutor):
    """Worker processes on this machine (``processes`` <= 1 runs everything in this process).

    Parameters
    ----------
    bundle : FmuBundle or None
        The FMUs the tasks need, or None for tasks that need none.
    processes : int, optional
        Default :func:`default_processes`.
    retries : int
        Times a task whose worker died runs again on a fresh worker (:mod:`cosim.studies.workers`).
    """

    def __init__(self, bundle: FmuBundle | None = None, processes: int | None = None, retries: int = 1) -> None:
        self.bundle = bundle
        self.processes = processes if processes is not None else default_processes()
        self.retries = retries
        self._pool = (WorkerPool(self.processes, initializer=_initialize_worker, initargs=(bundle,), retries=retries)
                      if self.processes > 1 else None)

    @property
    def worker_pids(self) -> list[int]:
        """The process ids of the live workers (none without a pool)."""
        return self._pool.pids if self._pool is not None else []

    def _start(self, function: Callable, task):
        if self._pool is None:
            return _Deferred(lambda: function(task, install_bundle(self.bundle)))
        return self._pool.submit(functools.partial(_call_with_installed_bundle, function), task)

    def _finished(self, futures: list):
        if self._pool is None:
            for future in futures:
                yield future, future.result(), None
            return
        for future in as_completed(futures):
            error = future.exception()
            if isinstance(error, WorkerLost):
                yield future, None, error
            elif error is not None:
                raise error
            else:
                yield future, future.result(), None

    def _cancel(self, futures: list) -> None:
        if self._pool is not None:
            super()._cancel(futures)

    def submit(self, function: Callable, task):
        return self._start(function, task)

    def gather(self, futures: list) -> list:
        if self._pool is None:
            return super().gather(futures)
        try:
            for done, future in enumerate(as_completed(futures), 1):
                self._report(done, len(futures), future.result())
        except BaseException:
            for future in futures:
                future.cancel()
            raise
        return [future.result() for future in futures]

    def close(self, cancel: bool = False) -> None:
        if self._pool is not None:
            self._pool.close(cancel=cancel)
            self._pool = None


class DaskExecutor(SweepExecutor):
    """A dask.distributed cluster at ``address`` (``tcp://HOST:PORT``); the bundle is scattered
    to every worker once. Workers need this package installed (``pip install hopper-cosim[dask]``).

    A worker that dies mid-task is Dask's to handle: the scheduler runs its tasks again on other
    workers, and gives up on a task after its ``distributed.scheduler.allowed-failures`` deaths
    (default 3); such a task is then lost as on local workers.
    """

    def __init__(self, bundle: FmuBundle | None, address: str) -> None:
        try:
            from distributed import Client
        except ImportError:
            raise RuntimeError("--scheduler needs dask.distributed: pip install 'hopper-cosim[dask]'") from None
        scheduler_answers(address)
        self.client = Client(address, timeout="20s")
        self._bundle = self.client.scatter(bundle, broadcast=True) if bundle is not None else None

    def _start(self, function: Callable, task):
        return self.submit(function, task)

    def _finished(self, futures: list):
        from distributed import as_completed as completed_on_cluster
        from distributed.scheduler import KilledWorker

        for future in completed_on_cluster(futures):
            try:
                value = future.result()
            except KilledWorker as error:
                yield future, None, WorkerLost(None, f"worker died: Dask gave up on the task ({error})", None)
            else:
                yield future, value, None

    def submit(self, function: Callable, task):
        return self.client.submit(_call_with_bundle, task, function=function, bundle=self._bundle, pure=False)

    def close(self, cancel: bool = False) -> None:
        self.client.close()


def scheduler_answers(address: str, wait: float = 3.0) -> None:
    """Whether something listens at the scheduler's ``tcp://HOST:PORT``, asked before dask waits
    20 s to say it could not connect.

    Raises
    ------
    SystemDescriptionError
        For a malformed address, or nothing listening there within ``wait`` seconds.
    """
    import socket

    host, _, port = address.removeprefix("tcp://").rpartition(":")
    if not address.startswith("tcp://") or not host or not port.isdigit():
        raise SystemDescriptionError(f"--scheduler {address}: expected tcp://HOST:PORT")
    try:
        with socket.create_connection((host, int(port)), timeout=wait):
            pass
    except OSError as error:
        raise SystemDescriptionError(
            f"--scheduler {address}: no Dask scheduler answers there ({error.strerror or error}); start one with "
            f"`dask scheduler --host {host} --port {port}` and workers with `dask worker {address}`") from None


def make_executor(bundle: FmuBundle | None, scheduler: str | None = None, processes: int | None = None,
                  retries: int = 1) -> SweepExecutor:
    """A Dask executor when ``scheduler`` is given, else local worker processes (``retries``:
    times a run whose worker died runs again)."""
    return DaskExecutor(bundle, scheduler) if scheduler else LocalExecutor(bundle, processes, retries)
