"""The paper's Fig. 5 for any jump: slices of J_P, J_T and J_FA through the chosen jump.

Three slices through the selected point (each pair of free parameters, the other two held),
with J_P (the classifier) in orange, J_T (the terrain) in red, their intersection J_FA in
blue, the selected jump in green and the circle of radius gamma around it. Axes are drawn
so that one sigma of process noise has the same length along both, which makes the circle a
circle. A fourth panel shows the crossing from above: the height map, the edge, and the
grown footprints at take-off and landing.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.patches import Ellipse, Patch

from omnijump.files import atomic_write, check_output_path
from omnijump.geometry import FloatArray
from omnijump.robust.select import JumpSelection
from omnijump.robust.terrain_set import TERRAIN_TERMS
from omnijump.terrain.surfaces import Terrain
from omnijump.viz.footprint import draw_pose

_SLICES = ((0, 1), (2, 3), (1, 3))
_NAMES = ("d_i (m)", "psi_i (deg)", "d_f (m)", "psi_f (deg)")
_COLOURS = {"J_P": "#f28e2b", "J_T": "#e15759", "J_FA": "#4e79a7"}


def _to_plot(k: int, v: FloatArray) -> FloatArray:
    return np.degrees(v) if k in (1, 3) else v


def plot_selection(
    selection: JumpSelection,
    terrain: Terrain,
    out_path: str | Path,
    centre: FloatArray | None = None,
    resolution: int = 161,
) -> Path:
    """Draw the slices through the selected jump (or ``centre`` when there is none)."""
    out = check_output_path(out_path, "out", suffixes=(".png",))
    fa = selection.feasible_set
    fig, axes = plt.subplots(2, 2, figsize=(12, 10), constrained_layout=True)
    if selection.params is not None:
        p = selection.params
        c = np.array([p.d_i_m, p.psi_i_rad, p.d_f_m, p.psi_f_rad])
    elif centre is not None:
        c = np.asarray(centre, dtype=float)
    elif fa is not None:
        c = 0.5 * (fa.box_lo + fa.box_hi)
    else:
        c = None
    gamma = selection.gamma_sigma if selection.params is not None else 0.0
    for ax, (kx, ky) in zip(axes.ravel()[:3], _SLICES, strict=True):
        if fa is None or c is None:
            ax.text(0.5, 0.5, selection.reason, ha="center", va="center", wrap=True)
            ax.set_axis_off()
            continue
        xs = np.linspace(fa.box_lo[kx], fa.box_hi[kx], resolution)
        ys = np.linspace(fa.box_lo[ky], fa.box_hi[ky], resolution)
        gx, gy = np.meshgrid(xs, ys)
        pts = np.tile(c, (gx.size, 1))
        pts[:, kx] = gx.ravel()
        pts[:, ky] = gy.ravel()
        parts = fa.parts(pts)
        jp = np.minimum(parts["box"], parts.get("physical", parts["box"]))
        terrain_parts = [parts[k] for k in TERRAIN_TERMS if k in parts]
        jt = np.minimum.reduce([parts["box"], *terrain_parts])
        jfa = np.minimum(jp, jt)
        px, py = _to_plot(kx, xs), _to_plot(ky, ys)
        for name, field, alpha in (("J_P", jp, 0.35), ("J_T", jt, 0.35), ("J_FA", jfa, 0.75)):
            f = field.reshape(gx.shape)
            if (f >= 0).any():
                ax.contourf(px, py, f, levels=[0, np.inf], colors=[_COLOURS[name]], alpha=alpha)
                ax.contour(px, py, f, levels=[0], colors=[_COLOURS[name]], linewidths=1.0)
        if selection.params is not None:
            sx = fa.sigmas[kx] * (180 / math.pi if kx in (1, 3) else 1.0)
            sy = fa.sigmas[ky] * (180 / math.pi if ky in (1, 3) else 1.0)
            cx, cy = float(_to_plot(kx, c[kx])), float(_to_plot(ky, c[ky]))
            ax.plot([cx], [cy], "o", color="#59a14f", ms=7, zorder=5)
            if gamma > 0:
                ax.add_patch(
                    Ellipse(
                        (cx, cy),
                        2 * gamma * sx,
                        2 * gamma * sy,
                        fill=False,
                        ec="#59a14f",
                        lw=2,
                        zorder=5,
                    )
                )
            ax.set_aspect(sx / sy)  # one sigma is as long along both axes
        ax.set_xlabel(_NAMES[kx])
        ax.set_ylabel(_NAMES[ky])
        held = [
            f"{_NAMES[k].split()[0]} = {_to_plot(k, c[k]):.3g}"
            for k in range(4)
            if k not in (kx, ky)
        ]
        ax.set_title(", ".join(held), fontsize=10)
    handles = [Patch(color=_COLOURS[k], alpha=0.6, label=k) for k in ("J_P", "J_T", "J_FA")]
    handles.append(Patch(color="#59a14f", label=f"{selection.method}: gamma {gamma:.2f} sigma"))
    fig.legend(handles=handles, loc="outside lower center", ncol=4, fontsize=10)
    _top_view(axes[1, 1], selection, terrain)
    cr = selection.crossing
    fig.suptitle(
        f"edge {cr.edge_index} at ({cr.point_world_m[0]:.2f}, {cr.point_world_m[1]:.2f}), "
        f"h_obs {cr.h_obs_m:.3f} m: {selection.reason}"
    )
    atomic_write(out, lambda tmp: fig.savefig(tmp, dpi=110))
    plt.close(fig)
    return out


def _top_view(ax: Axes, selection: JumpSelection, terrain: Terrain) -> None:
    hm = terrain.heightmap
    cr = selection.crossing
    cx, cy = cr.point_world_m
    im = ax.imshow(
        hm.heights_m, origin="lower", extent=hm.extent_m, cmap="viridis", interpolation="nearest"
    )
    plt.colorbar(im, ax=ax, label="height (m)", shrink=0.8)
    e = cr.edge
    ax.plot(
        [e.start_world_m[0], e.end_world_m[0]],
        [e.start_world_m[1], e.end_world_m[1]],
        "-",
        color="white",
        lw=2,
    )
    ax.plot([cx], [cy], "x", color="white", ms=8)
    poses = selection.poses_world()
    margin = (
        selection.feasible_set.terrain.margin_m
        if selection.feasible_set and selection.feasible_set.terrain
        else 0.0
    )
    if poses is not None:
        for pose, colour, label in (
            (poses[0], "#f28e2b", "take-off"),
            (poses[1], "#59a14f", "landing"),
        ):
            draw_pose(ax, pose, colour, margin, label)
        ax.legend(loc="upper right", fontsize=9)
    r = 1.0
    ax.set_xlim(cx - r, cx + r)
    ax.set_ylim(cy - r, cy + r)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("crossing from above (footprints grown by the margin)", fontsize=10)
