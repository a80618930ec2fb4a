"""The file of an executed run (``run.npz``): what a viewer needs to replay it.

The robot's states over time (the executor's trace), the windows of its jumps, the plan and
the scene it ran on (as their own documents, so the file stands alone) and the planned CoM
path: the walks' waypoints at the standing CoM height and each planned jump's optimised CoM
path in the world, against which the realised CoM is drawn.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from omnijump.errors import InputFileError
from omnijump.execute.executor import ExecutionResult
from omnijump.files import NpzError, atomic_write, check_output_path, read_npz
from omnijump.geometry import FloatArray
from omnijump.jump.params import JumpParams
from omnijump.jump.trajectory import JumpTrajectory
from omnijump.plan.plan import JumpSegment, Plan, WalkSegment, plan_from_dict
from omnijump.robot import Robot
from omnijump.terrain.scene_file import Scene, scene_from_dict, scene_to_dict

RUN_FORMAT = "omnijump_run"
RUN_FORMAT_VERSION = 1


class RunFileError(InputFileError):
    """A run file is missing, unreadable or not a run omnijump wrote."""


@dataclass(frozen=True)
class RunRecord:
    """An executed run: states ``qpos`` (n, nq) at times ``t_s`` (n,), the jumps' windows
    of simulated time, the plan and scene, the planned CoM path (m, 3), the outcome."""

    plan: Plan
    scene: Scene
    t_s: FloatArray
    qpos: FloatArray
    jump_windows_s: tuple[tuple[float, float], ...]
    planned_com_world_m: FloatArray
    success: bool
    failure_reason: str | None

    @classmethod
    def of_run(
        cls,
        robot: Robot,
        plan: Plan,
        scene: Scene,
        result: ExecutionResult,
        nominal: Callable[[JumpParams], JumpTrajectory],
    ) -> RunRecord:
        """The record of ``result``; ``nominal`` gives a planned jump's optimised trajectory
        (`PlanExecutor.nominal`, which has them solved already)."""
        return cls(
            plan=plan,
            scene=scene,
            t_s=np.asarray(result.trace.t_s, dtype=float),
            qpos=np.asarray(result.trace.qpos, dtype=float).reshape(-1, robot.model.nq),
            jump_windows_s=tuple(result.jump_windows_s),
            planned_com_world_m=planned_com_path(robot, plan, nominal),
            success=result.success,
            failure_reason=result.failure_reason,
        )

    def save(self, path: str | Path) -> Path:
        out = check_output_path(path, "record", suffixes=(".npz",))
        meta = {
            "format": RUN_FORMAT,
            "version": RUN_FORMAT_VERSION,
            "plan": self.plan.to_dict(),
            "scene": scene_to_dict(self.scene),
            "success": self.success,
            "failure_reason": self.failure_reason,
        }
        arrays = {
            "t_s": self.t_s,
            "qpos": self.qpos,
            "jump_windows_s": np.asarray(self.jump_windows_s, dtype=float).reshape(-1, 2),
            "planned_com_world_m": self.planned_com_world_m,
            "meta": np.array(json.dumps(meta)),
        }

        def write(tmp: Path) -> None:
            with tmp.open("wb") as fh:
                np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]

        atomic_write(out, write)
        return out

    @classmethod
    def load(cls, path: str | Path) -> RunRecord:
        """Read a run file; a `RunFileError` names the file and what is wrong with it."""
        src = str(path)
        if not Path(path).is_file():
            raise RunFileError(src, "file", "not found", "an existing run file (.npz)")
        try:
            arrays = read_npz(path)
        except NpzError as exc:
            raise RunFileError(src, "file", str(exc), "a readable .npz file") from None
        meta = run_meta(src, arrays)
        t_s = _array(src, arrays, "t_s", 1)
        qpos = _array(src, arrays, "qpos", 2)
        if qpos.shape[0] != t_s.size or t_s.size < 2 or np.any(np.diff(t_s) < 0):
            raise RunFileError(
                src,
                "t_s",
                t_s.size,
                f"at least 2 increasing times, one per qpos row ({qpos.shape})",
            )
        windows = _array(src, arrays, "jump_windows_s", 2)
        planned = _array(src, arrays, "planned_com_world_m", 2)
        if windows.shape[1:] != (2,) or planned.shape[1:] != (3,):
            raise RunFileError(src, "arrays", (windows.shape, planned.shape), "(k, 2) and (m, 3)")
        return cls(
            plan=plan_from_dict(meta.get("plan"), f"{src}: plan"),
            scene=scene_from_dict(meta.get("scene"), f"{src}: scene"),
            t_s=t_s,
            qpos=qpos,
            jump_windows_s=tuple((float(a), float(b)) for a, b in windows),
            planned_com_world_m=planned,
            success=bool(meta.get("success")),
            failure_reason=meta.get("failure_reason"),
        )


def run_meta(src: str, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    """The run file's header, or a `RunFileError` when the arrays are not a run file."""
    try:
        meta = json.loads(str(arrays["meta"][()]))
    except (KeyError, ValueError, TypeError, IndexError):
        meta = None
    if not isinstance(meta, dict) or meta.get("format") != RUN_FORMAT:
        raise RunFileError(src, "meta", "no run header", f"a file of format {RUN_FORMAT}")
    if meta.get("version") != RUN_FORMAT_VERSION:
        raise RunFileError(src, "version", meta.get("version"), f"{RUN_FORMAT_VERSION}")
    return meta


def _array(src: str, arrays: dict[str, np.ndarray], name: str, ndim: int) -> FloatArray:
    if name not in arrays:
        raise RunFileError(src, name, "missing", f"a {ndim}-D array")
    a = arrays[name]
    if a.ndim != ndim or not np.issubdtype(a.dtype, np.number) or not np.all(np.isfinite(a)):
        raise RunFileError(src, name, a.shape, f"a {ndim}-D array of finite numbers")
    return np.asarray(a, dtype=float)


def planned_com_path(
    robot: Robot, plan: Plan, nominal: Callable[[JumpParams], JumpTrajectory]
) -> FloatArray:
    """The plan's CoM path in the world (m, 3): walks at the standing CoM height over their
    surface, jumps along their optimised CoM path (from the canonical jump frame)."""
    stand_z = robot.rest_com_height_m(robot.stand_qpos[7:])
    points: list[FloatArray] = []
    for seg in plan.segments:
        if isinstance(seg, WalkSegment):
            xy = np.array([w[:2] for w in seg.waypoints], dtype=float).reshape(-1, 2)
            points.append(np.column_stack([xy, np.full(len(xy), seg.height_m + stand_z)]))
        elif isinstance(seg, JumpSegment):
            traj = nominal(seg.params)
            if traj.n_knots:
                com = np.asarray(traj.com_pos_m, dtype=float)
                xy = seg.frame.to_world_xy(com[:, :2])
                points.append(np.column_stack([xy, com[:, 2] + seg.frame.takeoff_height_m]))
    return np.concatenate(points) if points else np.zeros((0, 3))
