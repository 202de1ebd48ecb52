"""Ground model: surface height and compliance, disturbance schedules, random terrain (numpy only)."""

from .scenarios import DISTURBANCES, SCENARIO_NAMES, SCENARIOS, drop, random_terrain, scenario, soft, undisturbed
from .schedule import GroundChange, GroundModel, GroundSchedule, GroundSurface

__all__ = [
    "DISTURBANCES", "SCENARIO_NAMES", "SCENARIOS", "GroundChange", "GroundModel", "GroundSchedule", "GroundSurface",
    "drop", "random_terrain", "scenario", "soft", "undisturbed",
]
