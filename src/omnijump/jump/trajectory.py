"""The optimised jump: a self-checking value, saved as a pickle-free ``.npz``."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from omnijump.errors import InvalidInputError, OmnijumpError
from omnijump.files import atomic_write, check_output_path
from omnijump.geometry import FloatArray
from omnijump.jump.config import JumpConfig
from omnijump.jump.params import JumpParams
from omnijump.jump.terrain import SigmoidTerrain
from omnijump.robot import FOOT_SITE_NAMES, Robot, SymbolicKinematics
from omnijump.robot.kinematics import euler_to_mujoco_rows

FORMAT_VERSION = 1
GRAVITY = np.array([0.0, 0.0, -9.81])


class TrajectoryFileError(OmnijumpError):
    """A trajectory file is missing, unreadable or not an omnijump jump trajectory."""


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

    Arrays are per knot (N): ``phase`` 0 on the ground (take-off) and 1 in flight; the first
    flight knot follows lift-off, the last is touchdown. ``q``/``v`` are in the optimiser's
    Euler layout, ``qpos``/``qvel`` in MuJoCo's for the MJCF. ``grf_n[k]`` is the force on
    interval k (zero in flight); ``joint_torque_nm = -J^T f``.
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
        last = -1
        feet = self.foot_pos_m[last]
        edge = feet[:, 0] - self.terrain.b_m - self.terrain.d * feet[:, 1]
        landing = max(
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
        src = Path(path)
        if not src.is_file():
            raise TrajectoryFileError(f"trajectory file not found: {src}")
        try:
            with np.load(src, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except (OSError, ValueError) as exc:
            raise TrajectoryFileError(f"{src}: not a readable .npz file ({exc})") from exc
        try:
            meta = json.loads(str(arrays["meta"]))
            if meta.get("format") != "omnijump_jump_trajectory":
                raise TrajectoryFileError(f"{src}: not an omnijump jump trajectory")
            if meta.get("version") != FORMAT_VERSION:
                raise TrajectoryFileError(f"{src}: unsupported version {meta.get('version')!r}")
            info_keys = SolveInfo.__dataclass_fields__.keys()
            info = SolveInfo(**{k: meta[k] for k in info_keys})
            terrain = SigmoidTerrain(**meta["terrain"])
            opt = {k: arrays.get(k) for k in ("solution_x", "solution_lam_x", "solution_lam_g")}
            return cls(
                params=JumpParams.from_array(arrays["params"]),
                terrain=terrain,
                mu=float(meta["mu"]),
                info=info,
                t_s=arrays["t_s"],
                phase=arrays["phase"],
                com_pos_m=arrays["com_pos_m"],
                com_vel_mps=arrays["com_vel_mps"],
                ang_mom=arrays["ang_mom"],
                foot_pos_m=arrays["foot_pos_m"],
                grf_n=arrays["grf_n"],
                joint_torque_nm=arrays["joint_torque_nm"],
                q=arrays["q"],
                v=arrays["v"],
                qpos=arrays["qpos"],
                qvel=arrays["qvel"],
                flight_time_s=float(arrays["flight_time_s"]),
                **opt,
            )
        except (KeyError, TypeError, json.JSONDecodeError) as exc:
            raise TrajectoryFileError(f"{src}: missing or malformed field {exc}") from exc


def _savez(path: Path, arrays: dict[str, Any]) -> None:
    with open(path, "wb") as f:  # a file, not a name: numpy appends .npz to a .NPZ name
        np.savez_compressed(f, **arrays)
