"""The 3-D viewer (``omnijump view``): each kind of input built into a real viser server (no
browser), the robot following the time slider, a taken port and bad inputs refused."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from tests.test_cli import assert_user_error, run_cli

from omnijump.errors import InvalidInputError
from omnijump.execute.record import RunFileError, RunRecord, planned_com_path
from omnijump.jump import REFERENCE_JUMPS, JumpProblem, JumpTrajectory
from omnijump.plan import Plan, PlanOptions, PlanSettings, plan_scene, terrain_of
from omnijump.plan.plan import plan_from_dict
from omnijump.robot import Robot
from omnijump.terrain import load_scene
from omnijump.view import (
    PortInUseError,
    ViewContent,
    Viewer,
    check_port,
    load_view_input,
    start_viewer,
)
from omnijump.view.content import standing_qpos
from omnijump.view.robot_geoms import robot_meshes

SCENES = Path(__file__).parent.parent / "scenes"
LATERAL = SCENES / "lateral-jump.yaml"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="module")
def lateral_plan() -> Plan:
    scene = load_scene(LATERAL)
    settings = PlanSettings(time_limit_s=120.0, coarse_iterations=20_000)
    result = plan_scene(scene, PlanOptions(settings))
    assert result.plan is not None and result.plan.jumps == 1
    return result.plan


@pytest.fixture(scope="module")
def jump_file(tmp_path_factory: pytest.TempPathFactory, robot: Robot) -> Path:
    traj = JumpProblem(robot).solve(REFERENCE_JUMPS["rotational"])
    assert traj.optimal
    return traj.save(tmp_path_factory.mktemp("jump") / "rotational.npz")


def walked_record(robot: Robot, plan: Plan, nominal: JumpTrajectory) -> RunRecord:
    """A run record whose states stand the robot along the plan's walk waypoints (what a
    viewer reads from a run, without the seconds of simulating one)."""
    scene = load_scene(LATERAL)
    poses = [w for seg in plan.segments for w in getattr(seg, "waypoints", ())]
    qpos = np.array([standing_qpos(robot, p, scene.surface_height_m(p[0], p[1])) for p in poses])
    t = np.linspace(0.0, 0.1 * (len(poses) - 1), len(poses))
    return RunRecord(
        plan=plan, scene=scene, t_s=t, qpos=qpos, jump_windows_s=((t[2], t[3]),),
        planned_com_world_m=planned_com_path(robot, plan, lambda _p: nominal),
        success=True, failure_reason=None,
    )  # fmt: skip


@pytest.fixture()
def viewers() -> Iterator[list[Viewer]]:
    """Viewers started by a test, all closed after it."""
    started: list[Viewer] = []
    yield started
    for v in started:
        v.close()


def serve(robot: Robot, content: ViewContent, viewers: list[Viewer]) -> Viewer:
    viewer = start_viewer(robot, content, free_port())
    viewers.append(viewer)
    return viewer


def names(viewer: Viewer, prefix: str) -> list[str]:
    return sorted(n for n in viewer.scene.nodes if n.startswith(prefix))


def test_a_scene_shows_its_boxes_segmented_surfaces_and_the_standing_robot(
    robot: Robot, viewers: list[Viewer]
) -> None:
    content = load_view_input(robot, LATERAL)
    viewer = serve(robot, content, viewers)
    scene, terrain = load_scene(LATERAL), terrain_of(load_scene(LATERAL))
    assert len(names(viewer, "/terrain/boxes/")) == len(scene.boxes) > 0
    assert names(viewer, "/terrain/surfaces/") == sorted(
        f"/terrain/surfaces/{s.id}" for s in terrain.surfaces
    )
    assert len(names(viewer, "/robot/")) == len(robot_meshes(robot)) >= 17
    assert not names(viewer, "/plan/") and not names(viewer, "/com/")
    # The nodes are in the server's scene, not only in our table.
    server_nodes = viewer.server.scene._handle_from_node_name
    assert set(viewer.scene.nodes) <= set(server_nodes)
    # The robot stands at the scene's start.
    trunk = viewer.scene.nodes["/robot/geom0"].position
    assert np.allclose(trunk[:2], (scene.start.x_m, scene.start.y_m), atol=0.05)
    assert viewer.url == f"http://localhost:{viewer.server.get_port()}"


def test_a_plan_shows_walks_jumps_and_footprints(
    tmp_path: Path, robot: Robot, lateral_plan: Plan, viewers: list[Viewer]
) -> None:
    plan_file = lateral_plan.save(tmp_path / "plan.json")
    viewer = serve(robot, load_view_input(robot, plan_file, scene_path=LATERAL), viewers)
    walks = [s for s in lateral_plan.segments if hasattr(s, "waypoints")]
    assert len(names(viewer, "/plan/walk/")) == len(walks)
    assert len(names(viewer, "/plan/jump/")) == lateral_plan.jumps == 1
    assert {"/plan/takeoff/0", "/plan/takeoff/0/feet", "/plan/landing/1"} <= set(
        names(viewer, "/plan/")
    )
    assert names(viewer, "/terrain/surfaces/")
    # Without a scene: the plan alone, said so.
    alone = load_view_input(robot, plan_file)
    assert alone.terrain is None and alone.notes
    viewer = serve(robot, alone, viewers)
    assert names(viewer, "/plan/jump/") and not names(viewer, "/terrain/")


def test_a_jump_trajectory_animates_the_robot_along_its_states(
    robot: Robot, jump_file: Path, viewers: list[Viewer]
) -> None:
    content = load_view_input(robot, jump_file)
    traj = JumpTrajectory.load(jump_file)
    assert content.motion.qpos.shape == traj.qpos.shape
    viewer = serve(robot, content, viewers)
    assert {"/plan/takeoff/0", "/plan/landing/1", "/com/planned"} <= set(viewer.scene.nodes)
    assert "/com/realised" not in viewer.scene.nodes  # an optimised jump: nothing realised
    trunk = viewer.scene.nodes["/robot/geom0"]
    viewer.scene.show_time(0.0)
    start = np.array(trunk.position)
    last = viewer.scene.show_time(content.motion.duration_s)
    assert last == traj.qpos.shape[0] - 1
    # The trunk moved across the edge and up onto the 22 cm box.
    assert trunk.position[0] - start[0] > 0.3 and trunk.position[2] - start[2] > 0.15


def test_a_run_file_and_folder_show_planned_and_realised_com_and_a_time_slider(
    tmp_path: Path, robot: Robot, lateral_plan: Plan, jump_file: Path, viewers: list[Viewer]
) -> None:
    record = walked_record(robot, lateral_plan, JumpTrajectory.load(jump_file))
    run_file = record.save(tmp_path / "out" / "run.npz")
    again = RunRecord.load(run_file)
    # The plan as its own file holds it (rounded as plan.json is).
    as_file = plan_from_dict(lateral_plan.to_dict()).to_dict()
    assert again.plan.to_dict() == as_file and again.scene == record.scene
    assert np.array_equal(again.qpos, record.qpos) and again.jump_windows_s == record.jump_windows_s
    for source in (run_file, run_file.parent):  # the file, and the folder a demo writes
        content = load_view_input(robot, source)
        assert content.realised and content.title.endswith("(reached the goal)")
    viewer = serve(robot, content, viewers)
    assert {"/com/planned", "/com/realised"} <= set(viewer.scene.nodes)
    assert len(names(viewer, "/plan/jump/")) == 1
    slider = viewer.scene._controls["time"]
    assert slider.max == pytest.approx(content.motion.duration_s)
    trunk = viewer.scene.nodes["/robot/geom0"]
    before = np.array(trunk.position)
    slider.value = content.motion.duration_s  # what a user's drag does: the callback runs
    deadline = time.monotonic() + 5.0
    while np.allclose(trunk.position, before) and time.monotonic() < deadline:
        time.sleep(0.05)
    end = record.qpos[-1][:2]
    assert np.allclose(trunk.position[:2], end, atol=0.1)
    # Play advances the slider by itself.
    viewer.scene._controls["play"].value = True
    slider.value = 0.0
    time.sleep(0.5)
    assert slider.value > 0.0


def test_bad_inputs_are_refused_with_what_was_expected(
    tmp_path: Path, robot: Robot, jump_file: Path
) -> None:
    with pytest.raises(InvalidInputError, match="an existing file or folder"):
        load_view_input(robot, tmp_path / "nothing.yaml")
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(InvalidInputError, match=r"a scene \(\.yaml\), a plan"):
        load_view_input(robot, tmp_path / "notes.txt")
    with pytest.raises(InvalidInputError, match="output folder"):
        load_view_input(robot, tmp_path)  # a folder with nothing to show
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(InvalidInputError, match=r"readable \.npz"):
        load_view_input(robot, tmp_path / "bad.npz")
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(InvalidInputError, match=r"other\.npz"):
        load_view_input(robot, tmp_path / "other.npz")
    broken = dict(np.load(jump_file))
    broken["meta"] = np.array(json.dumps({"format": "omnijump_run", "version": 1}))
    np.savez(tmp_path / "run.npz", **broken)
    with pytest.raises(RunFileError, match=r"run\.npz"):
        load_view_input(robot, tmp_path / "run.npz")


def test_a_port_in_use_is_refused_clearly() -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = int(taken.getsockname()[1])
        with pytest.raises(PortInUseError, match=rf"{port} on 127\.0\.0\.1 is in use"):
            check_port(port)
        result = run_cli("view", str(LATERAL), "--port", str(port))
    assert_user_error(result, "--port", "in use")
    assert len(result.stderr.strip().splitlines()) == 1
    for bad in (0, 70000):
        with pytest.raises(InvalidInputError, match=r"1\.\.65535"):
            check_port(bad)


def test_view_cli_prints_its_address_serves_the_page_and_stops_on_ctrl_c() -> None:
    port = free_port()
    # faulthandler: a child that does not stop dumps its threads' stacks on SIGABRT below.
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "PYTHONFAULTHANDLER": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "omnijump", "view", str(LATERAL), "--port", str(port)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip
    try:
        assert proc.stdout is not None
        lines = []
        for line in proc.stdout:  # the address comes once the scene is drawn
            lines.append(line)
            if "open http" in line:
                break
        assert f"open http://localhost:{port}" in "".join(lines), lines
        with urllib.request.urlopen(f"http://localhost:{port}/", timeout=10) as page:
            assert page.status == 200 and b"<html" in page.read(2000).lower()
        proc.send_signal(signal.SIGINT)
        try:
            out, err = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            # Where it hangs, say where. (It did in full runs: the viewer inherited an
            # ignored SIGINT; omnijump.cli.view._let_ctrl_c_stop_it.)
            proc.send_signal(signal.SIGABRT)
            out, err = proc.communicate(timeout=20)
            pytest.fail(f"the viewer did not stop on Ctrl-C within 60 s; its stacks:\n{err}")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert "viewer stopped" in out and "Traceback" not in err
    check_port(port)  # free again
