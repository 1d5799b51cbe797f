"""Plots of a run in the spirit of the paper's Figs. 4-7 (velocity, slip vs s_d, desired torque,
adaptive parameters). Takes the trace dict of the closed loop (or of a bag); writes PNG files."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_run(traces: dict[str, np.ndarray], out_dir: str | Path, title: str = "",
             wheel_radius_m: float | None = None) -> list[Path]:
    """Write fig4_velocity.png, fig5_slip.png, fig6_desired_torque.png,
    fig7_adaptive_parameters.png and overview.png into out_dir; return their paths."""
    plt = _pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t = traces["t_s"]

    def velocity(ax):
        ax.plot(t, traces["velocity_m_s"], label="v (vehicle)")
        if wheel_radius_m is not None and "wheel_speed_rad_s" in traces:
            ax.plot(t, traces["wheel_speed_rad_s"] * wheel_radius_m, "--", label="omega R (wheel)")
        ax.set_ylabel("velocity [m/s]")
        ax.set_title("Fig. 4 style: acceleration with stabilised slip")
        ax.legend(loc="best")

    def slip(ax):
        ax.plot(t, traces["slip"], label="s (true)")
        ax.plot(t, traces["s_d"], "k--", label="s_d")
        ax.set_ylabel("slip [-]")
        ax.set_title("Fig. 5 style: slip stabilisation")
        ax.legend(loc="best")

    def torque(ax):
        ax.plot(t, traces["t_nd_nm"] / 1e3, label="T_Nd (desired)")
        ax.plot(t, traces["torque_nm"] / 1e3, label="T_N (actual)")
        ax.plot(t, traces["torque_command_nm"] / 1e3, lw=0.6, alpha=0.7, label="T_z (command)")
        ax.set_ylabel("torque [kN m]")
        ax.set_title("Fig. 6 style: desired torque")
        ax.legend(loc="best")

    def params(ax):
        for name in ("c_mu", "c_f1", "c_f2", "a_1", "a_2"):
            values = traces.get(name)
            if values is not None and np.isfinite(values).any():
                ax.plot(t, values, label=name)
        ax.set_ylabel("adaptive parameter [-]")
        ax.set_title("Fig. 7 style: adaptive parameters")
        ax.legend(loc="best")

    panels = [("fig4_velocity.png", velocity), ("fig5_slip.png", slip),
              ("fig6_desired_torque.png", torque), ("fig7_adaptive_parameters.png", params)]
    written = []
    for filename, draw in panels:
        fig, ax = plt.subplots(figsize=(7, 3.5))
        draw(ax)
        ax.set_xlabel("time [s]")
        ax.grid(True, alpha=0.3)
        fig.tight_layout()
        fig.savefig(out / filename, dpi=110)
        plt.close(fig)
        written.append(out / filename)
    fig, axes = plt.subplots(4, 1, figsize=(8, 11), sharex=True)
    for ax, (_, draw) in zip(axes, panels):
        draw(ax)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out / "overview.png", dpi=90)
    plt.close(fig)
    written.append(out / "overview.png")
    return written
