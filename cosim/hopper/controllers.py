"""The one table of ``--controller`` names: which shipped system each runs, which controller
FMU, which law the reference runs for it, and what reports call it.

Every command (``run``, ``sweep``, ``export-ssp``, ``reproduce``, ``reference``) takes its
names and their help from here, so a controller added here is offered everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass

from cosim.system.spec import SHIPPED_SYSTEMS

__all__ = ["ControllerPreset", "CONTROLLERS", "CONTROLLER_SYSTEMS", "controller_help", "law_name"]


@dataclass(frozen=True)
class ControllerPreset:
    """A ``--controller`` name: which shipped system it runs, for the force system which
    controller FMU, and which law the reference runs for it.

    Attributes
    ----------
    name : str
    system : str
        ``passive`` or ``force``: the shipped system file, and the reference's kind of controller.
    fmu : str or None
        The controller FMU when it is not the system file's own.
    help : str
        One phrase for ``--help``.
    reference : str
        The reference's kind of controller for this law (``passive``, ``force``, ``predictive``
        or ``adaptive``: :data:`cosim.analysis.cases.CONTROLLERS`).
    law : str
        What the reports, figures and tables call it ("thesis law", "predictive law").
    """

    name: str
    system: str
    fmu: str | None
    help: str
    reference: str
    law: str


CONTROLLERS = {preset.name: preset for preset in (
    ControllerPreset("passive", "passive", None, "locked motor", "passive", "passive"),
    ControllerPreset("force", "force", None, "thesis law, Python FMU", "force", "thesis law"),
    ControllerPreset("force-c", "force", "builtin:ForceControllerC", "thesis law, C, FMI 2", "force", "thesis law (C)"),
    ControllerPreset("force-c3", "force", "builtin:ForceControllerC3", "thesis law, C, FMI 3", "force", "thesis law (C, FMI 3)"),
    ControllerPreset("predictive", "force", "builtin:PredictiveController", "predictive sampled law (beyond the thesis), Python FMU",
                     "predictive", "predictive law"),
    ControllerPreset("adaptive", "force", "builtin:AdaptiveController",
                     "adaptive law: the predictive law on online estimates of mass, force offset, inertia and contact, Python FMU",
                     "adaptive", "adaptive law"),
)}
CONTROLLER_SYSTEMS = {name: SHIPPED_SYSTEMS[preset.system] for name, preset in CONTROLLERS.items()}


def law_name(controller: str) -> str:
    """What reports call a ``--controller`` name's law ("thesis law", "predictive law"); an
    unknown name is returned as it is."""
    return CONTROLLERS[controller].law if controller in CONTROLLERS else controller


def controller_help(default: str | None = "force") -> str:
    """``--controller`` help listing every controller."""
    names = ", ".join(f"{name} ({preset.help})" for name, preset in CONTROLLERS.items())
    return names + (f"; default {default}" if default else "")
