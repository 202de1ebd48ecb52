"""The reproduction from Python, as ``hopper-cosim reproduce`` runs it (docs/python.md)."""

from __future__ import annotations

from pathlib import Path

__all__ = ["reproduce"]


def reproduce(out_dir: str | Path, fmus: dict[str, str | Path] | None = None, system: str | Path | None = None,
                 controllers: tuple[str, ...] = ("force", "predictive"), step_size: float = 1e-3, sweep: bool = True,
                 processes: int | None = None, log=None) -> dict:
    """``reproduce``: the thesis's claims, runs, figures and report into ``out_dir``; returns the
    data of its ``metrics.json``.

    Parameters
    ----------
    out_dir : path
        The folder of the figures, ``metrics.json`` and ``report.md`` (made if missing).
    fmus : dict of str to path, optional
        ``--fmu`` swaps ``{instance: path}``: with ``controller`` in it, your controller is judged
        beside ours (:mod:`cosim.reproduction.external`).
    system : path, optional
        ``--system``: a hopper system file of your own, judged beside ours.
    controllers : tuple of str
        Our force controllers to compare (``--controller``).
    step_size : float
        The communication step [s].
    sweep : bool
        False is ``--no-sweep``: no gain, inertia or step sweeps.
    processes : int, optional
        Worker processes of the reference runs (default 2, or ``$HOPPER_COSIM_PROCESSES``).
    log : callable, optional
        Gets a line at the end of each stage (default: none).

    Raises
    ------
    SystemDescriptionError
        For an unknown controller, or a swap or system that does not check (each problem named).
    """
    from cosim.reproduction import study
    from cosim.reproduction.external import external_controller

    chosen = study.check_controllers(controllers)
    external = external_controller([f"{instance}={path}" for instance, path in (fmus or {}).items()],
                                   None if system is None else str(system), ("passive", *chosen))
    return study.reproduce(Path(out_dir), step_size, processes=processes, sweep=sweep, log=log or (lambda text: None),
                           controllers=chosen, external=external)
