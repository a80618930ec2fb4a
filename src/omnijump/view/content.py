"""What a viewer shows, read from what the user names: a scene, a plan, a jump trajectory, a
run file or a run's output folder (`load_view_input`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from omnijump.errors import InvalidInputError
from omnijump.execute.record import RunFileError, RunRecord, run_meta
from omnijump.files import NpzError, read_npz
from omnijump.geometry import Box, FloatArray, JumpFrame, PoseTuple
from omnijump.jump.trajectory import JumpTrajectory
from omnijump.plan import Plan, terrain_of
from omnijump.plan.plan import JumpSegment
from omnijump.robot import Robot
from omnijump.sim.frames import move_states
from omnijump.sim.scene import jump_scene_boxes, jump_scene_ground_m
from omnijump.terrain import Scene, Terrain, load_scene

# The files of a run's output folder (`omnijump demo --out`, `omnijump execute --record`).
RUN_FILE = "run.npz"
PLAN_FILE = "plan.json"
SCENE_FILE = "scene.yaml"
JUMP_FILE = "rotational_jump.npz"
EXPECTED_INPUT = (
    "a scene (.yaml), a plan (.json), a jump trajectory or run file (.npz), or a run's "
    f"output folder (with {RUN_FILE}, or {PLAN_FILE} and {SCENE_FILE})"
)


@dataclass(frozen=True)
class Motion:
    """The robot's states over time: MuJoCo ``qpos`` rows (n, nq) in the world at ``t_s``,
    and the time windows that are jumps."""

    t_s: FloatArray
    qpos: FloatArray
    jump_windows_s: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        t, q = np.asarray(self.t_s, dtype=float), np.asarray(self.qpos, dtype=float)
        if t.ndim != 1 or t.size < 1 or q.ndim != 2 or q.shape[0] != t.size:
            raise InvalidInputError("motion", (t.shape, q.shape), "n times and n qpos rows")
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "qpos", q)

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])

    def index_at(self, t_s: float) -> int:
        """The last state at or before ``t_s`` (clamped to the motion)."""
        i = int(np.searchsorted(self.t_s, t_s, side="right")) - 1
        return min(max(i, 0), self.t_s.size - 1)


@dataclass(frozen=True)
class Footprint:
    """A standing pose of the plan (world x, y, yaw) on a surface of height ``height_m``."""

    kind: str  # "takeoff" or "landing"
    pose: PoseTuple
    height_m: float


@dataclass(frozen=True)
class ViewContent:
    """Everything a view draws: the world's boxes, the segmented terrain (None: no scene),
    the plan, the robot's motion (a single state for a static robot), the planned CoM path
    and the realised one (from the motion, for executed runs)."""

    title: str
    boxes: tuple[Box, ...]
    motion: Motion
    terrain: Terrain | None = None
    scene: Scene | None = None
    plan: Plan | None = None
    footprints: tuple[Footprint, ...] = ()
    planned_com_world_m: FloatArray | None = None
    realised: bool = False  # the motion is an executed run: draw its CoM as realised
    notes: tuple[str, ...] = field(default_factory=tuple)


def load_view_input(
    robot: Robot, path: str | Path, scene_path: str | Path | None = None
) -> ViewContent:
    """What ``path`` holds, ready to draw; ``scene_path`` gives a plan its scene (a run's
    file and folder carry their own). A user error names the input and what was expected."""
    p = Path(path)
    if p.is_dir():
        return _folder(robot, p, scene_path)
    if not p.is_file():
        raise InvalidInputError("input", str(p), f"an existing file or folder: {EXPECTED_INPUT}")
    suffix = p.suffix.lower()
    if suffix in (".yaml", ".yml"):
        scene = load_scene(p)
        return _static(robot, f"scene {scene.name}", scene, None)
    if suffix == ".json":
        plan_scene = load_scene(scene_path) if scene_path is not None else None
        return _static(robot, f"plan {p.name}", plan_scene, Plan.load(p))
    if suffix == ".npz":
        return _npz(robot, p)
    raise InvalidInputError("input", str(p), EXPECTED_INPUT)


def _folder(robot: Robot, folder: Path, scene_path: str | Path | None) -> ViewContent:
    if (folder / RUN_FILE).is_file():
        return run_content(robot, RunRecord.load(folder / RUN_FILE), f"run {folder.name}")
    scene_file = Path(scene_path) if scene_path is not None else folder / SCENE_FILE
    if (folder / PLAN_FILE).is_file() and scene_file.is_file():
        return _static(
            robot, f"plan {folder.name}", load_scene(scene_file), Plan.load(folder / PLAN_FILE)
        )
    if (folder / JUMP_FILE).is_file():
        return jump_content(robot, JumpTrajectory.load(folder / JUMP_FILE), folder.name)
    raise InvalidInputError("input", str(folder), EXPECTED_INPUT)


def _npz(robot: Robot, path: Path) -> ViewContent:
    """A run file or a jump trajectory, told apart by the header they carry."""
    try:
        arrays = read_npz(path)
    except NpzError as exc:
        raise InvalidInputError("input", str(path), f"a readable .npz file ({exc})") from None
    try:
        run_meta(str(path), arrays)
    except RunFileError:
        return jump_content(robot, JumpTrajectory.load(path), path.name)
    return run_content(robot, RunRecord.load(path), f"run {path.name}")


def standing_qpos(robot: Robot, pose: PoseTuple, ground_m: float) -> FloatArray:
    """The robot's stand keyframe at world ``pose`` (x, y, yaw) on ground at ``ground_m``."""
    qpos = np.array(robot.stand_qpos, dtype=float)
    qpos[:2] = 0.0
    qpos[2] += ground_m
    moved, _ = move_states(qpos, np.zeros(robot.model.nv), (pose[0], pose[1], 0.0), pose[2])
    return np.asarray(moved[0], dtype=float)


def _footprints(plan: Plan) -> tuple[Footprint, ...]:
    out: list[Footprint] = []
    for seg in plan.segments:
        if isinstance(seg, JumpSegment):
            out.append(Footprint("takeoff", seg.takeoff, seg.frame.takeoff_height_m))
            out.append(Footprint("landing", seg.landing, seg.frame.landing_height_m))
    return tuple(out)


def _static(robot: Robot, title: str, scene: Scene | None, plan: Plan | None) -> ViewContent:
    """A scene or a plan: the robot standing at the start."""
    if plan is not None:
        start: PoseTuple = plan.start
    elif scene is not None:
        start = (scene.start.x_m, scene.start.y_m, scene.start.yaw_rad)
    else:  # pragma: no cover - callers pass one of them
        start = (0.0, 0.0, 0.0)
    ground = scene.surface_height_m(start[0], start[1]) if scene is not None else 0.0
    qpos = standing_qpos(robot, start, ground)
    return ViewContent(
        title=title,
        boxes=scene.boxes if scene is not None else (),
        motion=Motion(np.zeros(1), qpos[None, :]),
        terrain=terrain_of(scene) if scene is not None else None,
        scene=scene,
        plan=plan,
        footprints=_footprints(plan) if plan is not None else (),
        notes=() if scene is not None else ("no scene given (--scene): the plan alone",),
    )


def run_content(robot: Robot, record: RunRecord, title: str) -> ViewContent:
    """An executed run: the robot along its trace, planned and realised CoM paths."""
    if record.qpos.shape[1] != robot.model.nq:
        raise InvalidInputError("qpos", record.qpos.shape, f"rows of {robot.model.nq} (this robot)")
    outcome = "reached the goal" if record.success else f"failed: {record.failure_reason}"
    return ViewContent(
        title=f"{title} ({outcome})",
        boxes=record.scene.boxes,
        motion=Motion(record.t_s, record.qpos, record.jump_windows_s),
        terrain=terrain_of(record.scene),
        scene=record.scene,
        plan=record.plan,
        footprints=_footprints(record.plan),
        planned_com_world_m=record.planned_com_world_m,
        realised=True,
    )


def _world_boxes(boxes: list[Box], ground_height_m: float) -> list[Box]:
    """Boxes standing on a ground at ``ground_height_m`` (a jump down's lower surface) in the
    world's heights, as the view draws them."""
    return [
        Box((b.center_m[0], b.center_m[1], b.center_m[2] + ground_height_m), b.size_m, b.yaw_rad)
        for b in boxes
    ]


def jump_content(robot: Robot, traj: JumpTrajectory, name: str) -> ViewContent:
    """One optimised jump in its canonical frame (take-off ground at z = 0, the edge at
    x = 0): the robot along the optimised states, their CoM path, both footprints."""
    if not traj.n_knots:
        raise InvalidInputError("input", name, f"a solved jump (this one is {traj.status})")
    p = traj.params
    frame = JumpFrame((0.0, 0.0), 0.0, 0.0, p.h_obs_m)
    flight = (float(traj.t_s[traj.liftoff_index]), float(traj.t_s[traj.touchdown_index]))
    return ViewContent(
        title=f"jump {name} (h_obs {p.h_obs_m:.2f} m, psi_f {math.degrees(p.psi_f_rad):+.0f} deg)",
        boxes=tuple(_world_boxes(jump_scene_boxes(p.h_obs_m), jump_scene_ground_m(p.h_obs_m))),
        motion=Motion(traj.t_s, traj.qpos, (flight,)),
        footprints=(
            Footprint("takeoff", frame.takeoff_pose(p.d_i_m, p.psi_i_rad), 0.0),
            Footprint("landing", frame.landing_pose(p.d_f_m, p.psi_f_rad), p.h_obs_m),
        ),
        planned_com_world_m=np.asarray(traj.com_pos_m, dtype=float),
    )
