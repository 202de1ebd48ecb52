"""Reference-model sweeps used by the reproduction: controller gains and reflected inertia.

Each point runs the drop and soft scenarios in the monolithic reference (the continuous system
the thesis simulated, or the predictive law sampled and held on the reference's plant) at a
tolerance loose enough to be fast and tight enough that the metrics agree with rtol 1e-10 to
the digits reported (checked: max CoM error and RMS force error equal to 0.01 mm and 0.01 N).
Points run in parallel worker processes.

The two bandwidths of a point are the thesis law's force and retract loops, or the predictive
law's force and centre-of-mass loops.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from cosim.analysis.cases import reference_case
from cosim.analysis.claims import gain_dependent_claims, soft_stance_motor_angles
from cosim.analysis.metrics import RunMetrics, compute_metrics
from cosim.analysis.reference import ReferenceOptions, simulate_reference
from cosim.studies.executors import LocalExecutor, SweepExecutor, default_processes

__all__ = ["ReferenceJob", "run_reference_job", "run_jobs", "SweepPoint", "gain_sweep", "inertia_sweep", "SWEEP_OPTIONS",
           "gain_settings", "inertia_settings", "sweep_jobs", "sweep_points", "best_point"]

SWEEP_OPTIONS = ReferenceOptions(rtol=1e-6, atol=1e-8, sample_interval=5e-4)


@dataclass(frozen=True)
class ReferenceJob:
    """One reference run: scenario, controller kind, overrides, optional bandwidths [Hz] (thesis
    law: force and retract loops; predictive law: force and CoM loops)."""

    scenario: str
    controller: str
    assignments: tuple[str, ...] = ()
    bandwidths: tuple[float, float] | None = None
    options: ReferenceOptions = ReferenceOptions()
    keep_result: bool = True


def run_reference_job(job: ReferenceJob, fmu_folder=None):
    """Run one job (no FMUs: ``fmu_folder`` is ignored); returns ``(result or None, metrics,
    controller, soft-stance motor angles)``."""
    case = reference_case(job.scenario, job.controller, list(job.assignments))
    controller = case.controller
    if controller is not None and job.bandwidths is not None:
        if job.controller == "predictive":
            controller = replace(controller, force_bandwidth=job.bandwidths[0], com_bandwidth=job.bandwidths[1])
        else:
            controller = controller.with_bandwidths(*job.bandwidths)
    result = simulate_reference(case.plant, case.schedule, controller, 3.0 * case.nominal.period, job.options)
    metrics = compute_metrics(result, case.nominal, case.plant.motor_torque_limit)
    angles = soft_stance_motor_angles(metrics, result) if job.scenario == "soft" else None
    return (result if job.keep_result else None), metrics, controller, angles


def run_jobs(jobs: list[ReferenceJob], executor: SweepExecutor | None = None) -> list:
    """Run jobs on ``executor`` (None: local workers, :func:`default_processes`, or here if 1); in job order."""
    if executor is not None:
        return executor.map(run_reference_job, jobs)
    if default_processes() <= 1 or len(jobs) <= 1:
        return [run_reference_job(job) for job in jobs]
    with LocalExecutor(None, default_processes()) as local:
        return local.map(run_reference_job, jobs)


@dataclass
class SweepPoint:
    """Drop and soft outcome of one gain setting (or inertia)."""

    force_hz: float
    retract_hz: float
    reflected_inertia: float
    drop: RunMetrics
    soft: RunMetrics
    drop_ratio: float
    soft_ratio: float
    claims: dict = field(default_factory=dict)
    controller: str = "force"

    @property
    def score(self) -> float:
        """The criterion: the worse of the two CoM deviations relative to the passive hopper's."""
        return max(self.drop_ratio, self.soft_ratio)

    @property
    def motor_work(self) -> float:
        """Positive motor work of both runs [J], the tie-break."""
        return self.drop.motor_positive_work + self.soft.motor_positive_work


Setting = tuple[float, float, float]  # (first bandwidth [Hz], second bandwidth [Hz], reflected inertia [kg.m2])


def gain_settings(force_bandwidths: list[float], retract_bandwidths: list[float], inertia: float = 1.0) -> list[Setting]:
    """The points of a bandwidth grid at one reflected inertia."""
    return [(f, r, inertia) for f in force_bandwidths for r in retract_bandwidths]


def inertia_settings(inertias: list[float], force_hz: float, retract_hz: float) -> list[Setting]:
    """The points of a reflected-inertia sweep at fixed bandwidths."""
    return [(force_hz, retract_hz, inertia) for inertia in inertias]


def sweep_jobs(settings: list[Setting], controller: str = "force", options: ReferenceOptions = SWEEP_OPTIONS) -> list[ReferenceJob]:
    """The reference runs a sweep needs, in the order :func:`sweep_points` reads them: the
    passive hopper on the drop and the soft ground, then each setting's drop and soft run.
    Jobs are equal when their runs are, so sweeps that share runs can run them once."""
    jobs = [ReferenceJob(scenario, "passive", options=options, keep_result=False) for scenario in ("drop", "soft")]
    for force_hz, retract_hz, inertia in settings:
        assignments = (f"plant.reflected_inertia={inertia}", f"controller.reflected_inertia={inertia}")
        for scenario in ("drop", "soft"):
            jobs.append(ReferenceJob(scenario, controller, assignments, (force_hz, retract_hz), options, False))
    return jobs


def _points(settings: list[Setting], executor: SweepExecutor | None, controller: str = "force",
            options: ReferenceOptions = SWEEP_OPTIONS) -> list[SweepPoint]:
    return sweep_points(settings, run_jobs(sweep_jobs(settings, controller, options), executor), controller)


def sweep_points(settings: list[Setting], outcomes: list, controller: str = "force") -> list[SweepPoint]:
    """The sweep's points from the outcomes of its :func:`sweep_jobs`, in that order."""
    passive = {"drop": outcomes[0][1], "soft": outcomes[1][1]}  # a locked motor does not see the inertia
    nominal = reference_case("drop", "passive").nominal
    points = []
    for i, (force_hz, retract_hz, inertia) in enumerate(settings):
        drop, soft = outcomes[2 + 2 * i][1], outcomes[3 + 2 * i][1]
        claims = gain_dependent_claims(drop, soft, outcomes[3 + 2 * i][3], passive["drop"], passive["soft"],
                                       nominal.peak_force, nominal.initial_body_height)
        points.append(SweepPoint(force_hz, retract_hz, inertia, drop, soft,
                                 drop.max_body_error_mm / passive["drop"].max_body_error_mm,
                                 soft.max_body_error_mm / passive["soft"].max_body_error_mm, claims, controller))
    return points


def gain_sweep(force_bandwidths: list[float], retract_bandwidths: list[float], inertia: float = 1.0,
               executor: SweepExecutor | None = None, controller: str = "force",
               options: ReferenceOptions = SWEEP_OPTIONS) -> tuple[list[SweepPoint], SweepPoint]:
    """A grid of the two bandwidths [Hz] (thesis law: critically damped gains of the force and
    retract loops; ``controller="predictive"``: its force and CoM loops); returns all points
    and the best (lowest score, then least positive motor work)."""
    points = _points(gain_settings(force_bandwidths, retract_bandwidths, inertia), executor, controller, options)
    return points, best_point(points)


def best_point(points: list[SweepPoint]) -> SweepPoint:
    """The lowest score, then the least positive motor work."""
    return min(points, key=lambda p: (round(p.score, 6), p.motor_work))


def inertia_sweep(inertias: list[float], force_hz: float, retract_hz: float, executor: SweepExecutor | None = None,
                  controller: str = "force", options: ReferenceOptions = SWEEP_OPTIONS) -> list[SweepPoint]:
    """Drop and soft at each reflected inertia [kg.m2], at the given bandwidths: the thesis
    law's gains critically damped on its J (so the loop dynamics are the same and only the
    motor's mass changes); the predictive law predicts with the J it is given."""
    return _points(inertia_settings(inertias, force_hz, retract_hz), executor, controller, options)
