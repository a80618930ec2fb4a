"""The shared basics: the jump frame's maps, angles, boxes and atomic writes."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from omnijump.errors import InvalidInputError
from omnijump.files import atomic_write, atomic_write_text
from omnijump.geometry import Box, JumpFrame, rotate_xy, wrap_angle_rad

coord = st.floats(-50.0, 50.0)
angle = st.floats(-10.0, 10.0)


@given(coord, coord, angle, coord, coord)
def test_frame_maps_are_inverse(ox: float, oy: float, yaw: float, x: float, y: float) -> None:
    frame = JumpFrame((ox, oy), yaw, 0.0, 0.2)
    back = frame.to_world_xy(frame.from_world_xy(np.array([[x, y]])))
    assert back[0] == pytest.approx([x, y], abs=1e-9)


@given(coord, coord, angle, st.floats(0.05, 1.0), angle, st.floats(0.05, 1.0), angle)
def test_the_parameters_are_coordinates_in_the_frame(
    ox: float, oy: float, yaw: float, d_i: float, psi_i: float, d_f: float, psi_f: float
) -> None:
    frame = JumpFrame((ox, oy), yaw, 0.1, 0.3)
    takeoff = frame.takeoff_pose(d_i, psi_i)
    landing = frame.landing_pose(d_f, psi_f)
    rows = frame.poses_world(np.array([[d_i, psi_i, d_f, psi_f]]))
    assert rows[0][0] == pytest.approx(takeoff, abs=1e-12)
    assert rows[1][0] == pytest.approx(landing, abs=1e-12)
    # Back into the frame: before the edge by d_i, on the normal, turned psi_i from it.
    u, v, psi = frame.from_world_pose(*takeoff)
    assert (u, v) == pytest.approx((-d_i, 0.0), abs=1e-9)
    assert wrap_angle_rad(psi - psi_i) == pytest.approx(0.0, abs=1e-9)
    assert math.dist(takeoff[:2], landing[:2]) == pytest.approx(d_i + d_f, abs=1e-9)
    assert frame.h_obs_m == pytest.approx(0.2)


def test_through_moves_the_origin_along_the_edge_only() -> None:
    frame = JumpFrame.on_edge((0.0, 1.0), (2.0, 1.0), 0.5, 0.0, 0.2)
    # The right-hand normal of +x is -y: the landing side lies below the edge line y = 1.
    assert frame.normal_world == pytest.approx((0.0, -1.0))
    moved = frame.through(0.3, 1.4)
    assert moved.origin_world_m == pytest.approx((0.3, 1.0))
    assert (moved.yaw_rad, moved.takeoff_height_m, moved.landing_height_m) == (
        frame.yaw_rad,
        0.0,
        0.2,
    )
    with pytest.raises(InvalidInputError, match="at"):
        JumpFrame.on_edge((0.0, 0.0), (1.0, 0.0), 1.5, 0.0, 0.2)
    with pytest.raises(InvalidInputError, match="edge"):
        JumpFrame.on_edge((0.0, 0.0), (0.0, 0.0), 0.5, 0.0, 0.2)
    with pytest.raises(InvalidInputError, match="frame"):
        JumpFrame((math.nan, 0.0), 0.0, 0.0, 0.2)


@given(angle, angle)
def test_angles(a: float, b: float) -> None:
    w = wrap_angle_rad(a)
    assert -math.pi <= w < math.pi
    assert math.cos(w) == pytest.approx(math.cos(a), abs=1e-9)
    v = rotate_xy(np.array([[1.0, 0.0]]), b)[0]
    assert v == pytest.approx([math.cos(b), math.sin(b)], abs=1e-12)


def test_box_checks_its_numbers() -> None:
    assert Box((0.0, 0.0, 0.1), (1.0, 1.0, 0.2)).top_m == pytest.approx(0.2)
    with pytest.raises(InvalidInputError, match=r"box\.size_m"):
        Box((0.0, 0.0, 0.1), (1.0, 0.0, 0.2))
    with pytest.raises(InvalidInputError, match=r"box\.center_m"):
        Box((0.0, math.inf, 0.1), (1.0, 1.0, 0.2))


def test_a_failed_write_leaves_the_old_file_and_no_debris(tmp_path: Path) -> None:
    out = atomic_write_text(tmp_path / "sub" / "plan.json", "old\n")
    assert out.read_text() == "old\n"

    def fail(tmp: Path) -> None:
        tmp.write_text("half")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        atomic_write(out, fail)
    assert out.read_text() == "old\n"
    assert sorted(p.name for p in out.parent.iterdir()) == ["plan.json"]
