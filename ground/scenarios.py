"""The thesis's ground scenarios (docs/physics.md section 4) and seeded random terrain."""

from __future__ import annotations

from .schedule import GroundChange, GroundSchedule, GroundSurface

__all__ = ["SCENARIOS", "DISTURBANCES", "SCENARIO_NAMES", "scenario", "undisturbed", "drop", "soft", "random_terrain"]


def undisturbed() -> GroundSchedule:
    """Rigid flat ground at height 0 throughout."""
    return GroundSchedule(GroundSurface(0.0, 0.0), (), "undisturbed")


def drop(drop_depth: float = 0.05) -> GroundSchedule:
    """Rigid ground that is ``drop_depth`` [m] lower for the second hop only.

    After the first liftoff the surface is at ``-drop_depth``; after the second it is back at 0.
    """
    return GroundSchedule(
        GroundSurface(0.0, 0.0),
        (
            GroundChange(GroundSurface(-drop_depth, 0.0), after_liftoff=1),
            GroundChange(GroundSurface(0.0, 0.0), after_liftoff=2),
        ),
        "drop",
    )


def soft(soft_compliance: float = 1.0e-4) -> GroundSchedule:
    """Ground at height 0 that turns into a spring of compliance ``soft_compliance`` [m/N]
    after the first liftoff and stays so (1e-4 m/N is the thesis's 10 kN/m)."""
    return GroundSchedule(
        GroundSurface(0.0, 0.0), (GroundChange(GroundSurface(0.0, soft_compliance), after_liftoff=1),), "soft"
    )


SCENARIOS = {"undisturbed": undisturbed, "drop": drop, "soft": soft}
# The disturbance scenarios of docs/physics.md section 4 (the reference and the reproduction run
# these), and every scenario the Ground FMU takes: those and the seeded random terrain. The one
# list of names; the FMU numbers them in this order (scenario_number 0 to 3).
DISTURBANCES = tuple(SCENARIOS)
SCENARIO_NAMES = (*DISTURBANCES, "random")


def scenario(name: str, **options: float) -> GroundSchedule:
    """The preset called ``name`` (``undisturbed``, ``drop``, ``soft``) with its options.

    Raises
    ------
    ValueError
        For an unknown name, listing the known ones.
    """
    try:
        factory = SCENARIOS[name]
    except KeyError:
        raise ValueError(f"unknown scenario {name!r}; known: {', '.join(SCENARIOS)}") from None
    return factory(**options)


def random_terrain(
    seed: int,
    hops: int,
    height_range: tuple[float, float] = (-0.05, 0.05),
    compliance_range: tuple[float, float] = (0.0, 1.0e-4),
) -> GroundSchedule:
    """Terrain that changes after every liftoff, drawn from a seeded generator.

    Parameters
    ----------
    seed : int
        Seed of ``numpy.random.default_rng``; the same seed gives the same terrain everywhere.
    hops : int
        Number of changes (one after each of the first ``hops`` liftoffs).
    height_range : (float, float)
        Bounds of the surface height [m], drawn uniformly.
    compliance_range : (float, float)
        Bounds of the compliance [m/N], drawn uniformly.
    """
    for name, (low, high) in (("height_range", height_range), ("compliance_range", compliance_range)):
        if not low <= high:
            raise ValueError(f"random_terrain.{name} must be (low, high) with low <= high, got {(low, high)!r}")
    import numpy as np  # here: the other scenarios, and so an FMU that runs only those, need no numpy

    rng = np.random.default_rng(seed)
    heights = rng.uniform(height_range[0], height_range[1], size=hops)
    compliances = rng.uniform(compliance_range[0], compliance_range[1], size=hops)
    changes = tuple(
        GroundChange(GroundSurface(float(h), float(c)), after_liftoff=i + 1)
        for i, (h, c) in enumerate(zip(heights, compliances))
    )
    return GroundSchedule(GroundSurface(0.0, 0.0), changes, f"random-terrain-{seed}")
