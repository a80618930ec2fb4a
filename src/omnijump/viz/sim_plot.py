"""Tracked against planned: CoM height, CoM travel, yaw and the twelve joint angles."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt
import mujoco
import numpy as np
from matplotlib.axes import Axes

from omnijump.errors import InvalidInputError
from omnijump.files import atomic_write, check_output_path
from omnijump.geometry import rpy_from_matrix
from omnijump.jump.trajectory import JumpTrajectory
from omnijump.robot.model import LEG_NAMES
from omnijump.sim.jump_sim import SimResult


def _yaw_rad(qpos: np.ndarray) -> np.ndarray:
    R = np.zeros(9)
    yaw = []
    for row in qpos:
        mujoco.mju_quat2Mat(R, row[3:7] / np.linalg.norm(row[3:7]))
        yaw.append(rpy_from_matrix(R.reshape(3, 3))[2])
    return np.unwrap(np.array(yaw))


def plot_tracking(traj: JumpTrajectory, result: SimResult, out_path: str | Path) -> Path:
    """Plot the simulated jump (solid) over the plan (dashed, markers at the knots)."""
    out = check_output_path(out_path, "plot", suffixes=(".png",))
    if result.t_s.size < 2:
        raise InvalidInputError("result", result.t_s.size, "a simulation with a trace")
    fig, axes = plt.subplots(2, 3, figsize=(14, 7), constrained_layout=True)
    t_plan, t_sim = traj.t_s, result.t_s
    h = traj.params.h_obs_m

    def mark(ax: Axes) -> None:
        t_lo = t_plan[traj.liftoff_index]
        ax.axvline(t_lo, color="0.6", lw=0.8, ls=":")
        if result.touchdown_time_s is not None:
            ax.axvline(result.touchdown_time_s, color="tab:red", lw=0.8, ls=":")
        ax.grid(alpha=0.3)
        ax.set_xlabel("time (s)")

    ax = axes[0, 0]
    ax.plot(t_plan, traj.com_pos_m[:, 2], "k--o", ms=3, label="planned")
    ax.plot(t_sim, result.com_m[:, 2], "tab:blue", label="simulated")
    ax.axhline(h, color="tab:brown", lw=0.8, label="step top")
    ax.set_ylabel("CoM height (m)")
    ax.legend(fontsize=8)
    ax = axes[0, 1]
    ax.plot(t_plan, traj.com_pos_m[:, 0], "k--o", ms=3, label="x planned")
    ax.plot(t_sim, result.com_m[:, 0], "tab:blue", label="x simulated")
    ax.plot(t_plan, traj.com_pos_m[:, 1], "--o", color="0.5", ms=3, label="y planned")
    ax.plot(t_sim, result.com_m[:, 1], "tab:orange", label="y simulated")
    ax.axhline(0.0, color="tab:brown", lw=0.8)
    ax.set_ylabel("CoM position (m), edge at x = 0")
    ax.legend(fontsize=8)
    ax = axes[0, 2]
    ax.plot(t_plan, np.unwrap(traj.q[:, 5]), "k--o", ms=3, label="planned")
    ax.plot(t_sim, _yaw_rad(result.qpos), "tab:blue", label="simulated")
    ax.set_ylabel("yaw (rad)")
    lo, hi = ax.get_ylim()
    if hi - lo < 0.2:  # a straight jump: show its yaw on a readable scale, not 1e-14
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - 0.1, mid + 0.1)
    ax.legend(fontsize=8)
    colours = ("tab:blue", "tab:orange", "tab:green", "tab:red")
    for j, joint in enumerate(("abad", "hip", "knee")):
        ax = axes[1, j]
        for leg, colour in zip(range(4), colours, strict=True):
            col = 3 * leg + j
            ax.plot(t_plan, traj.q[:, 6 + col], "--", color=colour, lw=1)
            ax.plot(t_sim, result.qpos[:, 7 + col], color=colour, lw=1.2, label=LEG_NAMES[leg])
        ax.set_ylabel(f"{joint} angle (rad)")
        ax.legend(fontsize=8, ncol=2)
    for ax in axes.ravel():
        mark(ax)
    verdict = "success" if result.success else f"failure: {result.failure_reason}"
    p = traj.params
    fig.suptitle(
        f"h_obs {p.h_obs_m:.2f} m, d_i {p.d_i_m:.2f} m, psi_i {p.psi_i_rad:+.2f}, "
        f"d_f {p.d_f_m:.2f} m, psi_f {p.psi_f_rad:+.2f}: {verdict} "
        "(dashed: plan; dotted: lift-off, touchdown)"
    )
    atomic_write(out, lambda tmp: fig.savefig(tmp, dpi=110))
    plt.close(fig)
    return out.resolve()
