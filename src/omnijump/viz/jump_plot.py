"""Plot of one optimised jump: CoM path over the step, feet, forces, torques, joints."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: files only
import matplotlib.pyplot as plt
import numpy as np

from omnijump.errors import InvalidInputError
from omnijump.files import atomic_write, check_output_path
from omnijump.jump.trajectory import JumpTrajectory
from omnijump.robot import JOINT_NAMES, LEG_NAMES


def plot_jump(traj: JumpTrajectory, out_path: str | Path) -> Path:
    """Write a six-panel figure of ``traj`` to a PNG file."""
    out = check_output_path(out_path, "plot", suffixes=(".png",))
    if traj.n_knots == 0:
        raise InvalidInputError("trajectory", traj.status, "a solved trajectory to plot")
    t = traj.t_s
    lift_off = t[traj.liftoff_index]
    fig, ax = plt.subplots(2, 3, figsize=(15, 8), constrained_layout=True)
    p = traj.params

    a = ax[0, 0]
    xs = np.linspace(min(traj.foot_pos_m[..., 0].min(), -p.d_i_m) - 0.2, p.d_f_m + 0.3, 300)
    a.fill_between(xs, traj.terrain.height_m(xs, 0.0), -0.02, color="0.8", label="sigmoid terrain")
    a.plot([xs[0], 0, 0, xs[-1]], [0, 0, p.h_obs_m, p.h_obs_m], "k-", lw=1, label="step")
    a.plot(traj.com_pos_m[:, 0], traj.com_pos_m[:, 2], "o-", ms=3, label="CoM")
    for j, leg in enumerate(LEG_NAMES):
        a.plot(traj.foot_pos_m[:, j, 0], traj.foot_pos_m[:, j, 2], ".--", ms=2, lw=0.8, label=leg)
    a.set(xlabel="x (m)", ylabel="z (m)", title="side view (jump frame)", aspect="equal")
    a.legend(fontsize=7)

    a = ax[0, 1]
    for i, lab in enumerate("xyz"):
        a.plot(t, traj.com_pos_m[:, i], label=f"CoM {lab}")
    a.plot(t, traj.q[:, 5], label="yaw (rad)")
    a.plot(t, traj.q[:, 3], ":", label="roll")
    a.plot(t, traj.q[:, 4], ":", label="pitch")
    a.set(xlabel="t (s)", title="CoM (m) and orientation (rad)")
    a.legend(fontsize=7)

    a = ax[0, 2]
    for i, lab in enumerate("xyz"):
        a.plot(t, traj.ang_mom[:, i], label=f"h {lab}")
    a.set(xlabel="t (s)", ylabel="kg m^2/s", title="centroidal angular momentum")
    a.legend(fontsize=7)

    a = ax[1, 0]
    for j, leg in enumerate(LEG_NAMES):
        a.plot(t, traj.grf_n[:, j, 2], label=f"{leg} f_z")
        a.plot(t, np.hypot(traj.grf_n[:, j, 0], traj.grf_n[:, j, 1]), ":", label=f"{leg} |f_t|")
    a.set(xlabel="t (s)", ylabel="N", title="ground reaction forces")
    a.legend(fontsize=7, ncol=2)

    a = ax[1, 1]
    for i, name in enumerate(JOINT_NAMES):
        a.plot(t, traj.joint_torque_nm[:, i], lw=0.9, label=name if i < 3 else None)
    a.set(xlabel="t (s)", ylabel="N m", title="joint torques (-J^T f, take-off and landing)")
    a.legend(fontsize=7)

    a = ax[1, 2]
    for i, name in enumerate(JOINT_NAMES):
        a.plot(t, traj.q[:, 6 + i], lw=0.9, label=name if i < 3 else None)
    a.set(xlabel="t (s)", ylabel="rad", title="joint angles")
    a.legend(fontsize=7)

    touchdown = t[traj.touchdown_index]
    for a in ax.ravel()[1:]:
        a.axvline(lift_off, color="0.5", lw=0.8, ls="--")
        if traj.has_landing:
            a.axvline(touchdown, color="0.5", lw=0.8, ls=":")
    fig.suptitle(
        f"jump h={p.h_obs_m:.2f} d_i={p.d_i_m:.2f} psi_i={p.psi_i_rad:+.2f} d_f={p.d_f_m:.2f} "
        f"psi_f={p.psi_f_rad:+.2f}: {traj.status}, {traj.info.solve_time_s:.3f} s, "
        f"flight {traj.flight_time_s:.3f} s"
    )
    atomic_write(out, lambda tmp: fig.savefig(tmp, dpi=90))
    plt.close(fig)
    return out.resolve()
