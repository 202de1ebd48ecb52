"""A study executor for tests: every task answered in this process, no workers, no FMU runs unless asked."""

from __future__ import annotations

__all__ = ["RunsHere"]


class RunsHere:
    """Answers each task with ``answer(task)`` when given, else with the function the study
    maps over its tasks; keeps the tasks it was given (``tasks``), in order."""

    def __init__(self, answer=None):
        self.answer, self.tasks = answer, []

    def map(self, function, tasks):
        self.tasks += tasks
        return [(self.answer or function)(task) for task in tasks]
