"""Rasterising a scene box by box over each box's window gives the heights of evaluating
every box everywhere (`Scene.surface_heights_m`), exactly."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from omnijump.geometry import Box, Pose2
from omnijump.terrain.heightmap import grid_for_bounds, rasterize_scene
from omnijump.terrain.scene_file import Bounds, Scene

box = st.builds(
    lambda x, y, sx, sy, h, yaw: Box((x, y, h / 2), (sx, sy, h), yaw),
    st.floats(-1.5, 1.5),
    st.floats(-1.5, 1.5),
    st.floats(0.05, 1.2),
    st.floats(0.05, 1.2),
    st.floats(0.02, 0.6),
    st.floats(-3.2, 3.2),
)


@settings(max_examples=40, deadline=None)
@given(boxes=st.lists(box, max_size=6), res=st.sampled_from([0.02, 0.05, 0.1]))
def test_windows_give_the_heights_of_the_whole_map(boxes: list[Box], res: float) -> None:
    scene = Scene("raster", (), Pose2(-1.9, -1.9, 0.0), Bounds((-2.0, 2.0), (-2.0, 2.0)))
    # Boxes as given (overlaps allowed here: the highest top wins in both).
    object.__setattr__(scene, "boxes", tuple(boxes))
    origin, (ny, nx) = grid_for_bounds(scene.bounds, res)
    xc = origin[0] + (np.arange(nx) + 0.5) * res
    yc = origin[1] + (np.arange(ny) + 0.5) * res
    whole = scene.surface_heights_m(xc[None, :], yc[:, None])
    assert np.array_equal(scene.grid_heights_m(xc, yc), whole)
    assert np.array_equal(rasterize_scene(scene, res).heights_m, whole)
