"""A picture of a segmented terrain: the height map, surfaces, edges, obstacles, start, goal."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: files only
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Polygon as PolygonPatch

from omnijump.files import atomic_write, check_output_path
from omnijump.terrain.scene_file import Scene
from omnijump.terrain.surfaces import Terrain


def plot_terrain(
    terrain: Terrain, out_path: str | Path, scene: Scene | None = None, title: str = ""
) -> Path:
    """Write a top view: heights in colour, surfaces outlined with id and height, edges
    coloured by kind (green jumpable, red a wall or too tall) with their height difference,
    obstacles hatched, the scene's start and goal when given."""
    out = check_output_path(out_path, "out", suffixes=(".png",))
    hm = terrain.heightmap
    x0, x1, y0, y1 = hm.extent_m
    width = 11.0
    height = max(4.0, min(14.0, width * (y1 - y0) / max(x1 - x0, 1e-9)))
    fig, ax = plt.subplots(figsize=(width, height), constrained_layout=True)
    try:
        im = ax.imshow(
            hm.heights_m, origin="lower", extent=hm.extent_m, cmap="viridis", interpolation="none"
        )
        fig.colorbar(im, ax=ax, label="height (m)", shrink=0.8)
        if hm.observed is not None and not hm.observed.all():
            # Unobserved (filled) cells shaded light.
            ax.contourf(
                hm.cell_centers_x_m(),
                hm.cell_centers_y_m(),
                (~hm.observed).astype(float),
                levels=[0.5, 1.5],
                colors="white",
                alpha=0.35,
            )
        for o in terrain.obstacles:
            ax.add_patch(
                PolygonPatch(
                    np.asarray(o.polygon_world_m.exterior.coords),
                    closed=True,
                    facecolor="none",
                    edgecolor="black",
                    hatch="///",
                    lw=1.0,
                )
            )
            c = o.polygon_world_m.representative_point()
            ax.text(c.x, c.y, f"obstacle\n{o.top_height_m:.2f} m", ha="center", fontsize=7)
        for s in terrain.surfaces:
            poly = s.polygon_world_m
            for ring in [poly.exterior, *poly.interiors]:
                xy = np.asarray(ring.coords)
                ax.plot(xy[:, 0], xy[:, 1], color="white", lw=1.0)
            c = poly.representative_point()
            ax.text(
                c.x,
                c.y,
                f"S{s.id}\n{s.height_m:.3f} m",
                ha="center",
                va="center",
                fontsize=8,
                bbox={"facecolor": "white", "alpha": 0.7, "lw": 0},
            )
        for e in terrain.edges:
            if e.height_diff_m <= 0 and e.to_surface is not None:
                continue  # each step drawn once, from its lower side
            (ax0, ay0), (ax1, ay1) = e.start_world_m, e.end_world_m
            color = "lime" if e.jumpable else "red"
            ax.plot([ax0, ax1], [ay0, ay1], color=color, lw=2.5)
            mx, my = e.midpoint_world_m
            nx, ny = e.normal_world
            ax.annotate(
                f"{e.height_diff_m:+.2f}",
                xy=(mx + 0.12 * nx, my + 0.12 * ny),
                xytext=(mx - 0.05 * nx, my - 0.05 * ny),
                arrowprops={"arrowstyle": "->", "color": color},
                fontsize=7,
                color="black",
            )
        if scene is not None:
            for name, pose, marker in (("start", scene.start, "o"), ("goal", scene.goal, "*")):
                if pose is not None:
                    ax.plot(pose.x_m, pose.y_m, marker, color="orange", ms=12, mec="black")
                    ax.annotate(
                        "",
                        xy=(
                            pose.x_m + 0.25 * np.cos(pose.yaw_rad),
                            pose.y_m + 0.25 * np.sin(pose.yaw_rad),
                        ),
                        xytext=(pose.x_m, pose.y_m),
                        arrowprops={"arrowstyle": "->", "color": "orange"},
                    )
                    ax.text(pose.x_m, pose.y_m - 0.15, name, ha="center", fontsize=8)
        ax.set(xlabel="x (m)", ylabel="y (m)", aspect="equal", xlim=(x0, x1), ylim=(y0, y1))
        ax.set_title(
            title
            or f"{len(terrain.surfaces)} surfaces, {len(terrain.edges)} edges, "
            f"{len(terrain.obstacles)} obstacles ({hm.resolution_m * 100:g} cm cells)"
        )
        atomic_write(out, lambda tmp: fig.savefig(tmp, dpi=110))
    finally:
        plt.close(fig)
    return out
