"""Choosing the jump at a crossing: the paper's PIA, and the baselines it is compared with.

Methods (`SELECTION_METHODS`), all judged by the same margin: ``gamma_sigma`` is the chosen
jump's signed distance to the boundary of J_FA in sigmas of process noise, whatever the
method optimised (negative: the jump lies outside J_FA).

- ``pia``: the pole of inaccessibility of J_FA = J_P ∩ J_T over all four free parameters.
- ``random-feasible``: a point drawn uniformly from J_FA (rejection sampling, seeded).
- ``terrain-centre``: the pole of inaccessibility of J_T alone; ignores the classifier.
- ``sagittal``: the PIA restricted to psi_i = psi_f = 0 (the robot faces the edge).
- ``frontal``: the PIA restricted to psi_i = psi_f = +-90 deg (the robot side-on to the edge).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from omnijump.errors import InvalidInputError, check_seed
from omnijump.geometry import FloatArray
from omnijump.jump.params import JumpParams
from omnijump.robust import kernels
from omnijump.robust.grid import Axis, NoiseScale
from omnijump.robust.physical import FeasibleField
from omnijump.robust.pia import DEFAULT_TOLERANCE_SIGMA, FeasibleActionSet, PiaResult, pia_search
from omnijump.robust.reuse import PlanCache, digest
from omnijump.robust.terrain_set import (
    DEFAULT_MARGIN_M,
    Crossing,
    TerrainSet,
    build_terrain_set,
    landing_travel,
    prepare_geometry,
    terrain_set_key,
)
from omnijump.terrain.surfaces import Terrain

SELECTION_METHODS: tuple[str, ...] = (
    "pia",
    "random-feasible",
    "terrain-centre",
    "sagittal",
    "frontal",
)
RANDOM_BATCH = 8192
RANDOM_MAX_BATCHES = 32


@dataclass(frozen=True)
class JumpSelection:
    """The jump a method picked at a crossing (or why there is none), and its margin."""

    method: str
    crossing: Crossing
    params: JumpParams | None
    gamma_sigma: float  # J_FA margin of ``params`` (sigmas); -inf when there is none
    empty: bool  # no jump for this method (J_FA, or its restriction, is empty)
    reason: str
    feasible_set: FeasibleActionSet | None
    search: PiaResult | None
    timings_s: dict[str, float] = field(default_factory=dict)

    @property
    def found(self) -> bool:
        return self.params is not None

    def poses_world(self) -> tuple[tuple[float, float, float], tuple[float, float, float]] | None:
        """(x, y, yaw) of the CoM at take-off and at landing, world frame."""
        if self.params is None:
            return None
        p, frame = self.params, self.crossing.frame
        return frame.takeoff_pose(p.d_i_m, p.psi_i_rad), frame.landing_pose(p.d_f_m, p.psi_f_rad)

    def to_dict(self) -> dict[str, Any]:
        poses = self.poses_world()
        c = self.crossing
        return {
            "method": self.method,
            "params": None
            if self.params is None
            else {k: round(v, 5) for k, v in self.params.to_dict().items()},
            "gamma_sigma": None
            if not math.isfinite(self.gamma_sigma)
            else round(self.gamma_sigma, 4),
            "empty": self.empty,
            "reason": self.reason,
            "edge": c.edge_index,
            "crossing": [round(v, 5) for v in c.point_world_m],
            "h_obs_m": round(c.h_obs_m, 5),
            "takeoff": None if poses is None else [round(v, 5) for v in poses[0]],
            "landing": None if poses is None else [round(v, 5) for v in poses[1]],
            "search": None if self.search is None else self.search.to_dict(),
            "timings_s": {k: round(v, 6) for k, v in self.timings_s.items()},
        }


class JumpSelector:
    """Builds J_FA at crossings and picks jumps, with one classifier field and one noise."""

    def __init__(
        self,
        feasible_field: FeasibleField | None = None,
        noise: NoiseScale | None = None,
        margin_m: float = DEFAULT_MARGIN_M,
        landing_travel_m: float | None = None,
        tolerance_sigma: float = DEFAULT_TOLERANCE_SIGMA,
        warm: bool = True,
    ) -> None:
        self.field = feasible_field if feasible_field is not None else FeasibleField.load()
        if warm:  # every height slice's max pyramid now (~0.4 s), not at a first jump,
            for k in range(self.field.axes[0].n):
                self.field.packed_pyramid(k)
            kernels.warm_up()  # and the compiled kernels (loaded from the disk cache)
        self.noise = noise or self.field.noise
        if self.noise != self.field.noise:
            raise InvalidInputError(
                "noise", self.noise.to_dict(), f"the field's noise {self.field.noise.to_dict()}"
            )
        self.margin_m = margin_m
        # How far before and beside the rest point the touchdown may lie (J_T's landing
        # term); None: the optimiser's own (`JumpConfig.landing_travel_max_m`).
        self.landing_travel_m = landing_travel(landing_travel_m)
        self.tolerance_sigma = tolerance_sigma
        axes = self.field.axes
        self.axes: tuple[Axis, Axis, Axis, Axis] = (axes[1], axes[2], axes[3], axes[4])
        self.box_lo = np.array([a.lo for a in self.axes])
        self.box_hi = np.array([a.hi for a in self.axes])
        if warm:  # and the robot's sample sets every J_T reads
            prepare_geometry(self.axes[3], self.margin_m, self.landing_travel_m)

    @property
    def h_range_m(self) -> tuple[float, float]:
        return (self.field.axes[0].lo, self.field.axes[0].hi)

    def terrain_set(
        self, terrain: Terrain, crossing: Crossing, cache: PlanCache | None = None
    ) -> TerrainSet:
        """J_T at the crossing; with a ``cache``, the one computed before from the same
        cells around it (`robust.reuse`), if any."""
        if cache is None:
            return build_terrain_set(
                terrain, crossing, self.axes, self.noise, self.margin_m, self.landing_travel_m
            )
        key = self._terrain_key(terrain, crossing)
        ts: TerrainSet = cache.get_or_make(
            "terrain_set", key, lambda: self.terrain_set(terrain, crossing)
        )
        return dataclasses.replace(ts, crossing=crossing)

    def _terrain_key(self, terrain: Terrain, crossing: Crossing) -> bytes:
        return terrain_set_key(
            terrain, crossing, self.axes, self.noise, self.margin_m, self.landing_travel_m
        )

    def feasible_set(
        self, terrain: Terrain, crossing: Crossing, terrain_set: TerrainSet | None = None
    ) -> FeasibleActionSet | None:
        """J_FA at the crossing; None when h_obs lies outside the classifier's range."""
        lo, hi = self.h_range_m
        if not (lo - 1e-9 <= crossing.h_obs_m <= hi + 1e-9):
            return None
        ts = terrain_set if terrain_set is not None else self.terrain_set(terrain, crossing)
        return FeasibleActionSet(
            self.axes,
            crossing.h_obs_m,
            self.field.slice_at(crossing.h_obs_m),
            ts,
            self.box_lo,
            self.box_hi,
            self.noise,
        )

    def select(
        self,
        terrain: Terrain,
        crossing: Crossing,
        method: str = "pia",
        seed: int = 0,
        cache: PlanCache | None = None,
    ) -> JumpSelection:
        """The jump ``method`` picks at the crossing. With a ``cache``, a selection made
        before at a crossing with the same J_T (the same cells around it, the same frame)
        by the same method, seed and classifier is reused, and J_T is."""
        if method not in SELECTION_METHODS:
            raise InvalidInputError("method", method, f"one of {', '.join(SELECTION_METHODS)}")
        seed = check_seed(seed)
        if cache is not None:
            key = digest(
                self._terrain_key(terrain, crossing), method, seed, self.tolerance_sigma,
                self.field.jfc_sha256, tuple((a.lo, a.hi, a.n) for a in self.field.axes),
                crossing.h_obs_m,
            )  # fmt: skip
            found: JumpSelection | None = cache.get("selection", key)
            if found is None:
                found = self._select(terrain, crossing, method, seed, cache)
                cache.put("selection", key, found)
            return dataclasses.replace(found, crossing=crossing)
        return self._select(terrain, crossing, method, seed, None)

    def _select(
        self,
        terrain: Terrain,
        crossing: Crossing,
        method: str,
        seed: int,
        cache: PlanCache | None,
    ) -> JumpSelection:
        t0 = time.perf_counter()
        ts = self.terrain_set(terrain, crossing, cache)
        t1 = time.perf_counter()
        fa = self.feasible_set(terrain, crossing, ts)
        t2 = time.perf_counter()
        timings = {"terrain_set": t1 - t0, "feasible_set": t2 - t1}
        if fa is None:
            lo, hi = self.h_range_m
            reason = (
                f"h_obs {crossing.h_obs_m:+.3f} m is outside the classifier's range "
                f"[{lo:g}, {hi:g}] m"
            )
            return JumpSelection(
                method, crossing, None, -math.inf, True, reason, None, None, timings
            )
        params_x, search, reason = self._run(method, fa, seed)
        timings["search"] = time.perf_counter() - t2
        timings["total"] = time.perf_counter() - t0
        if params_x is None:
            return JumpSelection(
                method, crossing, None, -math.inf, True, reason, fa, search, timings
            )
        gamma = float(fa.value(params_x[None, :])[0])
        params = JumpParams(crossing.h_obs_m, *(float(v) for v in params_x))
        return JumpSelection(method, crossing, params, gamma, False, reason, fa, search, timings)

    def _run(
        self, method: str, fa: FeasibleActionSet, seed: int
    ) -> tuple[FloatArray | None, PiaResult | None, str]:
        tol = self.tolerance_sigma
        if method == "pia":
            r = pia_search(fa, tolerance_sigma=tol)
            return r.x, r, "J_FA is empty" if r.empty else "pole of inaccessibility of J_FA"
        if method in ("sagittal", "frontal"):
            yaws = (0.0,) if method == "sagittal" else (math.pi / 2, -math.pi / 2)
            best: PiaResult | None = None
            for yaw in yaws:
                lo, hi = fa.box_lo.copy(), fa.box_hi.copy()
                lo[[1, 3]] = hi[[1, 3]] = yaw
                r = pia_search(fa, lo, hi, tolerance_sigma=tol)
                if best is None or r.gamma_sigma > best.gamma_sigma:
                    best = r
            assert best is not None
            deg = "0" if method == "sagittal" else "+-90"
            return (
                best.x,
                best,
                (
                    f"J_FA holds no jump with psi_i = psi_f = {deg} deg"
                    if best.empty
                    else f"pole of inaccessibility of J_FA at psi_i = psi_f = {deg} deg"
                ),
            )
        if method == "terrain-centre":
            jt = FeasibleActionSet(
                fa.axes, fa.h_obs_m, None, fa.terrain, fa.box_lo, fa.box_hi, fa.noise
            )
            r = pia_search(jt, tolerance_sigma=tol)
            return r.x, r, "J_T is empty" if r.empty else "pole of inaccessibility of J_T"
        return self._random_feasible(fa, seed)

    def _random_feasible(
        self, fa: FeasibleActionSet, seed: int
    ) -> tuple[FloatArray | None, None, str]:
        """Uniform on J_FA: uniform on a box holding it, rejecting points outside."""
        lo, hi = fa.box_lo.copy(), fa.box_hi.copy()
        if fa.terrain is not None:  # shrink the box to where take-off and landing fit
            for g, (a, b) in ((fa.terrain.takeoff, (0, 1)), (fa.terrain.landing, (2, 3))):
                inside = g.values >= 0
                if not inside.any():
                    return None, None, "J_T is empty"
                for k, d in ((0, a), (1, b)):
                    pts = g.axes[k].points()
                    idx = np.nonzero(inside.any(axis=1 - k))[0]
                    step = g.axes[k].step
                    lo[d] = max(lo[d], pts[idx[0]] - step)
                    hi[d] = min(hi[d], pts[idx[-1]] + step)
        rng = np.random.default_rng(seed)
        for _ in range(RANDOM_MAX_BATCHES):
            x = rng.uniform(lo, hi, size=(RANDOM_BATCH, 4))
            ok = np.nonzero(fa.value(x) >= 0.0)[0]
            if len(ok):
                return x[ok[0]], None, "uniform sample of J_FA"
        n = RANDOM_BATCH * RANDOM_MAX_BATCHES
        return None, None, f"no point of J_FA among {n} uniform draws (empty or tiny)"
