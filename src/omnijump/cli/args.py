"""The command line's words: library field names as flags, and comma-separated values."""

from __future__ import annotations

import math

from omnijump.errors import InputFileError, InvalidInputError, OmnijumpError

# Library field names (`InvalidInputError.field`) and the flag a user gives each with.
# The library names its own fields; where a command passes a flag's value on unchecked,
# the error it gets back is shown with the flag the user typed.
FIELD_FLAGS: dict[str, str] = {
    "out": "--out",
    "video": "--video",
    "video_size": "--video-size",
    "record": "--record",
    "port": "--port",
    "mjcf": "--mjcf",
    "samples": "--samples",
    "seed": "--seed",
    "workers": "--workers",
    "repeats": "--repeats",
    "batch": "--batch",
    "margin_m": "--margin-m",
    "tolerance_sigma": "--tolerance-sigma",
    "noise.sigma_d_m": "--sigma-d-m",
    "noise.sigma_yaw_rad": "--sigma-yaw-rad",
    "width": "--width",
    "height": "--height",
    "scenes": "--scenes",
    "trials": "--trials",
    "mode": "--mode",
    "methods": "--methods",
    "warm_start": "--warm-start",
    "jumps": "--jumps",
    "selection": "--selection",
    "time_limit_s": "--time-limit-s",
    "max_attempts": "--max-attempts",
    "deep_margin_sigma": "--deep-margin-sigma",
    "coarse_iterations": "--coarse-iterations",
    "resolution_m": "--resolution",
    "max_replans": "--max-replans",
    "pose_noise_m": "--pose-noise-m",
    "pose_noise_rad": "--pose-noise-rad",
    # One sigma for both axes: a plan's take-offs face every way, so no axis is special.
    "perturbation.pos_x_m": "--noise-pos-m",
    "perturbation.pos_y_m": "--noise-pos-m",
    "perturbation.yaw_rad": "--noise-yaw-rad",
    "perturbation.vel_mps": "--noise-vel-mps",
    "perturbation.seed": "--seed",
}


# The five jump parameters, where a command takes them as flags.
_JUMP_PARAM_FLAGS = {
    "h_obs_m": "--h-obs",
    "d_i_m": "--d-i",
    "psi_i_rad": "--psi-i",
    "d_f_m": "--d-f",
    "psi_f_rad": "--psi-f",
}

# Where a command spells a field's flag its own way (the table above otherwise).
COMMAND_FIELD_FLAGS: dict[str, dict[str, str]] = {
    "jump": {
        **_JUMP_PARAM_FLAGS,
        "config.mu": "--mu",
        "config.solver": "--solver",
        "perturbation.friction_frac": "--noise-friction",
        "perturbation.motor_strength_frac": "--noise-motor",
    },
    "classifier": {**_JUMP_PARAM_FLAGS, "test_data": "--test-data"},  # predict, report
    "bench": {  # bench to, bench labels, bench jfc
        "solvers": "--solver",
        "test_data": "--test-data",
        "rows": "--rows",
        "crouch_s": "--crouch-s",
        "max_iter": "--max-iter",
        "config.n_takeoff/n_flight": "--n-takeoff/--n-flight",
        "config.torque_limit_fraction": "--torque-fraction",
        "perturbation.friction_frac": "--noise-friction-frac",  # bench robustness
        "perturbation.motor_strength_frac": "--noise-motor-frac",
    },
    "execute": {
        "perturbation.friction_frac": "--noise-friction-frac",
        "perturbation.motor_strength_frac": "--noise-motor-frac",
    },
}


def flag_for(field: str, command: str | None = None) -> str | None:
    """The flag that sets library field ``field`` in ``command`` (None: no flag does)."""
    return COMMAND_FIELD_FLAGS.get(command or "", {}).get(field, FIELD_FLAGS.get(field))


def user_message(exc: OmnijumpError, command: str | None = None) -> str:
    """The error as the CLI prints it: a library field named by the flag that sets it in
    ``command`` (an entry of an input file keeps its own name)."""
    if isinstance(exc, InvalidInputError) and not isinstance(exc, InputFileError):
        flag = flag_for(exc.field, command)
        if flag is not None:
            return str(InvalidInputError(flag, exc.value, exc.expected))
    return str(exc)


def parse_numbers(
    flag: str, text: str, count: int, expected: str, limit: float = math.inf
) -> tuple[float, ...]:
    """``count`` comma-separated finite numbers smaller than ``limit`` in magnitude, or a
    user error naming ``flag`` and saying what was ``expected`` (or, for numbers that are
    there but too large, the bound they broke)."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise InvalidInputError(flag, text, expected)
    if not all(abs(v) < limit for v in values):
        raise InvalidInputError(flag, text, f"{expected}, each within +-{limit:g}")
    return values


def float_list(flag: str, text: str, count: int | None = None) -> tuple[float, ...]:
    """Comma-separated numbers (``count`` of them, where given), or a user error naming
    ``flag``."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise InvalidInputError(flag, text, "comma-separated numbers") from None
    if count is not None and len(values) != count:
        raise InvalidInputError(flag, text, f"{count} comma-separated numbers")
    return values
