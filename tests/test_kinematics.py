"""Symbolic kinematics and centroidal momentum against MuJoCo and finite differences."""

import casadi as ca
import mujoco
import numpy as np
import pytest

from omnijump.errors import InvalidInputError
from omnijump.robot import LEG_NAMES, Robot, SymbolicKinematics, euler_to_mujoco, mujoco_to_euler
from omnijump.robot.checks import compare_with_mujoco, random_state

TOL = 1e-8
N_STATES = 24


@pytest.mark.parametrize("layout", ["quaternion", "euler"])
def test_matches_mujoco_at_random_states(layout: str, request: pytest.FixtureRequest) -> None:
    kin: SymbolicKinematics = request.getfixturevalue(
        "kin_euler" if layout == "euler" else "kin_quat"
    )
    check = compare_with_mujoco(kin, n_samples=N_STATES, seed=7)
    assert check.n_samples == N_STATES
    assert check.com_err_m < TOL
    assert check.foot_err_m < TOL
    assert check.collision_err_m < TOL
    assert check.angmom_err < TOL
    assert check.linmom_err < TOL
    assert check.foot_jacobian_err < TOL


def test_momentum_is_not_trivially_zero(kin_quat: SymbolicKinematics) -> None:
    """Guard against a comparison that passes because both sides vanish."""
    s = random_state(kin_quat, np.random.default_rng(3))
    h = np.array(kin_quat.centroidal_momentum(s.q, s.v)).ravel()
    assert np.linalg.norm(h) > 1e-2


def _central_difference(f, x: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    cols = []
    for i in range(x.size):
        dx = np.zeros_like(x)
        dx[i] = eps
        cols.append((f(x + dx) - f(x - dx)) / (2 * eps))
    return np.array(cols).T


@pytest.mark.parametrize("seed", range(5))
def test_leg_jacobians_match_finite_differences(kin_quat: SymbolicKinematics, seed: int) -> None:
    s = random_state(kin_quat, np.random.default_rng(seed))
    J = np.array(kin_quat.leg_jacobian(s.q))
    assert J.shape == (12, 3)
    for k in range(len(LEG_NAMES)):
        cols = slice(7 + 3 * k, 10 + 3 * k)

        def foot(x: np.ndarray, k: int = k, cols: slice = cols) -> np.ndarray:
            q = s.q.copy()
            q[cols] = x
            return np.array(kin_quat.foot_pos(q))[:, k]

        fd = _central_difference(foot, s.q[cols])
        np.testing.assert_allclose(J[3 * k : 3 * k + 3], fd, atol=1e-7)


@pytest.mark.parametrize("seed", range(3))
def test_euler_foot_jacobian_is_d_foot_d_q(kin_euler: SymbolicKinematics, seed: int) -> None:
    """In the Euler layout v = dq/dt, so the foot Jacobian is the derivative wrt q."""
    s = random_state(kin_euler, np.random.default_rng(seed))
    J = np.array(kin_euler.foot_jacobian(s.q))

    def feet(q: np.ndarray) -> np.ndarray:
        return np.array(kin_euler.foot_pos(q)).T.ravel()

    np.testing.assert_allclose(J, _central_difference(feet, s.q), atol=1e-7)


def test_leg_jacobian_gives_static_torques(kin_quat: SymbolicKinematics, robot: Robot) -> None:
    """Standing still, J^T f for the weight share of a foot gives hip and knee torques of the
    signs the stand pose needs and well inside the motor limits."""
    q = robot.stand_qpos
    J = np.array(kin_quat.leg_jacobian(q))
    f_ground = np.array([0.0, 0.0, robot.total_mass_kg * 9.81 / 4])
    tau = -J[3:6].T @ f_ground  # FL leg: motors push the foot down with -f
    assert np.all(np.abs(tau) < robot.torque_limit_nm[:3])
    assert abs(tau[2]) > 1.0  # the knee carries the load


def test_collision_points(kin_quat: SymbolicKinematics, robot: Robot) -> None:
    names = kin_quat.collision_point_names
    assert len(names) == 26 and names[14:18] == [f"{leg}_knee" for leg in LEG_NAMES]
    assert names[18:] == [f"{leg}_{part}" for leg in LEG_NAMES for part in ("hip", "thigh_mid")]
    pts = np.array(kin_quat.collision_points(robot.stand_qpos))
    assert pts.shape == (3, 26)
    # A thigh's middle lies half-way between its hip and its knee.
    for k in range(len(LEG_NAMES)):
        hip, mid, knee = pts[:, 18 + 2 * k], pts[:, 19 + 2 * k], pts[:, 14 + k]
        np.testing.assert_allclose(mid, 0.5 * (hip + knee), atol=1e-12)
    # Standing, the trunk box spans 0.38 x 0.098 x 0.10 m around the base position.
    corners = pts[:, :8]
    np.testing.assert_allclose(np.ptp(corners, axis=1), [0.38, 0.098, 0.10], atol=1e-12)
    bottom = pts[:, 8:14]
    np.testing.assert_allclose(bottom[2], robot.stand_qpos[2] - 0.05, atol=1e-12)


def test_trunk_corners_match_mujoco_geom(kin_quat: SymbolicKinematics, robot: Robot) -> None:
    """Corners from the trunk geom's own pose in MuJoCo, independently of the body frame."""
    s = random_state(kin_quat, np.random.default_rng(5))
    data = mujoco.MjData(robot.model)
    data.qpos[:] = s.qpos
    mujoco.mj_kinematics(robot.model, data)
    gid = mujoco.mj_name2id(robot.model, mujoco.mjtObj.mjOBJ_GEOM, "trunk_box")
    half = robot.model.geom_size[gid]
    xmat = data.geom_xmat[gid].reshape(3, 3)
    pts = np.array(kin_quat.collision_points(s.q))
    for k, name in enumerate(kin_quat.collision_point_names[:8]):
        signs = np.array([1.0 if c == "+" else -1.0 for c in name.removeprefix("trunk_corner_")])
        np.testing.assert_allclose(
            pts[:, k], data.geom_xpos[gid] + xmat @ (half * signs), atol=1e-12
        )


def test_usable_inside_an_optimisation(kin_euler: SymbolicKinematics, robot: Robot) -> None:
    """IPOPT on MX: put the FL foot 5 cm further forward by moving only the FL joints."""
    q0 = robot.stand_qpos
    q_euler = np.concatenate([q0[:3], np.zeros(3), q0[7:]])
    target = np.array(kin_euler.foot_pos(q_euler))[:, 1] + np.array([0.05, 0.0, 0.0])
    x = ca.MX.sym("x", 3)
    q = ca.vertcat(ca.DM(q_euler[:9]), x, ca.DM(q_euler[12:]))
    err = kin_euler.foot_pos(q)[:, 1] - target
    solver = ca.nlpsol(
        "ik",
        "ipopt",
        {"x": x, "f": ca.sumsqr(err)},
        {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes"}},
    )
    sol = solver(x0=q_euler[9:12])
    assert solver.stats()["success"]
    q_sol = q_euler.copy()
    q_sol[9:12] = np.array(sol["x"]).ravel()
    np.testing.assert_allclose(np.array(kin_euler.foot_pos(q_sol))[:, 1], target, atol=1e-6)


def test_unknown_layout_is_rejected(robot: Robot) -> None:
    with pytest.raises(InvalidInputError, match="base"):
        SymbolicKinematics(robot, "matrix")


@pytest.mark.slow
def test_matches_mujoco_at_many_states(
    kin_quat: SymbolicKinematics, kin_euler: SymbolicKinematics
) -> None:
    for kin in (kin_quat, kin_euler):
        assert compare_with_mujoco(kin, n_samples=500, seed=11).max_error < TOL


@pytest.mark.parametrize("seed", range(3))
def test_layout_conversions_round_trip(kin_euler: SymbolicKinematics, seed: int) -> None:
    s = random_state(kin_euler, np.random.default_rng(seed))
    q, v = mujoco_to_euler(s.qpos, s.qvel)
    np.testing.assert_allclose(q, s.q, atol=1e-12)
    np.testing.assert_allclose(v, s.v, atol=1e-10)
    qpos, qvel = euler_to_mujoco(q, v)
    np.testing.assert_allclose(qpos, s.qpos, atol=1e-12)
    np.testing.assert_allclose(qvel, s.qvel, atol=1e-10)


def test_numpy_state_conversion_matches_the_symbolic_maps() -> None:
    """euler_to_mujoco_rows (numpy, used per control step) = the CasADi rotation maps."""
    import casadi as ca
    import mujoco

    from omnijump.robot.kinematics import (
        angular_velocity_from_rpy_rates,
        euler_to_mujoco_rows,
        rotation_from_rpy,
    )

    rng = np.random.default_rng(0)
    q, v = rng.uniform(-1.5, 1.5, (40, 18)), rng.normal(size=(40, 18))
    qpos, qvel = euler_to_mujoco_rows(q, v)
    for i in range(40):
        R = np.array(rotation_from_rpy(ca.DM(q[i, 3:6])))
        omega = np.array(angular_velocity_from_rpy_rates(ca.DM(q[i, 3:6]), ca.DM(v[i, 3:6])))
        R_quat = np.zeros(9)
        mujoco.mju_quat2Mat(R_quat, qpos[i, 3:7])
        np.testing.assert_allclose(R_quat.reshape(3, 3), R, atol=1e-12)
        np.testing.assert_allclose(qvel[i, 3:6], R.T @ omega.ravel(), atol=1e-12)
        np.testing.assert_array_equal(qpos[i, 7:], q[i, 6:])
