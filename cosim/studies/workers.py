"""Worker processes that may die: a pool that knows which task a dead worker was running.

``concurrent.futures.ProcessPoolExecutor`` breaks as a whole when one worker dies (a segfault
in an FMU, ``kill -9``, the out-of-memory killer): every pending task fails with
``BrokenProcessPool`` and nobody can tell which task killed it. Here each worker runs one task
at a time over its own pipe, so the parent knows the task of a worker whose process ended,
retries it on a fresh worker (``retries`` times), then fails that task alone with the reason
(:class:`WorkerLost`, ``worker died: SIGSEGV``), while the other tasks complete.

A worker ignores Ctrl-C (the parent decides what stops), checks every
second (:func:`cosim.processes.watch_parent`) that its parent is alive and otherwise exits, removing its
scratch folders, so a killed sweep leaves no process behind. Workers are forked (as the pool
they replace was), so they start with the parent's imports and cost no start-up.
"""

from __future__ import annotations

import collections
import multiprocessing
import multiprocessing.connection
import os
import signal
import threading
from collections.abc import Callable
from concurrent.futures import Future

from cosim.processes import how_it_ended, leave_orphaned, watch_parent

__all__ = ["WorkerLost", "WorkerPool", "death_reason"]



class WorkerLost(RuntimeError):
    """A task whose worker process died on every attempt.

    Attributes
    ----------
    task : object
        The task.
    reason : str
        How the last worker ended: ``worker died: SIGSEGV``, ``worker died: exit code 3``.
    attempts : int or None
        None where the scheduler does not say (Dask).
    """

    def __init__(self, task, reason: str, attempts: int | None) -> None:
        said = f" ({attempts} attempt{'s' if attempts != 1 else ''})" if attempts else ""
        super().__init__(reason + said)
        self.task, self.reason, self.attempts = task, reason, attempts


def death_reason(exitcode: int | None) -> str:
    """Why a worker is gone, from its exit code: ``worker died: SIGSEGV``."""
    return f"worker died: {how_it_ended(exitcode)}"


def _serve(connection, initializer, initargs, parent: int) -> None:
    """A worker's life: run each task it is sent, send back what it returned or raised."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    watch_parent(parent, leave_orphaned)
    if initializer is not None:
        initializer(*initargs)
    while True:
        try:
            job = connection.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        number, function, task = job
        try:
            reply = (number, True, function(task))
        except BaseException as error:  # noqa: BLE001 - every failure goes back to the parent
            reply = (number, False, error)
        try:
            connection.send(reply)
        except Exception as error:  # noqa: BLE001 - e.g. an unpicklable result or exception
            connection.send((number, False, RuntimeError(f"could not send back the result of {task!r}: {error}")))


class _Job:
    __slots__ = ("number", "function", "task", "future", "attempts")

    def __init__(self, number: int, function: Callable, task) -> None:
        self.number, self.function, self.task = number, function, task
        self.future: Future = Future()
        self.attempts = 0


class _Worker:
    def __init__(self, context, initializer, initargs) -> None:
        self.connection, theirs = context.Pipe(duplex=True)
        self.process = context.Process(target=_serve, args=(theirs, initializer, initargs, os.getpid()), daemon=True)
        self.process.start()
        theirs.close()
        self.job: _Job | None = None


class WorkerPool:
    """``processes`` worker processes running ``function(task)`` calls, one at a time each.

    Parameters
    ----------
    processes : int
    initializer, initargs
        Called in each worker as it starts (as in ``ProcessPoolExecutor``).
    retries : int
        Times a task whose worker died is run again on a fresh worker before it fails with
        :class:`WorkerLost`.
    """

    def __init__(self, processes: int, initializer: Callable | None = None, initargs: tuple = (), retries: int = 1) -> None:
        if processes < 1:
            raise ValueError(f"processes = {processes}: need at least 1")
        self.processes, self.retries = processes, retries
        self._context = multiprocessing.get_context("fork")
        self._initializer, self._initargs = initializer, initargs
        self._queue: collections.deque[_Job] = collections.deque()
        self._lock = threading.Lock()
        self._numbers = iter(range(1 << 62))
        self._closing = False
        self.deaths: list[str] = []
        """The reason of every worker death so far, in order."""
        self._wake_read, self._wake_write = os.pipe()
        # The first workers are forked here, in the caller's thread; only replacements of dead
        # ones are forked by the dispatcher thread.
        self._workers = [self._start_worker() for _ in range(processes)]
        self._dispatcher = threading.Thread(target=self._dispatch, name="worker-pool", daemon=True)
        self._dispatcher.start()

    def _start_worker(self) -> _Worker:
        return _Worker(self._context, self._initializer, self._initargs)

    @property
    def pids(self) -> list[int]:
        """The process ids of the live workers."""
        return [w.process.pid for w in self._workers if w.process.is_alive()]

    def submit(self, function: Callable, task) -> Future:
        """Run ``function(task)`` on the next free worker; its future gives what it returned or
        raised, or :class:`WorkerLost`."""
        with self._lock:
            if self._closing:
                raise RuntimeError("the worker pool is closed")
            job = _Job(next(self._numbers), function, task)
            self._queue.append(job)
        os.write(self._wake_write, b"x")
        return job.future

    # -- the dispatcher thread ---------------------------------------------------------------------
    def _dispatch(self) -> None:
        while True:
            with self._lock:
                if self._closing:
                    return
                for worker in self._workers:
                    while worker.job is None and self._queue:
                        job = self._queue.popleft()
                        # A retried job's future is running already.
                        if job.future.running() or job.future.set_running_or_notify_cancel():
                            self._send(worker, job)
            busy = {w.connection: w for w in self._workers if w.job is not None}
            sentinels = {w.process.sentinel: w for w in self._workers}
            ready = multiprocessing.connection.wait([self._wake_read, *busy, *sentinels])
            if self._wake_read in ready:
                os.read(self._wake_read, 4096)
            for connection in (r for r in ready if r in busy):
                self._receive(busy[connection])
            for sentinel in (r for r in ready if r in sentinels):
                worker = sentinels[sentinel]
                if worker.job is not None and worker.connection.poll():
                    self._receive(worker)  # it answered before it ended
                if not worker.process.is_alive():
                    self._replace(worker)

    def _send(self, worker: _Worker, job: _Job) -> None:
        job.attempts += 1
        worker.job = job
        try:
            worker.connection.send((job.number, job.function, job.task))
        except (OSError, ValueError):
            pass  # the worker is gone; its sentinel says so next
        except Exception as error:  # noqa: BLE001 - a task that cannot be pickled fails alone
            worker.job = None
            job.future.set_exception(error)

    def _receive(self, worker: _Worker) -> None:
        try:
            number, succeeded, value = worker.connection.recv()
        except (EOFError, OSError):
            return  # it died mid-answer: the sentinel handles it
        job, worker.job = worker.job, None
        if job is None or job.number != number:
            return
        if succeeded:
            job.future.set_result(value)
        else:
            job.future.set_exception(value)

    def _replace(self, worker: _Worker) -> None:
        worker.process.join()
        reason = death_reason(worker.process.exitcode)
        worker.connection.close()
        self.deaths.append(reason)
        job = worker.job
        with self._lock:
            if self._closing:
                return
            self._workers[self._workers.index(worker)] = self._start_worker()
            if job is not None:
                if job.attempts <= self.retries:
                    self._queue.appendleft(job)
                else:
                    job.future.set_exception(WorkerLost(job.task, reason, job.attempts))
        from cosim.scratch import remove_stale_folders

        remove_stale_folders()  # the dead worker's scratch folder

    # -- closing -----------------------------------------------------------------------------------
    def close(self, cancel: bool = False) -> None:
        """Stop the workers: after their tasks (default), or at once (``cancel``: pending tasks
        are cancelled, running ones killed). Scratch folders of the workers are removed either way."""
        with self._lock:
            if self._closing:
                return
            self._closing = True
            pending = list(self._queue)
            self._queue.clear()
        os.write(self._wake_write, b"x")
        self._dispatcher.join()
        for job in pending:
            job.future.cancel()
        for worker in self._workers:
            if cancel and worker.job is not None:
                worker.process.kill()
                worker.job.future.cancel() or worker.job.future.set_exception(RuntimeError("the worker pool was closed"))
            else:
                try:
                    worker.connection.send(None)
                except (OSError, ValueError):
                    pass
        for worker in self._workers:
            worker.process.join(None if not cancel else 10.0)
            if worker.process.is_alive():
                worker.process.kill()
                worker.process.join()
            worker.connection.close()
        os.close(self._wake_read)
        os.close(self._wake_write)
        from cosim.scratch import remove_stale_folders

        remove_stale_folders()
