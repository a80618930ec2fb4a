"""The Mini Cheetah's motor model: torque clamp and torque-speed curve.

Follows MIT Cheetah-Software's ActuatorModel: the commanded joint torque becomes a motor
current, the voltage needed to drive it (resistance plus back-EMF) is clamped at the battery
voltage, and the torque that voltage actually produces is clamped at the motor's maximum.
All parameters come from the MJCF's ``<custom>`` section and actuator ranges.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from omnijump.errors import InvalidInputError, RobotModelError
from omnijump.geometry import FloatArray

_NUMERICS = (
    "gear_ratio",
    "motor_torque_max_nm",
    "motor_kt_nm_per_a",
    "motor_resistance_ohm",
    "battery_voltage_v",
)


def _numeric(model: mujoco.MjModel, name: str) -> FloatArray:
    nid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, name)
    if nid < 0:
        raise RobotModelError(f"robot model has no <numeric name={name!r}> in <custom>")
    adr, size = model.numeric_adr[nid], model.numeric_size[nid]
    return np.array(model.numeric_data[adr : adr + size], dtype=float)


@dataclass(frozen=True)
class MotorModel:
    """Per joint kind (abad, hip, knee): gear ratio and the shared motor constants.

    ``torque_clamp_nm`` is the software clamp at the joint (17, 17, 26 N m on the robot).
    """

    gear_ratio: FloatArray
    torque_clamp_nm: FloatArray
    motor_torque_max_nm: float
    kt_nm_per_a: float
    resistance_ohm: float
    battery_voltage_v: float

    @classmethod
    def from_mujoco(cls, model: mujoco.MjModel) -> MotorModel:
        values = {name: _numeric(model, name) for name in _NUMERICS}
        if values["gear_ratio"].shape != (3,):
            raise RobotModelError("<numeric name='gear_ratio'> must hold 3 values (abad hip knee)")
        return cls(
            gear_ratio=values["gear_ratio"],
            torque_clamp_nm=np.array(model.actuator_ctrlrange[:3, 1], dtype=float),
            motor_torque_max_nm=float(values["motor_torque_max_nm"][0]),
            kt_nm_per_a=float(values["motor_kt_nm_per_a"][0]),
            resistance_ohm=float(values["motor_resistance_ohm"][0]),
            battery_voltage_v=float(values["battery_voltage_v"][0]),
        )

    @property
    def no_load_speed_rad_s(self) -> FloatArray:
        """Joint speed at which back-EMF equals the battery voltage (abad, hip, knee)."""
        motor_speed = self.battery_voltage_v / (2.0 * self.kt_nm_per_a)
        return motor_speed / self.gear_ratio

    def saturate(self, torque_des_nm: ArrayLike, joint_vel_rad_s: ArrayLike) -> FloatArray:
        """Joint torques the motors can actually deliver for the desired ones.

        Both arguments hold a multiple of 3 joints in leg order (abad, hip, knee, ...).
        """
        tau = np.asarray(torque_des_nm, dtype=float)
        qd = np.asarray(joint_vel_rad_s, dtype=float)
        if tau.shape != qd.shape or tau.ndim != 1 or tau.shape[0] % 3 != 0:
            raise InvalidInputError(
                "torque_des_nm / joint_vel_rad_s",
                (tau.shape, qd.shape),
                "two equal 1-D shapes holding a multiple of 3 joints",
            )
        legs = tau.shape[0] // 3
        gear = np.tile(self.gear_ratio, legs)
        clamp = np.tile(self.torque_clamp_nm, legs)
        tau = np.clip(tau, -clamp, clamp)
        kt, r, v = self.kt_nm_per_a, self.resistance_ohm, self.battery_voltage_v
        current = tau / gear / (1.5 * kt)
        back_emf = qd * gear * 2.0 * kt
        voltage = np.clip(current * r + back_emf, -v, v)
        tau_motor = 1.5 * kt * (voltage - back_emf) / r
        tau_motor = np.clip(tau_motor, -self.motor_torque_max_nm, self.motor_torque_max_nm)
        # The motor limit may exceed the software clamp (knee: 9.33 * 3 > 26), so clamp again.
        return np.asarray(np.clip(gear * tau_motor, -clamp, clamp), dtype=float)
