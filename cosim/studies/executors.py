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

import hashlib
import os
from abc import ABC, abstractmethod
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Callable

from cosim.scratch import scratch_folder

__all__ = ["FmuBundle", "Progress", "SweepExecutor", "LocalExecutor", "DaskExecutor", "bundle_fmus", "install_bundle",
           "make_executor", "default_processes", "scheduler_answers"]

FmuBundle = dict  # {"digest": str, "files": {file name: bytes}}

_INSTALLED: dict[str, Path] = {}
_BUNDLE: FmuBundle | None = None


def default_processes() -> int:
    """Worker processes to use: the cores there are, at most 2 (this project's machines)."""
    return min(2, os.cpu_count() or 1)


def bundle_fmus(paths: list[Path]) -> FmuBundle:
    """The FMU files as bytes, with a digest that names this exact set."""
    files = {Path(p).name: Path(p).read_bytes() for p in paths}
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
        return self._value


Progress = Callable[[int, int, object], None]  # (tasks done, tasks in this map, the result just done)


class SweepExecutor(ABC):
    """Runs ``function(task, fmu_folder)`` for tasks; results in task order.

    ``progress``, when set, is called by :meth:`map` after each task finishes (in the order
    they finish) with the number done, the number mapped and that task's result.
    """

    progress: Progress | None = None

    def _report(self, done: int, total: int, result) -> None:
        if self.progress is not None:
            self.progress(done, total, result)

    @abstractmethod
    def map(self, function: Callable, tasks: list) -> list:
        """Every task, results in task order."""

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

    def close(self) -> None:
        """Release workers."""

    def __enter__(self) -> "SweepExecutor":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class LocalExecutor(SweepExecutor):
    """Worker processes on this machine (``processes`` <= 1 runs everything in this process).

    Parameters
    ----------
    bundle : FmuBundle or None
        The FMUs the tasks need, or None for tasks that need none.
    processes : int, optional
        Default :func:`default_processes`.
    """

    def __init__(self, bundle: FmuBundle | None = None, processes: int | None = None) -> None:
        self.bundle = bundle
        self.processes = processes if processes is not None else default_processes()
        self._pool = (ProcessPoolExecutor(max_workers=self.processes, initializer=_initialize_worker, initargs=(bundle,))
                      if self.processes > 1 else None)

    def map(self, function: Callable, tasks: list) -> list:
        if self._pool is None:
            folder = install_bundle(self.bundle)
            results = []
            for task in tasks:
                results.append(function(task, folder))
                self._report(len(results), len(tasks), results[-1])
            return results
        return self.gather([self._pool.submit(_call_with_installed_bundle, function, task) for task in tasks])

    def submit(self, function: Callable, task):
        if self._pool is not None:
            return self._pool.submit(_call_with_installed_bundle, function, task)
        return _Deferred(lambda: function(task, install_bundle(self.bundle)))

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

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None


class DaskExecutor(SweepExecutor):
    """A dask.distributed cluster at ``address`` (``tcp://HOST:PORT``); the bundle is scattered
    to every worker once. Workers need this package installed (``pip install hopper-cosim[dask]``)."""

    def __init__(self, bundle: FmuBundle | None, address: str) -> None:
        try:
            from distributed import Client
        except ImportError:
            raise RuntimeError("--scheduler needs dask.distributed: pip install 'hopper-cosim[dask]'") from None
        scheduler_answers(address)
        self.client = Client(address, timeout="20s")
        self._bundle = self.client.scatter(bundle, broadcast=True) if bundle is not None else None

    def map(self, function: Callable, tasks: list) -> list:
        from distributed import as_completed as completed_on_cluster

        futures = self.client.map(_call_with_bundle, tasks, function=function, bundle=self._bundle, pure=False)
        if self.progress is not None:
            for done, future in enumerate(completed_on_cluster(futures), 1):
                self._report(done, len(tasks), future.result())
        return self.client.gather(futures)

    def submit(self, function: Callable, task):
        return self.client.submit(_call_with_bundle, task, function=function, bundle=self._bundle, pure=False)

    def close(self) -> None:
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

    from cosim.errors import SystemDescriptionError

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


def make_executor(bundle: FmuBundle | None, scheduler: str | None = None, processes: int | None = None) -> SweepExecutor:
    """A Dask executor when ``scheduler`` is given, else local worker processes."""
    return DaskExecutor(bundle, scheduler) if scheduler else LocalExecutor(bundle, processes)
