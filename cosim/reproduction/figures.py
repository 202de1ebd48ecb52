"""The thesis's figures 6.1 to 6.6 (and an undisturbed overview) from a reproduction's runs."""

from __future__ import annotations

from pathlib import Path

from cosim.files import figure_png, write_atomically
from cosim.system.controllers import law_name

__all__ = ["write_figures", "render_figures", "FIGURES"]

FIGURES = {
    "drop": ("fig6_1_drop_com.png", "fig6_2_drop_toe_force.png", "fig6_3_drop_motor.png"),
    "soft": ("fig6_4_soft_com.png", "fig6_5_soft_toe_force.png", "fig6_6_soft_motor.png"),
    "undisturbed": ("fig_undisturbed.png",),
}
_TITLES = {"drop": "unexpected 5 cm drop of the ground", "soft": "unexpected soft ground (10 kN/m)"}


def _legend_below(axis, handles_from=None) -> None:
    """The legend under ``axis`` (the bottom one of a figure), outside the data: inside, every
    corner of these figures hides a curve somewhere (the dropped ground, a third peak)."""
    source = handles_from if handles_from is not None else axis
    handles, labels = source.get_legend_handles_labels()
    # Half an inch under the axis, below the tick labels and the axis label, whatever its height.
    below = -0.55 / (axis.get_position().height * axis.figure.get_figheight())
    axis.legend(handles, labels, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, below), ncol=3, frameon=False)


_COLORS = ("tab:red", "tab:green", "tab:purple", "tab:orange", "tab:olive", "tab:cyan", "tab:pink")
# What each disturbance is, as the shading of the time it lasts is labelled, and how the ground
# columns tell when it is on.
_DISTURBED = {"soft": ("soft ground", "ground.ground_compliance", 1.0), "drop": ("ground 5 cm lower", "ground.ground_height", -1.0)}


def _shade_disturbance(axis, result, scenario: str, labelled: bool) -> None:
    """Shade the intervals where ``result``'s ground is disturbed (soft: compliance above 0;
    drop: height below 0), behind the curves; ``labelled`` gives the legend its entry."""
    import numpy as np

    if scenario not in _DISTURBED or result is None:
        return
    text, column, sign = _DISTURBED[scenario]
    on = sign * np.asarray(result[column]) > 0
    edges = np.flatnonzero(np.diff(np.concatenate(([0], on.astype(int), [0]))))
    last = len(result.time) - 1
    for k, (begin, end) in enumerate(zip(edges[::2], edges[1::2])):
        axis.axvspan(result.time[begin], result.time[min(end, last)], color="0.8", alpha=0.45, lw=0, zorder=0,
                     label=text if labelled and k == 0 else None)


def write_figures(out_dir: Path, runs: dict, nominal, step_size: float, controllers=("force",)) -> list[Path]:
    """Write the PNG figures into ``out_dir`` (see :func:`render_figures`); returns their paths."""
    return [write_atomically(Path(out_dir) / name, png) for name, png in render_figures(runs, nominal, step_size, controllers).items()]


def render_figures(runs: dict, nominal, step_size: float, controllers=("force",)) -> dict[str, bytes]:
    """The PNG figures, by file name, in memory (the reproduction renders them while its sweeps
    run and writes them with its other files at the end).

    Parameters
    ----------
    runs : dict
        ``(scenario, controller, source) -> SimulationResult`` with source ``cosim`` or ``reference``;
        a controller without reference runs (one of the user's) has co-simulation curves only.
    nominal : controller.NominalHopper
        For the undisturbed nominal trajectory and the desired force.
    step_size : float
        Communication step of the co-simulation runs, for the legends [s].
    controllers : sequence of str
        The force controllers, overlaid in this order.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = {}
    label = f"co-sim, h = {1e3 * step_size:g} ms"
    colors = dict(zip(controllers, _COLORS))
    for scenario in ("drop", "soft"):
        com_name, force_name, motor_name = FIGURES[scenario]
        passive = runs[scenario, "passive", "cosim"]
        disturbed = runs[scenario, controllers[0], "cosim"]  # the ground as the first controller met it
        t = runs[scenario, controllers[0], "cosim"].time
        y_nominal = nominal.body_height_array(t)
        f_desired = nominal.desired_force_array(t)

        figure, axis = plt.subplots(figsize=(9, 4.6))
        axis.plot(t, 1e2 * y_nominal, "k--", lw=1, label="undisturbed nominal")
        axis.plot(passive.time, 1e2 * passive["plant.body_height"], color="tab:blue", label="passive spring-mass")
        for controller in controllers:
            force, reference = runs[scenario, controller, "cosim"], runs.get((scenario, controller, "reference"))
            axis.plot(force.time, 1e2 * force["plant.body_height"], color=colors[controller], label=f"{law_name(controller)} ({label})")
            if reference is not None:
                axis.plot(reference.time, 1e2 * reference["plant.body_height"], color=colors[controller], lw=0.9, ls=":", alpha=0.8,
                          label=f"{law_name(controller)} (monolithic reference)")
        axis.plot(t, 1e2 * runs[scenario, controllers[0], "cosim"]["ground.ground_height"], color="tab:brown", lw=1, label="ground height")
        axis.set(xlabel="time [s]", ylabel="height [cm]", title=f"Centre-of-mass trajectories, {_TITLES[scenario]}")
        _shade_disturbance(axis, disturbed, scenario, True)
        _legend_below(axis)
        axis.grid(alpha=0.3)
        written[com_name] = figure_png(figure)

        figure, axis = plt.subplots(figsize=(9, 4.6))
        axis.plot(t, f_desired, "k--", lw=1, label="desired (ideal passive hopper)")
        axis.plot(passive.time, passive["plant.spring_force"], color="tab:blue", label="passive spring-mass")
        for controller in controllers:
            force, reference = runs[scenario, controller, "cosim"], runs.get((scenario, controller, "reference"))
            axis.plot(force.time, force["plant.spring_force"], color=colors[controller], label=f"{law_name(controller)} ({label})")
            if reference is not None:
                axis.plot(reference.time, reference["plant.spring_force"], color=colors[controller], lw=0.9, ls=":", alpha=0.8,
                          label=f"{law_name(controller)} (reference)")
        axis.set(xlabel="time [s]", ylabel="toe force [N]", title=f"Toe-force profiles, {_TITLES[scenario]}")
        _shade_disturbance(axis, disturbed, scenario, True)
        _legend_below(axis)
        axis.grid(alpha=0.3)
        written[force_name] = figure_png(figure)

        panels = [
            ("plant.applied_motor_torque", 1.0, "torque [N.m]"),
            ("plant.motor_angle", 1.0, "angle [rad]"),
            ("plant.motor_velocity", 1.0, "velocity [rad/s]"),
            ("plant.motor_power", 1.0, "motor power [W]"),
            ("plant.spring_power", 1.0, "spring power [W]"),
        ]
        figure, axes = plt.subplots(len(panels), 1, figsize=(9, 9.5), sharex=True)
        for axis, (column, scale, ylabel) in zip(axes, panels):
            for controller in controllers:
                force, reference = runs[scenario, controller, "cosim"], runs.get((scenario, controller, "reference"))
                axis.plot(force.time, scale * force[column], color=colors[controller], lw=1, label=f"{law_name(controller)} ({label})")
                if reference is not None:
                    axis.plot(reference.time, scale * reference[column], color=colors[controller], lw=0.9, ls=":", alpha=0.8, label=f"{law_name(controller)} (reference)")
            axis.set_ylabel(ylabel, fontsize=8)
            axis.grid(alpha=0.3)
            _shade_disturbance(axis, disturbed, scenario, axis is axes[0])
        _legend_below(axes[-1], axes[0])
        axes[0].set_title(f"Force-controlled motor, {_TITLES[scenario]}")
        axes[-1].set_xlabel("time [s]")
        written[motor_name] = figure_png(figure)

    passive = runs["undisturbed", "passive", "cosim"]
    figure, axes = plt.subplots(2, 1, figsize=(9, 6.4), sharex=True)
    axes[0].plot(passive.time, 1e2 * passive["plant.body_height"], color="tab:blue", label="passive")
    for controller in controllers:
        force = runs["undisturbed", controller, "cosim"]
        axes[0].plot(force.time, 1e2 * force["plant.body_height"], color=colors[controller], ls="--", label=f"{law_name(controller)} ({label})")
        axes[1].plot(force.time, force["plant.motor_power"], color=colors[controller], lw=1)
    axes[0].set_ylabel("height [cm]")
    axes[0].set_title("Undisturbed: force-controlled vs passive hopper")
    axes[1].set(xlabel="time [s]", ylabel="motor power [W]")
    _legend_below(axes[1], axes[0])
    for axis in axes:
        axis.grid(alpha=0.3)
    written[FIGURES["undisturbed"][0]] = figure_png(figure)
    return written
