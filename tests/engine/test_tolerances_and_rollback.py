"""Where the master's own rules live, tested there: the tolerance each component is given, in
process and isolated, and the iterative coupling's rollback before every iteration after the
first, seen in the numbers, not in an iteration count."""

from __future__ import annotations

import numpy as np
import pytest
from support.c_test_fmus import build_resetter_fmu
from support.mock_components import MockComponent

from cosim.engine.master import Master
from cosim.system.spec import ComponentSpec, ConnectionSpec, Experiment, SystemSpec, load_system


class WithDefaultTolerance(MockComponent):
    """A mock whose model description would give a default experiment's tolerance."""

    def __init__(self, name, default=None):
        super().__init__(name, outputs={"y": lambda t, u: t})
        self.default = default

    def default_tolerance(self):
        return self.default


# (the component's own, the experiment's, the FMU's default) -> what it is given
PRECEDENCE = [
    ((None, None, None), None),
    ((None, None, 1e-6), 1e-6),
    ((None, 1e-4, 1e-6), 1e-4),
    ((1e-3, 1e-4, 1e-6), 1e-3),
    ((1e-3, None, 1e-6), 1e-3),
    ((1e-3, None, None), 1e-3),
]


@pytest.mark.parametrize(("tolerances", "given"), PRECEDENCE)
def test_a_component_is_given_its_own_tolerance_over_the_experiments_over_its_default(tolerances, given):
    own, experiment, default = tolerances
    component = WithDefaultTolerance("r", default)
    other = WithDefaultTolerance("s", 1e-7)
    spec = SystemSpec((ComponentSpec("r", "mock", {}, 1, own), ComponentSpec("s", "mock")), (),
                      Experiment(0.0, 0.3, 0.1, "gauss-seidel", None, experiment))
    result = Master(spec, {"r": component, "s": other}).run()
    assert component._experiment == (0.0, 0.3, given)
    # The other component has none of its own: the experiment's, else its default.
    assert other._experiment[2] == (experiment if experiment is not None else 1e-7)
    assert result.metadata["tolerances"] == {"r": given, "s": other._experiment[2]}


def _resetter_system(tmp_path, fmu, experiment: str, component: str):
    path = tmp_path / "r.toml"
    path.write_text(f'[experiment]\nstep = 0.1\nstop = 0.5\n{experiment}\n\n[[components]]\nname = "r"\nfmu = "{fmu}"\n'
                    f'isolate = true\n{component}\n')
    return load_system(path)


@pytest.mark.parametrize("version", [2, 3])
def test_an_isolated_fmu_is_given_its_tolerance_across_the_pipe(tmp_path, version):
    # The resetter's output "tolerance" is what its setup call was given (FMI 3: initialization mode).
    fmu = build_resetter_fmu(tmp_path / "fmu", version)
    for experiment, component, given in (("", "", 1e-6), ("tolerance = 1e-4", "", 1e-4), ("tolerance = 1e-4", "tolerance = 1e-3", 1e-3)):
        result = Master(_resetter_system(tmp_path, fmu, experiment, component)).run()
        assert set(result["r.tolerance"]) == {given}, (experiment, component)
        assert result.metadata["tolerances"] == {"r": given}


class Accumulator(MockComponent):
    """State ``x``, ``dx/dt = u`` over each step from the input held at its start; output
    ``y = x + c u`` read live (direct feedthrough). Two of them in a loop make an algebraic loop
    whose answer depends on the state each iteration starts from. ``starts`` keeps the state
    every ``do_step`` began from, through rollbacks."""

    def __init__(self, name, x0, c):
        super().__init__(name, inputs=["u"], outputs={"y": lambda t, u: self.x + c * u["u"]}, feedthrough=True)
        self.x, self.c = x0, c
        self.starts: list[tuple[float, float]] = []

    def do_step(self, time, step_size):
        self.starts.append((time, self.x))
        self.x += step_size * self.inputs["u"]
        return super().do_step(time, step_size)

    def save_state(self):
        return (self.x, super().save_state())

    def restore_state(self, state):
        self.x, rest = state
        super().restore_state(rest)


def test_each_iteration_of_the_iterative_coupling_starts_from_the_step_start():
    h, (xa, xb), (ca, cb) = 0.1, (1.0, -0.5), (0.5, -0.3)
    a, b = Accumulator("a", xa, ca), Accumulator("b", xb, cb)
    spec = SystemSpec((ComponentSpec("a", "mock"), ComponentSpec("b", "mock")),
                      (ConnectionSpec("a.y", "b.u"), ConnectionSpec("b.y", "a.u")), Experiment(0.0, 1.0, h, "iterative"))
    result = Master(spec, {"a": a, "b": b}).run()
    assert max(result.metadata["iterations"]) > 2  # the loop does iterate, so a missed rollback would show
    # The step's fixed point, solved here: u_a = x_b + (h + c_b) u_b and u_b = x_a + (h + c_a) u_a,
    # with each state advanced once, by h u, from where the step started.
    expected_a, expected_b, step_starts = [], [], []
    for _ in range(10):
        step_starts.append((xa, xb))
        ua, ub = np.linalg.solve([[1.0, -(h + cb)], [-(h + ca), 1.0]], [xb, xa])
        xa, xb = xa + h * ua, xb + h * ub
        expected_a.append(xa + ca * ua)
        expected_b.append(xb + cb * ub)
    assert np.allclose(result["a.y"][1:], expected_a, rtol=0, atol=1e-9)
    assert np.allclose(result["b.y"][1:], expected_b, rtol=0, atol=1e-9)
    assert a.x == pytest.approx(xa, abs=1e-9) and b.x == pytest.approx(xb, abs=1e-9)
    # Every iteration of a step, the first and each one after, began from the state at the step's start.
    for component, index in ((a, 0), (b, 1)):
        for time, x in component.starts:
            n = round(time / h)
            assert x == pytest.approx(step_starts[n][index], abs=1e-9), (component.name, time)
        assert len(component.starts) == sum(result.metadata["iterations"])
