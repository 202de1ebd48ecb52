"""The one table of ``--controller`` names: which shipped system each runs, which controller
FMU, which law the reference runs for it (and whether it samples and holds it), and what
reports call it.

Every command (``run``, ``sweep``, ``export-ssp``, ``reproduce``, ``reference``) takes its
names and their help from here, the reference its kinds of law (:data:`REFERENCE_LAWS`), and the
dating of measurements its FMUs, so a controller added here is offered everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass

from cosim.system.spec import SHIPPED_SYSTEMS

__all__ = ["ControllerPreset", "CONTROLLERS", "CONTROLLER_SYSTEMS", "REFERENCE_LAWS", "SAMPLED_LAWS", "controller_help",
           "reference_help", "law_name"]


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
        or ``adaptive``: :data:`REFERENCE_LAWS`).
    law : str
        What the reports, figures and tables call it ("thesis law", "predictive law").
    sampled : bool
        The law is sampled and held at the step (the reference runs it so); else continuous.
    """

    name: str
    system: str
    fmu: str | None
    help: str
    reference: str
    law: str
    sampled: bool = False


CONTROLLERS = {preset.name: preset for preset in (
    ControllerPreset("passive", "passive", None, "locked motor", "passive", "passive"),
    ControllerPreset("force", "force", None, "thesis law, Python FMU", "force", "thesis law"),
    ControllerPreset("force-c", "force", "builtin:ForceControllerC", "thesis law, C, FMI 2", "force", "thesis law (C)"),
    ControllerPreset("force-c3", "force", "builtin:ForceControllerC3", "thesis law, C, FMI 3", "force", "thesis law (C, FMI 3)"),
    ControllerPreset("predictive", "force", "builtin:PredictiveController", "predictive sampled law (beyond the thesis), Python FMU",
                     "predictive", "predictive law", sampled=True),
    ControllerPreset("adaptive", "force", "builtin:AdaptiveController",
                     "adaptive law: the predictive law on online estimates of mass, force offset, inertia and contact, Python FMU",
                     "adaptive", "adaptive law", sampled=True),
)}
CONTROLLER_SYSTEMS = {name: SHIPPED_SYSTEMS[preset.system] for name, preset in CONTROLLERS.items()}
REFERENCE_LAWS = tuple(dict.fromkeys(preset.reference for preset in CONTROLLERS.values()))
"""The reference's kinds of controller, in the table's order: passive, force, predictive, adaptive."""
SAMPLED_LAWS = tuple(dict.fromkeys(preset.reference for preset in CONTROLLERS.values() if preset.sampled))
"""The kinds the reference samples and holds at the step (the others it runs continuously)."""


def law_name(controller: str) -> str:
    """What reports call a ``--controller`` name's law ("thesis law", "predictive law"); an
    unknown name is returned as it is."""
    return CONTROLLERS[controller].law if controller in CONTROLLERS else controller


def reference_help(default: str = "force") -> str:
    """The reference's ``--controller`` help: each kind of law, what reports call it, and how
    the reference runs it."""
    def phrase(kind: str) -> str:
        preset = CONTROLLERS[kind]
        how = "locked motor" if kind == "passive" else f"the {preset.law}, " + (
            "sampled and held every --step-size" if preset.sampled else "continuous")
        return f"{kind} ({how}{'; default' if kind == default else ''})"

    return ", ".join(phrase(kind) for kind in REFERENCE_LAWS)


def controller_help(default: str | None = "force") -> str:
    """``--controller`` help listing every controller."""
    names = ", ".join(f"{name} ({preset.help})" for name, preset in CONTROLLERS.items())
    return names + (f"; default {default}" if default else "")
