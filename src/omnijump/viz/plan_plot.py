"""A picture of a plan over the height map: coarse and refined paths, footprints, jumps."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt
import numpy as np

from omnijump.files import atomic_write, check_output_path
from omnijump.plan.coarse import CoarsePath
from omnijump.plan.plan import JumpSegment, Plan, WalkSegment
from omnijump.terrain.surfaces import Terrain
from omnijump.viz.footprint import draw_pose


def plot_plan(
    terrain: Terrain, plan: Plan, out_path: str | Path, coarse: tuple[CoarsePath, ...] = ()
) -> Path:
    out = check_output_path(out_path, "out", suffixes=(".png",))
    hm = terrain.heightmap
    x0, x1, y0, y1 = hm.extent_m
    fig, ax = plt.subplots(
        figsize=(11, max(4.0, min(14.0, 11 * (y1 - y0) / (x1 - x0)))), constrained_layout=True
    )
    im = ax.imshow(
        hm.heights_m, origin="lower", extent=hm.extent_m, cmap="viridis", interpolation="none"
    )
    fig.colorbar(im, ax=ax, label="height (m)", shrink=0.8)
    for k, c in enumerate(coarse):
        p = c.points_world_m
        ax.plot(
            p[:, 0],
            p[:, 1],
            "--",
            color="white",
            lw=1,
            alpha=0.7,
            label="coarse path" if k == len(coarse) - 1 else None,
        )
    first = True
    for seg in plan.segments:
        if isinstance(seg, WalkSegment):
            w = np.array(seg.waypoints)
            ax.plot(w[:, 0], w[:, 1], "-", color="#f28e2b", lw=2.5, label="walk" if first else None)
            first = False
        else:
            assert isinstance(seg, JumpSegment)
            for pose, colour in ((seg.takeoff, "#e15759"), (seg.landing, "#59a14f")):
                draw_pose(ax, pose, colour)
            ax.annotate(
                "",
                xy=seg.landing[:2],
                xytext=seg.takeoff[:2],
                arrowprops={"arrowstyle": "-|>", "color": "white", "lw": 2.5},
            )
            mid = 0.5 * (np.array(seg.takeoff[:2]) + np.array(seg.landing[:2]))
            ax.text(
                mid[0],
                mid[1],
                f"  jump {seg.params.h_obs_m:.2f} m, gamma {seg.gamma_sigma:.2f}",
                color="white",
                fontsize=9,
            )
    ax.plot([plan.start[0]], [plan.start[1]], "o", color="white", ms=8, label="start")
    ax.plot([plan.goal[0]], [plan.goal[1]], "*", color="white", ms=14, label="goal")
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper left", fontsize=9)
    st = plan.stats
    ax.set_title(
        f"{plan.scene}: {plan.jumps} jumps, {plan.path_length_m:.2f} m, planned in "
        f"{st.get('planning_time_s', 0) * 1e3:.0f} ms ({st.get('attempts', 1)} attempts)"
    )
    atomic_write(out, lambda tmp: fig.savefig(tmp, dpi=110))
    plt.close(fig)
    return out
