"""Executing plans: the jump frame, noise draws, a jump and a whole plan in one MuJoCo world,
``omnijump execute`` and ``omnijump bench robustness``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
from tests.test_cli import assert_user_error, run_cli

from omnijump.bench.robustness import wilson_interval
from omnijump.errors import InvalidInputError
from omnijump.execute import PlanExecutor
from omnijump.execute.executor import JumpReport
from omnijump.execute.jump_control import Landing
from omnijump.execute.record import RunRecord
from omnijump.geometry import Box, JumpFrame, Pose2
from omnijump.jump import JumpParams
from omnijump.plan import JumpSegment, Plan, PlanOptions, PlanSettings, plan_scene
from omnijump.robot import Robot
from omnijump.sim import Perturbation, draw_perturbation
from omnijump.sim.frames import displace_states, states_from_world, states_to_world
from omnijump.terrain import load_scene
from omnijump.terrain.scene_file import Bounds, Scene
from omnijump.walk.tracker import place_standing

SCENES = Path(__file__).parent.parent / "scenes"


@pytest.fixture(scope="module")
def lateral_plan() -> Plan:
    scene = load_scene(SCENES / "lateral-jump.yaml")
    assert scene.goal is not None
    # The goal's point without its yaw, as this plan has always been made.
    # Bounded by work, not by the clock (the time limit is a backstop only).
    settings = PlanSettings(time_limit_s=120.0, coarse_iterations=20_000)
    result = plan_scene(scene, PlanOptions(settings, goal_xy=(scene.goal.x_m, scene.goal.y_m)))
    assert result.plan is not None and result.plan.jumps == 1
    return result.plan


def test_jump_frame_maps_states_both_ways() -> None:
    frame = JumpFrame((1.2, -0.4), 0.7, 0.2, 0.4)
    rng = np.random.default_rng(0)
    qpos = rng.normal(size=(3, 19))
    qpos[:, 3:7] /= np.linalg.norm(qpos[:, 3:7], axis=1, keepdims=True)
    qvel = rng.normal(size=(3, 18))
    world_q, world_v = states_to_world(frame, qpos, qvel)
    assert np.allclose(world_q[:, 7:], qpos[:, 7:]) and np.allclose(world_v[:, 3:], qvel[:, 3:])
    assert np.allclose(world_q[:, 2], qpos[:, 2] + 0.2)
    assert np.allclose(world_q[:, :2], frame.to_world_xy(qpos[:, :2]))
    # Rotating a horizontal vector by the frame's yaw keeps its length and turns it by 0.7.
    assert np.allclose(np.linalg.norm(world_v[:, :2], axis=1), np.linalg.norm(qvel[:, :2], axis=1))
    for i in range(3):
        back_q, back_v = states_from_world(frame, world_q[i], world_v[i])
        assert np.allclose(back_v, qvel[i])
        assert np.allclose(back_q[:3], qpos[i, :3])
        # The same orientation (a quaternion and its negative are one rotation).
        assert abs(abs(float(back_q[3:7] @ qpos[i, 3:7])) - 1.0) < 1e-9
    # A displacement turns about the pivot: the pivot itself only shifts.
    pivot = (float(qpos[0, 0]), float(qpos[0, 1]))
    moved, _ = displace_states(qpos, qvel, pivot, (0.1, -0.2, 0.5))
    assert np.allclose(moved[0, :2], np.add(pivot, (0.1, -0.2)))


def test_jump_frame_puts_the_canonical_take_off_on_the_plans_take_off(lateral_plan: Plan) -> None:
    seg = next(s for s in lateral_plan.segments if isinstance(s, JumpSegment))
    frame, p = seg.frame, seg.params
    assert np.allclose(frame.to_world_xy(np.array([-p.d_i_m, 0.0]))[0], seg.takeoff[:2])
    assert np.allclose(frame.to_world_xy(np.array([p.d_f_m, 0.0]))[0], seg.landing[:2])
    # Slid through the take-off, the frame keeps its origin and gives back d_i and psi_i.
    here = frame.through(seg.takeoff[0], seg.takeoff[1])
    assert np.allclose(here.origin_world_m, frame.origin_world_m)
    x_m, y_m, psi = here.from_world_pose(*seg.takeoff)
    assert (x_m, y_m, psi) == pytest.approx((-p.d_i_m, 0.0, p.psi_i_rad), abs=1e-9)


def test_noise_draws_are_seeded_clipped_and_checked() -> None:
    run = Perturbation(pos_x_m=0.03, pos_y_m=0.03, yaw_rad=0.087, seed=4)
    a = draw_perturbation(run, 50, velocity=False)
    assert a == draw_perturbation(run, 50, velocity=False)
    assert a.vel_mps == ()
    offsets = np.array([a.takeoff_offset(k) for k in range(50)])
    assert offsets.shape == (50, 3)
    assert np.all(np.abs(offsets[:, :2]) <= 0.09 + 1e-12)
    assert np.all(np.abs(offsets[:, 2]) <= 3 * 0.087 + 1e-12)
    assert offsets[:, 0].std() == pytest.approx(0.03, rel=0.4)
    quiet = draw_perturbation(Perturbation(), 2, velocity=False)
    assert [quiet.takeoff_offset(k) for k in range(2)] == [(0.0, 0.0, 0.0), (0.0, 0.0, 0.0)]
    with pytest.raises(InvalidInputError, match=r"perturbation\.pos_x_m"):
        Perturbation(pos_x_m=-0.01)
    with pytest.raises(InvalidInputError, match=r"perturbation\.yaw_rad"):
        Perturbation(yaw_rad=math.nan)
    with pytest.raises(InvalidInputError, match=r"perturbation\.vel_mps"):
        draw_perturbation(Perturbation(vel_mps=0.1), 2, velocity=False)


def test_wilson_interval() -> None:
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-3)
    lo, hi = wilson_interval(10, 10)
    assert lo == pytest.approx(0.7225, abs=1e-3) and hi == 1.0
    lo, hi = wilson_interval(95, 100)
    assert lo < 0.95 < hi and hi - lo < 0.12


def _lateral_jump(robot: Robot, plan: Plan) -> tuple[Scene, PlanExecutor, JumpSegment]:
    """The lateral-jump scene, an executor on it and the plan's jump."""
    scene = load_scene(SCENES / "lateral-jump.yaml")
    seg = next(s for s in plan.segments if isinstance(s, JumpSegment))
    return scene, PlanExecutor(robot, scene), seg


def test_a_jump_from_its_take_off_lands_and_one_too_near_the_edge_steps_back_first(
    robot: Robot, lateral_plan: Plan
) -> None:
    scene, executor, seg = _lateral_jump(robot, lateral_plan)
    report = executor.execute_jump(seg, (0.0, 0.0, 0.0))
    assert report.ok, report.failure_reason
    assert report.status == "optimal" and report.warm_started
    assert report.realised is not None and report.landing is not None
    assert report.realised["d_i_m"] == pytest.approx(seg.params.d_i_m, abs=0.01)
    # Landed on the platform (top 0.20 m), past the edge, and came to rest where the plan
    # did: within the p95 targets (8 cm, 0.15 rad), which the judgement enforces.
    assert report.landing.com_world_m[2] > 0.2 + 0.2 and report.realised["d_f_m"] > 0.05
    assert report.landing.rest_position_error_m <= 0.08
    assert report.landing.rest_yaw_error_rad <= 0.15
    assert report.realised["d_f_m"] == pytest.approx(seg.params.d_f_m, abs=0.08)
    # Standing 10 cm nearer the edge puts the feet within the optimisation's 3 cm margin: the
    # robot steps back onto the planned take-off and jumps from there...
    shift = 0.1 * np.array(seg.frame.normal_world)
    offset = (float(shift[0]), float(shift[1]), 0.0)
    near = executor.execute_jump(seg, offset)
    assert near.stepped_back and near.ok, near.failure_reason
    assert near.reoptimised is not None
    assert near.reoptimised.d_i_m == pytest.approx(seg.params.d_i_m, abs=0.03)
    assert near.to_dict()["reoptimisation"]["stepped_back"] is True
    # ... or, told not to step back, does not jump.
    strict = PlanExecutor(robot, scene, problem=executor.problem, step_back=False)
    refused = strict.execute_jump(seg, offset)
    assert not refused.ok and refused.landing is None and not refused.stepped_back
    assert "does not jump" in (refused.failure_reason or "")


def test_a_robot_standing_past_the_edge_poses_no_jump_and_does_not_raise(
    robot: Robot, lateral_plan: Plan
) -> None:
    # A take-off drawn (or pushed) past the edge: no d_i > 0 describes it, and a large
    # noise in `bench robustness` once ended the whole run with a JumpParams error.
    scene, executor, seg = _lateral_jump(robot, lateral_plan)
    model, data = executor._world(1.0)
    x, y, yaw = seg.takeoff
    past = np.array([x, y]) + (seg.params.d_i_m + 0.05) * np.array(seg.frame.normal_world)
    top = scene.surface_height_m(float(past[0]), float(past[1]))
    assert top > scene.surface_height_m(x, y) + 0.1  # standing on the platform itself
    place_standing(robot, model, data, (float(past[0]), float(past[1]), yaw), top)
    mujoco.mj_forward(model, data)
    z_s = scene.surface_height_m(x, y)
    params, _, traj, solve_s, iters, _ = executor._reoptimise(model, data, seg, z_s)
    assert traj.status == "invalid_initial_state" and not traj.optimal
    assert "m past the edge" in traj.info.reason and iters == 0 and solve_s == 0.0
    assert params == seg.params  # what the plan asked for; the report's reason says where


@pytest.mark.parametrize(
    "params",
    [
        JumpParams(-0.20, 0.30, 0.0, 0.35, 0.0),  # forward, as the reference forward_down_20
        JumpParams(-0.20, 0.30, 0.3, 0.30, -1.2),  # turning as it goes down
    ],
)
def test_a_jump_down_off_a_platform_lands_on_the_ground(robot: Robot, params: JumpParams) -> None:
    """Executed (fast mode) on a scene: a 0.20 m platform ending at x = 0, the ground
    beyond; the robot stands on the platform, jumps down and comes to rest where planned."""
    platform = Box((-1.0, 0.0, 0.10), (2.0, 2.4, 0.20))
    scene = Scene("platform", (platform,), Pose2(-0.5, 0.0, 0.0), Bounds((-2.0, 2.0), (-1.2, 1.2)))
    frame = JumpFrame((0.0, 0.0), 0.0, 0.20, 0.0)
    seg = JumpSegment(1, 0, ((0.0, -1.2), (0.0, 1.2)), frame, params, 0.0)
    report = PlanExecutor(robot, scene).execute_jump(seg, (0.0, 0.0, 0.0))
    assert report.ok, report.failure_reason
    assert report.landing is not None and report.realised is not None
    # On the ground past the edge: standing, the CoM is some 0.27 m above its feet (on the
    # platform it would be 0.47 m up).
    assert report.landing.com_world_m[2] < 0.35 and report.landing.com_world_m[0] > 0.15
    assert report.landing.rest_position_error_m <= 0.08
    assert report.landing.rest_yaw_error_rad <= 0.15


def test_execute_cli_runs_a_plan_to_its_goal(tmp_path: Path, lateral_plan: Plan) -> None:
    plan = lateral_plan.save(tmp_path / "plan.json")
    scene = str(SCENES / "lateral-jump.yaml")
    record = tmp_path / "run.npz"
    result = run_cli("execute", str(plan), "--scene", scene, "--record", str(record), "--json")
    assert result.returncode == 0, result.stdout + result.stderr
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    # The run's file, for omnijump view: the states, the plan, the scene, the CoM paths.
    run = RunRecord.load(record)
    assert run.success and Path(summary["record"]).resolve() == record.resolve()
    assert run.plan.jumps == 1 and run.scene == load_scene(scene)
    assert run.qpos.shape[0] == run.t_s.size > 100 and len(run.jump_windows_s) == 1
    assert run.t_s[-1] == pytest.approx(summary["sim_time_s"], abs=0.05)
    # The planned CoM path starts at the plan's start and climbs onto the 20 cm platform;
    # the realised one ends within the goal tolerance of the plan's end.
    planned = run.planned_com_world_m
    assert np.allclose(planned[0, :2], lateral_plan.start[:2], atol=1e-6)
    assert planned[-1, 2] - planned[0, 2] == pytest.approx(0.2, abs=0.01)
    assert math.dist(run.qpos[-1][:2], lateral_plan.goal) <= 0.1
    assert summary["success"] is True and summary["failure_reason"] is None
    assert summary["jumps"] == summary["jumps_ok"] == 1
    jump = summary["jump_details"][0]
    assert (
        0.0 <= jump["rest_position_error_m"] <= 0.08 and 0.0 <= jump["rest_yaw_error_rad"] <= 0.15
    )
    assert set(jump["planned"]) == set(jump["realised"]) == {
        "h_obs_m", "d_i_m", "psi_i_rad", "d_f_m", "psi_f_rad"
    }  # fmt: skip
    assert summary["sim_time_s"] > 5.0 and summary["wall_time_s"] > 0
    goal = load_scene(SCENES / "lateral-jump.yaml").goal
    assert goal is not None
    assert math.dist(summary["final_pose"][:2], (goal.x_m, goal.y_m)) <= 0.05


def test_execute_cli_rejects_bad_input(tmp_path: Path, lateral_plan: Plan) -> None:
    plan = lateral_plan.save(tmp_path / "plan.json")
    scene = str(SCENES / "lateral-jump.yaml")
    assert_user_error(
        run_cli("execute", str(plan), "--scene", scene, "--noise-pos-m", "-1"), "--noise-pos-m"
    )
    assert_user_error(
        run_cli("execute", str(tmp_path / "none.json"), "--scene", scene), "none.json"
    )
    assert_user_error(
        run_cli("execute", str(plan), "--scene", scene, "--video", str(tmp_path / "v.avi")),
        "--video",
    )
    assert_user_error(
        run_cli("execute", str(plan), "--scene", scene, "--video-size", "1280"), "--video-size"
    )
    assert_user_error(
        run_cli("execute", str(plan), "--scene", scene, "--record", str(tmp_path / "r.txt")),
        "--record",
    )
    # A plan for the lateral-jump scene walks through the two-jumps scene's platforms.
    other = str(SCENES / "two-jumps.yaml")
    assert_user_error(run_cli("execute", str(plan), "--scene", other), "plan")


def test_bench_robustness_runs_resumes_and_refuses_other_settings(tmp_path: Path) -> None:
    out = tmp_path / "rb"
    course = Path(__file__).parent.parent / "src" / "omnijump" / "data" / "demo_course.yaml"
    args = [
        "bench", "robustness", "--trials", "1", "--methods", "pia,sagittal",
        "--scenes", str(course), "--workers", "1", "--out", str(out),
    ]  # fmt: skip
    first = run_cli(*args, "--json")
    assert first.returncode == 0, first.stdout + first.stderr
    r = json.loads(first.stdout.strip().splitlines()[-1])
    assert set(r["success_rate"]) == {"pia", "sagittal"}
    assert r["success_rate"]["sagittal"] == 0.0  # the corridor is too narrow to turn
    assert r["per_scene"]["demo-course"]["sagittal"]["failures"] == {"no plan": 1}
    assert r["per_scene"]["demo-course"]["pia"]["trials"] == 1
    assert (out / "robustness.png").stat().st_size > 0
    lines = (out / "results.jsonl").read_text().splitlines()
    assert len(lines) == 3  # the settings, then one line per trial
    again = run_cli(*args, "--json")
    assert again.returncode == 0
    assert (out / "results.jsonl").read_text().splitlines() == lines  # nothing ran again
    assert json.loads(again.stdout.strip().splitlines()[-1])["success_rate"] == r["success_rate"]
    assert_user_error(run_cli(*args[:-1], str(out), "--seed", "3"), "--out")


def test_a_jump_that_falls_back_behind_the_edge_is_reported_not_raised() -> None:
    # A jump that ends behind the edge (d_f < 0, outside every parameter range) is a
    # failed jump of the run: its report says where the robot ended.
    planned = JumpParams(h_obs_m=0.2, d_i_m=0.34, psi_i_rad=0.28, d_f_m=0.18, psi_f_rad=-1.6)
    landing = Landing(
        "the trunk touched the terrain", 0.3, (1.6, 0.0, 0.1), 0.2, -0.07, 0.2, 20.0, 0.25, 1.8
    )
    report = JumpReport(0, planned, planned, (0.0, 0.0, 0.0), "optimal", 0.2, 12, True,
                        landing, "jump 1: the trunk touched the terrain")  # fmt: skip
    out = report.to_dict()
    assert not out["ok"] and out["realised"]["d_f_m"] == pytest.approx(-0.07)
    assert out["realised"]["d_i_m"] == pytest.approx(0.34)


def test_the_robot_crouches_into_the_jump_stance_where_the_labelled_jump_starts(
    robot: Robot,
) -> None:
    """Before a take-off is re-optimised the robot crouches from the walking stand into the
    jump stance, the optimiser's initial state, where the dataset's jump was labelled: its
    CoM comes down to the stance's height over feet that stay put, and the jump (a fresh
    seed-1 row labelled feasible, turning 3.7 rad onto a 0.26 m step; re-optimised from the
    walking stand it took 46 iterations and struck the edge) is found again in a few
    iterations and lands."""
    from omnijump.bench.transfer import step_jump, step_scene
    from omnijump.walk.tracker import crouch, place_standing

    params = JumpParams(
        0.2635071689966701, 0.5029938344622629, -1.718055111887478, 0.20785492068232972,
        2.008056185964227,
    )  # fmt: skip
    scene = step_scene(params.h_obs_m)
    executor = PlanExecutor(robot, scene)
    height = executor.stance_com_height_m
    stand = PlanExecutor(robot, scene, problem=executor.problem, crouch_s=0.0)
    assert 0.2 < height < 0.27 and executor.crouch_s > 0 and stand.crouch_s == 0
    # The crouch itself: the walking stand's CoM (0.29 m up) down to the stance's.
    model, data = executor._world(1.0)
    place_standing(robot, model, data, (-0.5, 0.0, 0.3), 0.0)
    feet = data.site_xpos[list(robot.foot_site_ids), :2].copy()
    assert data.subtree_com[robot.trunk_id][2] > height + 0.04
    crouch(robot, model, data, height, executor.crouch_s)
    assert data.subtree_com[robot.trunk_id][2] == pytest.approx(height, abs=0.01)
    assert np.abs(data.site_xpos[list(robot.foot_site_ids), :2] - feet).max() < 0.01
    assert np.linalg.norm(data.qvel[:3]) < 0.05
    # The labelled jump, from its nominal take-off.
    report = executor.execute_jump(step_jump(scene, params), (0.0, 0.0, 0.0))
    assert report.ok, report.failure_reason
    assert report.iterations <= 20
    with pytest.raises(InvalidInputError, match="crouch_s"):
        PlanExecutor(robot, scene, problem=executor.problem, crouch_s=-1.0)


def test_bench_transfer_runs_the_datasets_feasible_jumps_on_the_executor() -> None:
    result = run_cli("bench", "transfer", "--rows", "2", "--json")
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout.strip().splitlines()[-1])
    assert out["rows"] == 2 and len(out["per_row"]) == 2 and out["test_seeds"] == [1, 2, 3]
    assert out["landed"] == sum(r["landed"] for r in out["per_row"])
    lo, hi = out["landed_interval_95"]
    assert lo <= out["landed_fraction"] <= hi
    assert sum(out["failures"].values()) == out["rows"] - out["landed"]
    assert "landed" in result.stdout and out["crouch_s"] > 0
    assert out["reoptimisation_time_median_s"] > 0 and out["reoptimisation_iterations_max"] >= 1
    assert_user_error(run_cli("bench", "transfer", "--rows", "0"), "--rows")
    assert_user_error(run_cli("bench", "transfer", "--rows", "1", "--crouch-s", "-1"), "--crouch-s")
