"""One record of everything a user overrides in a system, and where each value came from.

The command line (``--fmu``, ``--set``, ``--step-size``, a scenario, a controller) and the
studies build an :class:`Overrides`; :meth:`cosim.system.spec.SystemSpec.with_overrides` applies
it in one go. Each value keeps what the user typed (``--set plant.body_mass=12``), so a problem
found later (a refused start value, an FMU that does not open) names the option, not a file the
user never opened.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

__all__ = ["Overrides"]


@dataclass(frozen=True)
class Overrides:
    """FMUs, start values and experiment settings that replace a system's own.

    Attributes
    ----------
    fmus : dict of str to tuple of (str, str)
        Per instance, the FMU (a path or ``builtin:NAME``) and where it came from.
    starts : dict of str to tuple of (object, str)
        Per ``instance.variable``, the start value and where it came from.
    experiment : dict of str to object
        Experiment fields (``start``, ``stop``, ``step``, ``coupling``, ``order``) to replace;
        None values are left out.
    isolate : dict of str to str
        Instances to host in a process of their own, and where each was asked for.
    """

    fmus: dict[str, tuple[str, str]] = field(default_factory=dict)
    starts: dict[str, tuple[object, str]] = field(default_factory=dict)
    experiment: dict[str, object] = field(default_factory=dict)
    isolate: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "experiment", {k: v for k, v in self.experiment.items() if v is not None})

    def merged(self, later: Overrides) -> Overrides:
        """These overrides with ``later``'s on top (a key in both takes ``later``'s value)."""
        return Overrides({**self.fmus, **later.fmus}, {**self.starts, **later.starts}, {**self.experiment, **later.experiment},
                         {**self.isolate, **later.isolate})

    def fmu_of(self, component) -> str:
        """The FMU ``component`` (a :class:`~cosim.system.spec.ComponentSpec`) has once overridden."""
        return self.fmus[component.name][0] if component.name in self.fmus else component.fmu

    def start_of(self, component) -> dict:
        """The start values ``component`` has once overridden (its own, then these on top)."""
        prefix = f"{component.name}."
        return {**component.start, **{key[len(prefix):]: value for key, (value, _) in self.starts.items() if key.startswith(prefix)}}

    def experiment_of(self, experiment):
        """``experiment`` (an :class:`~cosim.system.spec.Experiment`) with these fields replaced (unchecked)."""
        return replace(experiment, **self.experiment)

    def origins(self) -> dict[str, str]:
        """What the user typed for each value, keyed as ``SystemSpec.origins`` is
        (``fmu:INSTANCE``, ``start:INSTANCE.VARIABLE``)."""
        said = {f"fmu:{instance}": origin for instance, (_, origin) in self.fmus.items() if origin}
        said.update({f"start:{key}": origin for key, (_, origin) in self.starts.items() if origin})
        return said
