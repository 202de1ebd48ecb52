"""The co-simulation capability flags of a model description are honoured before anything runs."""

import pytest
from support.mock_components import MockComponent

from cosim.engine.master import Master
from cosim.errors import ComponentError, SystemDescriptionError
from cosim.system.spec import ComponentSpec, Experiment, SystemSpec


class Flagged(MockComponent):
    """A mock declaring capability flags as a model description would."""

    def __init__(self, name, flags, identity="{same-guid}"):
        super().__init__(name, outputs={"y": lambda t, inputs: t})
        self.flags = {**flags, "identity": identity}

    def capability(self, flag):
        return self.flags.get(flag)


def spec(parts, stop=1.0, step=0.1, multiples=None):
    multiples = multiples or {}
    components = tuple(ComponentSpec(p.name, "mock", {}, multiples.get(p.name, 1)) for p in parts)
    return SystemSpec(components, (), Experiment(0.0, stop, step)), {p.name: p for p in parts}


def test_a_fixed_step_fmu_refuses_a_shortened_last_step_and_says_what_would_do():
    fixed = {"canHandleVariableCommunicationStepSize": False}
    with pytest.raises(SystemDescriptionError, match=r"does not divide the interval 0 .. 1.05 s.*a stop time of 1.0 s would do"):
        Master(*spec([Flagged("a", fixed)], stop=1.05))
    with pytest.raises(SystemDescriptionError, match="a step of 0.3 s does not divide"):  # its own step, 3 base steps
        Master(*spec([Flagged("a", fixed)], stop=1.0, multiples={"a": 3}))
    unit = Flagged("a", fixed)
    result = Master(*spec([unit], stop=1.2, multiples={"a": 3})).run()  # four equal steps of 0.3 s: fine
    assert result.complete and [round(h, 12) for _, h, _ in unit.steps] == [0.3] * 4


def test_an_fmu_that_needs_its_execution_tool_is_refused():
    with pytest.raises(SystemDescriptionError, match="needs its execution tool"):
        Master(*spec([Flagged("a", {"needsExecutionTool": True})]))


def test_an_fmu_instantiable_once_per_process_is_refused_twice_in_one_system():
    once = {"canBeInstantiatedOnlyOncePerProcess": True}
    with pytest.raises(SystemDescriptionError, match="only once per process .* 'a' uses it already"):
        Master(*spec([Flagged("a", once), Flagged("b", once)]))
    Master(*spec([Flagged("a", once), Flagged("b", once, identity="{other-guid}")])).run()  # two different FMUs: fine


def test_a_second_live_instance_of_a_once_per_process_fmu_is_refused(built_fmus, monkeypatch):
    from cosim.fmi import open_fmu_component

    first = open_fmu_component("first", built_fmus["ForceControllerC"])
    second = open_fmu_component("second", built_fmus["ForceControllerC"])
    for unit in (first, second):
        monkeypatch.setattr(type(unit.description.coSimulation), "canBeInstantiatedOnlyOncePerProcess", True, raising=False)
    first.instantiate()
    try:
        with pytest.raises(ComponentError, match="only once per process.*instance 'first' of it is alive"):
            second.instantiate()
    finally:
        first.free()
        second.free()
    second.instantiate()  # once the first is freed, a new one may live
    second.free()


def test_discard_retries_are_refused_for_a_fixed_step_fmu():
    with pytest.raises(SystemDescriptionError, match="retrying a step as sub-steps changes the step size, which a cannot"):
        Master(*spec([Flagged("a", {"canHandleVariableCommunicationStepSize": False})]), discard_retries=2)


def test_discard_retries_are_refused_for_a_component_that_cannot_save_its_state_or_a_multi_rate_system():
    class Unsaveable(Flagged):
        can_save_state = False

    with pytest.raises(SystemDescriptionError, match=r"discard retries need every component to save its state in a "
                                                     r"single-rate system: a cannot save and restore its state"):
        Master(*spec([Unsaveable("a", {})]), discard_retries=1)
    with pytest.raises(SystemDescriptionError, match=r"single-rate system: b has step_multiple 2 \(a retry steps every "
                                                     r"component over each sub-step\)"):
        Master(*spec([Flagged("a", {}), Flagged("b", {})], multiples={"b": 2}), discard_retries=1)
