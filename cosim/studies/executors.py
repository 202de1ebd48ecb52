"""Where sweep runs execute: worker processes on this machine, or a Dask cluster.

One interface (:class:`SweepExecutor`: ``map(function, tasks)``), two implementations. Both
ship the FMUs themselves to the workers, as bytes, once per worker: a worker writes them into
its own temporary folder and never needs the client's checkout, build folder or working
directory. The same tasks give the same numbers on either.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from abc import ABC, abstractmethod
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Callable

__all__ = ["FmuBundle", "SweepExecutor", "LocalExecutor", "DaskExecutor", "bundle_fmus", "install_bundle", "make_executor"]

FmuBundle = dict  # {"digest": str, "files": {file name: bytes}}

_INSTALLED: dict[str, Path] = {}
_BUNDLE: FmuBundle | None = None


def bundle_fmus(paths: list[Path]) -> FmuBundle:
    """The FMU files as bytes, with a digest that names this exact set."""
    files = {Path(p).name: Path(p).read_bytes() for p in paths}
    digest = hashlib.sha256(b"".join(name.encode() + data for name, data in sorted(files.items()))).hexdigest()
    return {"digest": digest, "files": files}


def install_bundle(bundle: FmuBundle) -> Path:
    """Write a bundle into this process's temporary folder (once per digest); returns the folder."""
    folder = _INSTALLED.get(bundle["digest"])
    if folder is None or not folder.exists():
        folder = Path(tempfile.mkdtemp(prefix=f"hopper-cosim-worker-{os.getpid()}-"))
        for name, data in bundle["files"].items():
            (folder / name).write_bytes(data)
        _INSTALLED[bundle["digest"]] = folder
    return folder


def _initialize_worker(bundle: FmuBundle) -> None:
    global _BUNDLE
    _BUNDLE = bundle


def _call_with_installed_bundle(function: Callable, task):
    return function(task, install_bundle(_BUNDLE))


def _call_with_bundle(task, function: Callable, bundle: FmuBundle):
    return function(task, install_bundle(bundle))


class SweepExecutor(ABC):
    """Runs ``function(task, fmu_folder)`` for every task; results in task order."""

    @abstractmethod
    def map(self, function: Callable, tasks: list) -> list: ...

    def close(self) -> None:
        """Release workers."""

    def __enter__(self) -> "SweepExecutor":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class LocalExecutor(SweepExecutor):
    """Worker processes on this machine (``processes`` <= 1 runs everything in this process)."""

    def __init__(self, bundle: FmuBundle, processes: int | None = None) -> None:
        self.bundle = bundle
        self.processes = processes if processes is not None else min(2, os.cpu_count() or 1)
        self._pool = (ProcessPoolExecutor(max_workers=self.processes, initializer=_initialize_worker, initargs=(bundle,))
                      if self.processes > 1 else None)

    def map(self, function: Callable, tasks: list) -> list:
        if self._pool is None:
            folder = install_bundle(self.bundle)
            return [function(task, folder) for task in tasks]
        from functools import partial

        return list(self._pool.map(partial(_call_with_installed_bundle, function), tasks))

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None


class DaskExecutor(SweepExecutor):
    """A dask.distributed cluster at ``address`` (``tcp://HOST:PORT``); the bundle is scattered
    to every worker once. Workers need this package installed (``pip install hopper-cosim[dask]``)."""

    def __init__(self, bundle: FmuBundle, address: str) -> None:
        try:
            from distributed import Client
        except ImportError:
            raise RuntimeError("--scheduler needs dask.distributed: pip install 'hopper-cosim[dask]'") from None
        self.client = Client(address, timeout="20s")
        self._bundle = self.client.scatter(bundle, broadcast=True)

    def map(self, function: Callable, tasks: list) -> list:
        futures = self.client.map(_call_with_bundle, tasks, function=function, bundle=self._bundle, pure=False)
        return self.client.gather(futures)

    def close(self) -> None:
        self.client.close()


def make_executor(bundle: FmuBundle, scheduler: str | None = None, processes: int | None = None) -> SweepExecutor:
    """A Dask executor when ``scheduler`` is given, else local worker processes."""
    return DaskExecutor(bundle, scheduler) if scheduler else LocalExecutor(bundle, processes)
