"""Where each quantity sits in the jump optimisation's decision vector: its only owner.

Per knot k, in this order: the kinematic state q_k, v_k (Euler layout), the CoM r_k, its
velocity rd_k, the centroidal angular momentum h_k and the four feet c_k; after knot k of
the take-off (k < n_takeoff - 1) that interval's ground reaction forces f_k (in body
weights); after the last take-off knot the flight time T_FL; after the touchdown knot and
each landing knot but the last (rest) that landing interval's forces. The order is the one
IPOPT has always seen: changing it changes the iterates (the sparse factorisation's
pivoting). Without a landing phase (``n_landing == 0``) the vector is the one of before; with
it, that vector is its prefix up to the touchdown knot's forces (``n_to_touchdown``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from omnijump.geometry import FloatArray
from omnijump.robot.model import N_JOINTS

NQ = 6 + N_JOINTS  # Euler layout: base position, roll pitch yaw, joints
NV = 6 + N_JOINTS

# Size of each field of a knot, in vector order, and the symbol name CasADi prints for it.
_KNOT_FIELDS: tuple[tuple[str, str, int], ...] = (
    ("q", "q", NQ),
    ("v", "v", NV),
    ("com_pos_m", "r", 3),
    ("com_vel_mps", "rd", 3),
    ("ang_mom", "h", 3),
    ("foot_pos_m", "c", 12),
)
N_FORCE = 12  # 4 feet x (f_x, f_y, f_z)


@dataclass(frozen=True)
class DecisionEntry:
    """One block of the decision vector: a field of one knot (or interval), and its slice."""

    field: str  # a DecisionValues field
    knot: int  # the knot (the interval for forces; -1 for the flight time)
    name: str  # the CasADi symbol's name
    start: int
    stop: int

    @property
    def size(self) -> int:
        return self.stop - self.start


@dataclass(frozen=True)
class DecisionValues:
    """The physical quantities the decision vector holds, one row per knot (or interval).

    Arrays from ``DecisionLayout.unpack`` are fresh copies: callers may change them in place.
    """

    q: FloatArray  # (N, NQ)
    v: FloatArray  # (N, NV)
    com_pos_m: FloatArray  # (N, 3)
    com_vel_mps: FloatArray  # (N, 3)
    ang_mom: FloatArray  # (N, 3)
    foot_pos_m: FloatArray  # (N, 4, 3)
    grf_bw: FloatArray  # (n_force_intervals, 4, 3), in body weights: take-off, then landing
    flight_time_s: float


def force_intervals(n_takeoff: int, n_flight: int, n_landing: int) -> tuple[int, ...]:
    """The intervals with ground forces: the take-off's, then the landing's (from touchdown)."""
    touchdown = n_takeoff + n_flight - 1
    return tuple(range(n_takeoff - 1)) + tuple(range(touchdown, touchdown + n_landing))


@dataclass(frozen=True)
class DecisionLayout:
    """The decision vector's layout for ``n_takeoff`` + ``n_flight`` + ``n_landing`` knots."""

    n_takeoff: int
    n_flight: int
    n_landing: int = 0

    @property
    def n_knots(self) -> int:
        return self.n_takeoff + self.n_flight + self.n_landing

    @property
    def n_intervals_takeoff(self) -> int:
        return self.n_takeoff - 1

    @cached_property
    def force_intervals(self) -> tuple[int, ...]:
        return force_intervals(self.n_takeoff, self.n_flight, self.n_landing)

    @property
    def n_to_touchdown(self) -> int:
        """The size of the vector up to the touchdown knot: the layout without landing."""
        return DecisionLayout(self.n_takeoff, self.n_flight).size

    @cached_property
    def entries(self) -> tuple[DecisionEntry, ...]:
        """Every block, in vector order."""
        out: list[DecisionEntry] = []
        start = 0

        def add(field: str, knot: int, name: str, n: int) -> None:
            nonlocal start
            out.append(DecisionEntry(field, knot, name, start, start + n))
            start += n

        for k in range(self.n_knots):
            for field, sym, n in _KNOT_FIELDS:
                add(field, k, f"{sym}{k}", n)
            if k in self.force_intervals:
                add("grf_bw", k, f"f{k}", N_FORCE)
            if k == self.n_takeoff - 1:
                add("flight_time_s", -1, "T_FL", 1)
        return tuple(out)

    @property
    def size(self) -> int:
        return self.entries[-1].stop

    def pack(self, values: DecisionValues) -> FloatArray:
        """The decision vector holding ``values``."""
        x = np.zeros(self.size)
        for e in self.entries:
            x[e.start : e.stop] = self._value(values, e)
        return x

    def unpack(self, x: FloatArray) -> DecisionValues:
        """The named quantities of decision vector ``x`` (copies)."""
        rows = _rows_by_field(self.entries, x, self.size, "decision vector")
        return _values(rows, np.array(rows["foot_pos_m"]), self.n_knots)

    def _value(self, values: DecisionValues, e: DecisionEntry) -> FloatArray:
        if e.field == "flight_time_s":
            return np.array([values.flight_time_s])
        row = self.force_intervals.index(e.knot) if e.field == "grf_bw" else e.knot
        block = np.asarray(getattr(values, e.field)[row], dtype=float)
        return block.reshape(e.size)


@dataclass(frozen=True)
class StageEntry:
    """One block of the stage-form vector: a field of stage k's state or control."""

    field: str  # q, v, com_pos_m, com_vel_mps, ang_mom, flight_time_s (state); v_next, grf_bw
    stage: int
    start: int
    stop: int


# The state of every stage, in vector order, and its size; then the controls.
_STAGE_STATE: tuple[tuple[str, int], ...] = (
    ("q", NQ),
    ("v", NV),
    ("com_pos_m", 3),
    ("com_vel_mps", 3),
    ("ang_mom", 3),
    ("flight_time_s", 1),
)
STAGE_NX = sum(n for _, n in _STAGE_STATE)


@dataclass(frozen=True)
class StageLayout:
    """The optimisation's own vector, in the stage form a Riccati-based solver (FATROP) needs.

    Stage k holds the state x_k = (q_k, v_k, r_k, rd_k, h_k, T_FL) and, on every stage but the
    last, the control u_k = (v_{k+1}, f_k): the velocity the interval ends with (the
    semi-implicit Euler step moves q with it, which makes the step an explicit function of
    x_k and u_k) and, on take-off intervals, the ground reaction forces in body weights.
    The feet are not states: c_k = feet(q_k) wherever the problem needs them. The flight time
    is a state carried unchanged from stage to stage (T_{k+1} = T_k), so that every stage
    depends on its own neighbours only. Order: x_0, u_0, x_1, u_1, ..., x_{N-1}.
    """

    n_takeoff: int
    n_flight: int
    n_landing: int = 0

    @property
    def n_knots(self) -> int:
        return self.n_takeoff + self.n_flight + self.n_landing

    @cached_property
    def force_intervals(self) -> tuple[int, ...]:
        return force_intervals(self.n_takeoff, self.n_flight, self.n_landing)

    def n_control(self, stage: int) -> int:
        if stage >= self.n_knots - 1:
            return 0
        return NV + (N_FORCE if stage in self.force_intervals else 0)

    @cached_property
    def entries(self) -> tuple[StageEntry, ...]:
        out: list[StageEntry] = []
        start = 0
        for k in range(self.n_knots):
            fields_k = list(_STAGE_STATE)
            if self.n_control(k):
                fields_k.append(("v_next", NV))
            if k in self.force_intervals:
                fields_k.append(("grf_bw", N_FORCE))
            for name, n in fields_k:
                out.append(StageEntry(name, k, start, start + n))
                start += n
        return tuple(out)

    @property
    def size(self) -> int:
        return self.entries[-1].stop

    def pack(self, values: DecisionValues) -> FloatArray:
        """The stage vector of ``values`` (its feet are implied by q and not stored)."""
        x = np.zeros(self.size)
        for e in self.entries:
            if e.field == "flight_time_s":
                block: Any = values.flight_time_s
            elif e.field == "v_next":
                block = values.v[e.stage + 1]
            elif e.field == "grf_bw":
                block = values.grf_bw[self.force_intervals.index(e.stage)].reshape(-1)
            else:
                block = getattr(values, e.field)[e.stage]
            x[e.start : e.stop] = block
        return x

    def unpack(self, x: FloatArray, foot_pos_m: FloatArray) -> DecisionValues:
        """The named quantities of stage vector ``x``; ``foot_pos_m`` (N, 4, 3): feet(q_k),
        which the stage form does not store. The flight time is the first stage's (the
        stages agree on it to the solver's tolerance)."""
        rows = _rows_by_field(self.entries, x, self.size, "stage vector")
        feet = np.array(foot_pos_m, dtype=float)
        return _values(rows, feet, self.n_knots)


def _rows_by_field(
    entries: tuple[DecisionEntry, ...] | tuple[StageEntry, ...], x: FloatArray, size: int, what: str
) -> dict[str, list[FloatArray]]:
    """Each field's blocks of ``x``, in vector order (views)."""
    x = np.asarray(x, dtype=float)
    if x.shape != (size,):
        raise ValueError(f"{what} of shape {x.shape}, this layout has {size}")
    rows: dict[str, list[FloatArray]] = {}
    for e in entries:
        rows.setdefault(e.field, []).append(x[e.start : e.stop])
    return rows


def _values(
    rows: dict[str, list[FloatArray]], foot_pos_m: FloatArray, n_knots: int
) -> DecisionValues:
    """The named quantities (copies) of a vector's blocks; the flight time is its first copy."""
    return DecisionValues(
        q=np.array(rows["q"]),
        v=np.array(rows["v"]),
        com_pos_m=np.array(rows["com_pos_m"]),
        com_vel_mps=np.array(rows["com_vel_mps"]),
        ang_mom=np.array(rows["ang_mom"]),
        foot_pos_m=foot_pos_m.reshape(n_knots, 4, 3),
        grf_bw=np.array(rows["grf_bw"]).reshape(-1, 4, 3),
        flight_time_s=float(rows["flight_time_s"][0][0]),
    )
