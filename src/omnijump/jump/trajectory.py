"""The optimised jump: a self-checking value, saved as a pickle-free ``.npz``."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from omnijump.errors import InputFileError, InvalidInputError
from omnijump.files import NpzError, atomic_write, check_output_path, read_npz
from omnijump.geometry import FloatArray
from omnijump.jump.config import JumpConfig
from omnijump.jump.params import JumpParams
from omnijump.jump.terrain import SigmoidTerrain
from omnijump.robot import FOOT_SITE_NAMES, Robot, SymbolicKinematics
from omnijump.robot.kinematics import euler_to_mujoco_rows

# 2: a landing phase (phase 2 knots) may follow touchdown; files of version 1 still load.
FORMAT_VERSION = 2
GRAVITY = np.array([0.0, 0.0, -9.81])


class TrajectoryFileError(InputFileError):
    """A trajectory file is missing, unreadable, not an omnijump jump trajectory, or holds
    an array of the wrong shape or a value that is not finite (``field`` names which)."""


# The arrays of a trajectory file, per knot (n of them): the shape of each knot's entry.
_KNOT_ARRAYS: dict[str, tuple[int, ...]] = {
    "t_s": (),
    "phase": (),
    "com_pos_m": (3,),
    "com_vel_mps": (3,),
    "ang_mom": (3,),
    "foot_pos_m": (4, 3),
    "grf_n": (4, 3),
    "joint_torque_nm": (12,),
    "q": (18,),
    "v": (18,),
    "qpos": (19,),
    "qvel": (18,),
}
_SOLUTION_ARRAYS = ("solution_x", "solution_lam_x", "solution_lam_g")
_INFO_TYPES: dict[str, type | tuple[type, ...]] = {
    "solver": str,
    "status": str,
    "reason": str,
    "iterations": int,
    "solve_time_s": (int, float),
    "build_time_s": (int, float),
    "cost": (int, float),  # NaN where nothing was solved
    "warm_started": bool,
}


@dataclass(frozen=True)
class SolveInfo:
    solver: str
    status: str  # "optimal" or a failure word
    reason: str
    iterations: int
    solve_time_s: float
    build_time_s: float
    cost: float
    warm_started: bool = False


@dataclass(frozen=True)
class TrajectoryCheck:
    """Largest violations found by recomputing the trajectory's physics from its arrays."""

    dynamics: float  # semi-implicit Euler steps of q, CoM, CoM velocity, angular momentum
    agreement: float  # MuJoCo's CoM, feet and angular momentum at the saved qpos/qvel
    # (The CoM velocity is tied to q by the Euler step of r, not by an agreement constraint:
    # it matches MuJoCo's to first order in dt only, so it is not part of this check.)
    friction: float  # excess of |f_t| over mu f_n (inscribed pyramid), N
    torque: float  # excess of |tau| over the clamp, N m
    landing: float  # distance from the landing set (m or rad)
    clearance: float  # depth of any collision point below the sigmoid terrain in flight, m

    def worst(self) -> float:
        return float(max(asdict(self).values()))

    def ok(self, tol: float = 1e-5) -> bool:
        return self.worst() <= tol


@dataclass
class JumpTrajectory:
    """A jump: knots of time, centroidal and kinematic state, forces, torques and solve info.

    Arrays are per knot (N): ``phase`` 0 on the ground (take-off), 1 in flight and 2 on the
    ground again (landing); the first flight knot follows lift-off, the last is touchdown
    (``touchdown_index``), and the last landing knot is rest: the CoM over (d_f, 0) with yaw
    psi_f. (Files of format 1 have no landing: their last knot is touchdown, at d_f.)
    ``q``/``v`` are in the optimiser's Euler layout, ``qpos``/``qvel`` in MuJoCo's for the
    MJCF. ``grf_n[k]`` is the force on interval k (zero in flight); ``joint_torque_nm =
    -J^T f``.
    """

    params: JumpParams
    terrain: SigmoidTerrain
    mu: float
    info: SolveInfo
    t_s: FloatArray = field(default_factory=lambda: np.zeros(0))
    phase: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int8))
    com_pos_m: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    com_vel_mps: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    ang_mom: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    foot_pos_m: FloatArray = field(default_factory=lambda: np.zeros((0, 4, 3)))
    grf_n: FloatArray = field(default_factory=lambda: np.zeros((0, 4, 3)))
    joint_torque_nm: FloatArray = field(default_factory=lambda: np.zeros((0, 12)))
    q: FloatArray = field(default_factory=lambda: np.zeros((0, 18)))
    v: FloatArray = field(default_factory=lambda: np.zeros((0, 18)))
    qpos: FloatArray = field(default_factory=lambda: np.zeros((0, 19)))
    qvel: FloatArray = field(default_factory=lambda: np.zeros((0, 18)))
    flight_time_s: float = float("nan")
    solution_x: FloatArray | None = None
    solution_lam_x: FloatArray | None = None
    solution_lam_g: FloatArray | None = None

    # ------------------------------------------------------------------ construction
    @classmethod
    def failed(
        cls,
        params: JumpParams,
        terrain: SigmoidTerrain,
        mu: float,
        status: str,
        reason: str,
        build_time_s: float,
    ) -> JumpTrajectory:
        info = SolveInfo("none", status, reason, 0, 0.0, build_time_s, float("nan"))
        return cls(params=params, terrain=terrain, mu=mu, info=info)

    @classmethod
    def from_solution(
        cls,
        *,
        robot: Robot,
        kin: SymbolicKinematics,
        params: JumpParams,
        terrain: SigmoidTerrain,
        mu: float,
        t_s: FloatArray,
        n_takeoff: int,
        n_landing: int = 0,
        q: FloatArray,
        v: FloatArray,
        com_pos_m: FloatArray,
        com_vel_mps: FloatArray,
        ang_mom: FloatArray,
        foot_pos_m: FloatArray,
        grf_n: FloatArray,
        flight_time_s: float,
        info: SolveInfo,
        solution_x: FloatArray,
        solution_lam_x: FloatArray,
        solution_lam_g: FloatArray,
    ) -> JumpTrajectory:
        n = t_s.size
        phase = (np.arange(n) >= n_takeoff).astype(np.int8)
        if n_landing:
            phase[n - n_landing :] = 2
        torque = np.zeros((n, 12))
        for k in range(n):
            if np.any(grf_n[k]):
                J = np.array(kin.leg_jacobian(q[k]))
                torque[k] = np.concatenate(
                    [-J[3 * j : 3 * j + 3].T @ grf_n[k, j] for j in range(4)]
                )
        qpos, qvel = euler_to_mujoco_rows(q, v)
        return cls(
            params=params,
            terrain=terrain,
            mu=mu,
            info=info,
            t_s=t_s,
            phase=phase,
            com_pos_m=com_pos_m,
            com_vel_mps=com_vel_mps,
            ang_mom=ang_mom,
            foot_pos_m=foot_pos_m,
            grf_n=grf_n,
            joint_torque_nm=torque,
            q=q,
            v=v,
            qpos=qpos,
            qvel=qvel,
            flight_time_s=flight_time_s,
            solution_x=solution_x,
            solution_lam_x=solution_lam_x,
            solution_lam_g=solution_lam_g,
        )

    # ------------------------------------------------------------------ queries
    @property
    def status(self) -> str:
        return self.info.status

    @property
    def optimal(self) -> bool:
        return self.info.status == "optimal"

    @property
    def n_knots(self) -> int:
        return int(self.t_s.size)

    @property
    def liftoff_index(self) -> int:
        """The lift-off knot: the last one with the feet on the ground."""
        return int(np.flatnonzero(self.phase == 0)[-1])

    @property
    def touchdown_index(self) -> int:
        """The touchdown knot: the last one of the flight (phase 1)."""
        return int(np.flatnonzero(self.phase == 1)[-1])

    @property
    def has_landing(self) -> bool:
        """Whether the plan goes on past touchdown to rest (phase 2 knots, issue 21)."""
        return bool(np.any(self.phase == 2))

    @property
    def peak_torque_per_joint_nm(self) -> FloatArray:
        """Largest |tau| of each of the 12 joints (FR abad, hip, knee, FL ...) over the knots."""
        if self.n_knots == 0:
            return np.full(12, np.nan)
        return np.asarray(np.abs(self.joint_torque_nm).max(axis=0), dtype=float)

    @property
    def peak_torque_nm(self) -> FloatArray:
        """Largest |tau| per joint kind (abad, hip, knee) over all legs and knots."""
        if self.n_knots == 0:
            return np.full(3, np.nan)
        return np.asarray(
            np.abs(self.joint_torque_nm).reshape(-1, 4, 3).max(axis=(0, 1)), dtype=float
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "status": self.info.status,
            "reason": self.info.reason,
            "solver": self.info.solver,
            "solve_time_s": self.info.solve_time_s,
            "build_time_s": self.info.build_time_s,
            "iterations": self.info.iterations,
            "cost": self.info.cost,
            "flight_time_s": self.flight_time_s,
            "peak_torque_nm": [float(x) for x in self.peak_torque_nm],
            "peak_torque_per_joint_nm": [float(x) for x in self.peak_torque_per_joint_nm],
            "params": self.params.to_dict(),
        }

    # ------------------------------------------------------------------ self-check
    def check(self, robot: Robot, config: JumpConfig | None = None) -> TrajectoryCheck:
        """Recompute dynamics, MuJoCo kinematics, friction, torques, landing and clearance.

        ``config`` gives the landing set's tolerances (the default configuration if omitted).
        """
        cfg = config if config is not None else JumpConfig()
        if self.n_knots == 0:
            raise InvalidInputError("trajectory", self.status, "a solved trajectory with knots")
        n = self.n_knots
        dt = np.diff(self.t_s)
        m = robot.total_mass_kg
        dyn = 0.0
        for k in range(n - 1):
            f = self.grf_n[k]
            acc = f.sum(axis=0) / m + GRAVITY
            torque = sum(
                np.cross(self.foot_pos_m[k, j] - self.com_pos_m[k], f[j]) for j in range(4)
            )
            kick = 0.5 * dt[k] if k == 0 else dt[k]  # the first step is a half kick (leapfrog)
            dyn = max(
                dyn,
                np.abs(self.q[k + 1] - self.q[k] - self.v[k + 1] * dt[k]).max(),
                np.abs(
                    self.com_pos_m[k + 1] - self.com_pos_m[k] - self.com_vel_mps[k + 1] * dt[k]
                ).max(),
                np.abs(self.com_vel_mps[k + 1] - self.com_vel_mps[k] - acc * kick).max(),
                np.abs(self.ang_mom[k + 1] - self.ang_mom[k] - torque * kick).max(),
            )
        model = robot.model
        data = mujoco.MjData(model)
        trunk = robot.trunk_id
        sites = [robot.site_id(s) for s in FOOT_SITE_NAMES]
        agree = 0.0
        for k in range(n):
            data.qpos[:] = self.qpos[k]
            data.qvel[:] = self.qvel[k]
            mujoco.mj_forward(model, data)
            mujoco.mj_subtreeVel(model, data)
            agree = max(
                agree,
                np.abs(data.subtree_com[trunk] - self.com_pos_m[k]).max(),
                np.abs(data.subtree_angmom[trunk] - self.ang_mom[k]).max(),
                np.abs(data.site_xpos[sites] - self.foot_pos_m[k]).max(),
            )
        f = self.grf_n
        lim = self.mu / np.sqrt(2.0) * f[..., 2]
        friction = max(
            0.0,
            float(np.max(np.abs(f[..., 0]) - lim)),
            float(np.max(np.abs(f[..., 1]) - lim)),
            float(np.max(-f[..., 2])),
        )
        torque_excess = max(
            0.0, float(np.max(np.abs(self.joint_torque_nm) - robot.torque_limit_nm))
        )
        last, td = -1, self.touchdown_index
        feet = self.foot_pos_m[td]
        edge = feet[:, 0] - self.terrain.b_m - self.terrain.d * feet[:, 1]
        # With a landing: the feet stay where they touched, and the robot ends at rest.
        still = float(np.max(np.abs(self.foot_pos_m[td:] - feet), initial=0.0))
        rest = float(np.max(np.abs(self.v[last]))) if self.has_landing else 0.0
        landing = max(
            still,
            max(0.0, rest - cfg.rest_speed_max_mps),
            abs(self.com_pos_m[last, 0] - self.params.d_f_m),
            abs(self.com_pos_m[last, 1]),
            abs(self.q[last, 5] - self.params.psi_f_rad),
            max(0.0, float(np.max(np.abs(self.q[last, 3:5]) - cfg.landing_tilt_max_rad))),
            float(np.max(np.abs(feet[:, 2] - self.terrain.a_m - robot.foot_radius_m))),
            max(0.0, float(np.max(cfg.edge_margin_m - edge))),
            max(0.0, cfg.landing_com_height_min_m - (self.com_pos_m[last, 2] - self.terrain.a_m)),
            max(0.0, (self.com_pos_m[last, 2] - self.terrain.a_m) - cfg.landing_com_height_max_m),
        )
        flight = np.flatnonzero(self.phase == 1)[:-1]
        clearance = 0.0
        if flight.size:
            z = self.foot_pos_m[flight, :, 2] - robot.foot_radius_m
            zg = self.terrain.height_m(self.foot_pos_m[flight, :, 0], self.foot_pos_m[flight, :, 1])
            clearance = max(0.0, float(np.max(zg - z)))
        return TrajectoryCheck(
            dynamics=float(dyn),
            agreement=float(agree),
            friction=friction,
            torque=torque_excess,
            landing=float(landing),
            clearance=clearance,
        )

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> Path:
        out = Path(path)
        check_output_path(out, "path", suffixes=(".npz",), any_case=False)
        meta = {
            "format": "omnijump_jump_trajectory",
            "version": FORMAT_VERSION,
            **asdict(self.info),
            "terrain": {
                "a_m": self.terrain.a_m,
                "b_m": self.terrain.b_m,
                "d": self.terrain.d,
                "gamma_per_m": self.terrain.gamma_per_m,
            },
            "mu": self.mu,
        }
        arrays: dict[str, Any] = {
            "params": self.params.to_array(),
            "t_s": self.t_s,
            "phase": self.phase,
            "com_pos_m": self.com_pos_m,
            "com_vel_mps": self.com_vel_mps,
            "ang_mom": self.ang_mom,
            "foot_pos_m": self.foot_pos_m,
            "grf_n": self.grf_n,
            "joint_torque_nm": self.joint_torque_nm,
            "q": self.q,
            "v": self.v,
            "qpos": self.qpos,
            "qvel": self.qvel,
            "flight_time_s": np.array(self.flight_time_s),
            "meta": np.array(json.dumps(meta)),
        }
        for name in ("solution_x", "solution_lam_x", "solution_lam_g"):
            value = getattr(self, name)
            if value is not None:
                arrays[name] = value
        atomic_write(out, lambda tmp: _savez(tmp, arrays))
        return out

    @classmethod
    def load(cls, path: str | Path) -> JumpTrajectory:
        """Read a trajectory file; a `TrajectoryFileError` names the file and what is wrong
        with it (never a pickle: `omnijump.files.read_npz`)."""
        src = Path(path)
        if not src.is_file():
            raise TrajectoryFileError(str(src), "file", "not found", "an existing .npz file")
        try:
            arrays = read_npz(src)
        except NpzError as exc:
            raise TrajectoryFileError(str(src), "file", str(exc), "a readable .npz file") from None
        meta = _trajectory_meta(str(src), arrays)
        knots = _knot_arrays(str(src), arrays)
        opt: dict[str, Any] = {}
        for name in _SOLUTION_ARRAYS:
            if name in arrays:
                opt[name] = _finite_array(str(src), arrays, name, (None,))
        flight = _finite_array(str(src), arrays, "flight_time_s", (), allow_nan=True)
        params = _finite_array(str(src), arrays, "params", (5,))
        try:
            return cls(
                params=JumpParams.from_array(params),
                terrain=SigmoidTerrain(**meta["terrain"]),
                mu=float(meta["mu"]),
                info=SolveInfo(**{k: meta[k] for k in _INFO_TYPES}),
                flight_time_s=float(flight),
                **knots,
                **opt,
            )
        except InvalidInputError as exc:  # a parameter or terrain beyond sense
            raise TrajectoryFileError(str(src), exc.field, exc.value, exc.expected) from None


def _trajectory_meta(src: str, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    """The metadata of a trajectory file, checked: format, version, solve info, terrain."""
    text = arrays.get("meta")
    if text is None or text.ndim != 0 or text.dtype.kind != "U":
        raise TrajectoryFileError(src, "meta", None, "one string of JSON (an omnijump jump file)")
    try:
        meta = json.loads(str(text))
    except (ValueError, RecursionError) as exc:
        raise TrajectoryFileError(src, "meta", str(exc), "JSON") from None
    if not isinstance(meta, dict) or meta.get("format") != "omnijump_jump_trajectory":
        found = meta.get("format") if isinstance(meta, dict) else meta
        raise TrajectoryFileError(
            src,
            "meta.format",
            found,
            "'omnijump_jump_trajectory' (not an omnijump jump trajectory)",
        )
    if meta.get("version") not in (1, FORMAT_VERSION) or isinstance(meta.get("version"), bool):
        raise TrajectoryFileError(
            src, "meta.version", meta.get("version"), f"1 or {FORMAT_VERSION}"
        )
    for key, kind in _INFO_TYPES.items():
        value = meta.get(key)
        if not isinstance(value, kind) or (kind is not bool and isinstance(value, bool)):
            raise TrajectoryFileError(src, f"meta.{key}", value, f"a {_type_words(kind)}")
    for key in ("solve_time_s", "build_time_s"):
        if not (math.isfinite(meta[key]) and meta[key] >= 0):
            raise TrajectoryFileError(src, f"meta.{key}", meta[key], "seconds >= 0")
    mu = meta.get("mu")
    if isinstance(mu, bool) or not isinstance(mu, int | float) or not 0 < mu < math.inf:
        raise TrajectoryFileError(src, "meta.mu", mu, "a positive friction coefficient")
    terrain = meta.get("terrain")
    names = ("a_m", "b_m", "d", "gamma_per_m")
    if not (
        isinstance(terrain, dict)
        and set(terrain) == set(names)
        and all(
            isinstance(terrain[k], int | float)
            and not isinstance(terrain[k], bool)
            and math.isfinite(terrain[k])
            for k in names
        )
    ):
        raise TrajectoryFileError(src, "meta.terrain", terrain, f"finite {', '.join(names)}")
    return meta


def _type_words(kind: type | tuple[type, ...]) -> str:
    kinds = kind if isinstance(kind, tuple) else (kind,)
    return " or ".join(
        {str: "string", int: "integer", float: "number", bool: "boolean"}[k] for k in kinds
    )


def _finite_array(
    src: str,
    arrays: dict[str, np.ndarray],
    name: str,
    shape: tuple[int | None, ...],
    allow_nan: bool = False,
) -> FloatArray:
    """Array ``name`` of numbers in ``shape`` (None: any length), finite unless
    ``allow_nan`` (a NaN: no value, as in an unsolved jump's flight time)."""
    if name not in arrays:
        raise TrajectoryFileError(src, name, None, "an array (it is missing)")
    value = arrays[name]
    words = (
        "("
        + ", ".join("n" if s is None else str(s) for s in shape)
        + (",)" if len(shape) == 1 else ")")
    )
    if (
        value.dtype.kind not in "biuf"
        or value.ndim != len(shape)
        or any(
            want is not None and have != want for have, want in zip(value.shape, shape, strict=True)
        )
    ):
        raise TrajectoryFileError(
            src, name, f"{value.dtype.str} of shape {value.shape}", f"numbers of shape {words}"
        )
    bad = ~np.isfinite(value) if not allow_nan else np.isinf(value)
    if value.dtype.kind == "f" and np.any(bad):
        raise TrajectoryFileError(src, name, "NaN or infinity", "finite numbers")
    return np.asarray(value, dtype=np.int8 if name == "phase" else np.float64)


def _knot_arrays(src: str, arrays: dict[str, np.ndarray]) -> dict[str, FloatArray]:
    """The per-knot arrays, all of one length n, with times increasing and phases 0 then 1."""
    t = _finite_array(src, arrays, "t_s", (None,))
    n = len(t)
    out = {
        name: _finite_array(src, arrays, name, (n, *shape)) for name, shape in _KNOT_ARRAYS.items()
    }
    if np.any(np.diff(t) <= 0):
        raise TrajectoryFileError(src, "t_s", "times not increasing", "increasing knot times")
    phase = arrays["phase"]  # as stored: a 0.5 must not pass as 0
    if (
        not np.all((phase == 0) | (phase == 1) | (phase == 2))
        or np.any(np.diff(phase.astype(np.int64)) < 0)
        or (n and (phase[0] != 0 or not np.any(phase == 1)))
    ):
        raise TrajectoryFileError(
            src,
            "phase",
            phase.tolist(),
            "0 on the ground, then 1 in flight, then 2 landing (optional), from 0",
        )
    return out


def _savez(path: Path, arrays: dict[str, Any]) -> None:
    with open(path, "wb") as f:  # a file, not a name: numpy appends .npz to a .NPZ name
        np.savez_compressed(f, **arrays)
