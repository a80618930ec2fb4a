"""The coarse path (paper Section V-B): OMPL's RRT-Connect over the CoM's (x, y).

The path is geometric and uses the paper's relaxed traversability heuristics:

- a **state** (x, y) is valid on a flat surface when a disc of the robot's half width
  (``relaxed_radius_m``, 0.135 m: the standing footprint's half width, so the robot fits if
  it walks facing along its path) around it lies on cells of that surface;
- a **motion** within one surface is a walk: every point along it (every 2 cm) valid on that
  surface. Across surfaces whose heights differ by at most ``max_walk_step_m`` (4 cm) it is a
  walk as well, each point valid on its own surface;
- a motion from surface A to a surface B higher or lower by more than that and at most
  ``max_jump_height_m`` (the paper's 25 cm, either way) is a **jump** (up or down) when it
  crosses one edge from A to B once, its take-off and landing states are valid
  (collision-free spots), and both lie within the jump's reach of the crossing (d_i, d_f in
  [0.1, 0.6] m, the classifier's range). The custom `MotionValidator` decides this, not dense
  state checks along the flight. A drop of at most a walk step is walked down, as a step up
  is walked up: the walk controller's swing lifts the feet 7 cm, over a 4 cm step either
  way, and it is the height its tests cross (docs/WALKING.md); a drop beyond it is jumped,
  its landing braked by the jump's landing phase;
- crossings the refinement found infeasible (J_FA empty) are forbidden within
  ``forbid_radius_m`` of the crossing point, so the next coarse path goes elsewhere.

OMPL (PyPI ``ompl`` 2, nanobind) is kept behind this module: the rest of omnijump sees
`CoarsePath` values. Each call is reproducible from its seed alone, whatever ran before it
in the process (`_seed_ompl`), and is bounded by a time limit and, where given, a number of
RRT-Connect iterations (a budget that does not depend on the machine's speed or load).
"""

from __future__ import annotations

import itertools
import math
import threading
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from omnijump.errors import InvalidInputError
from omnijump.geometry import FloatArray
from omnijump.plan import kernels
from omnijump.robust.reuse import PlanCache, digest
from omnijump.robust.terrain_set import ClearanceMap, bilinear
from omnijump.terrain.surfaces import Terrain

_ompl_quiet = False
# One coarse planning at a time: the seed generator `_seed_ompl` resets is process-wide.
_ompl_lock = threading.Lock()
OMPL_SEED_MODULUS = 2**32 - 1  # OMPL's seeds are 32-bit and 0 means "no seed"


def _ompl() -> tuple[Any, Any, Any]:
    """OMPL's base, geometric and util modules, with its console log turned down."""
    global _ompl_quiet
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    if not _ompl_quiet:
        ou.setLogLevel(ou.LogLevel.LOG_WARN)
        _ompl_quiet = True
    return ob, og, ou


@dataclass(frozen=True)
class CoarseConfig:
    relaxed_radius_m: float = 0.135
    max_walk_step_m: float = 0.04
    max_jump_height_m: float = 0.25
    # Jumps down, to this depth: the paper's 25 cm as upwards, cut to the classifier's range
    # by the planner (0 with a classifier of jumps up only: no jump down is a candidate).
    max_jump_drop_m: float = 0.25
    min_jump_reach_m: float = 0.10
    max_jump_reach_m: float = 0.60
    check_step_m: float = 0.02
    range_m: float = 0.6  # RRT-Connect's extension length
    forbid_radius_m: float = 0.25

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if name in ("max_jump_height_m", "max_jump_drop_m") and 0 <= value < math.inf:
                continue  # 0: no jumps up, or down
            if not (math.isfinite(value) and value > 0):
                raise InvalidInputError(name, value, "a positive number")

    def jump_limit_m(self, height_diff_m: float) -> float:
        """The largest height difference a jump of this sign may have."""
        return self.max_jump_height_m if height_diff_m > 0 else self.max_jump_drop_m

    def crossable(self, height_diff_m: float, height_noise_m: float) -> bool:
        """Whether a walk step or a jump of these rules crosses this height difference (to
        within a map's height noise)."""
        limit = max(self.jump_limit_m(height_diff_m), self.max_walk_step_m) + height_noise_m
        return abs(height_diff_m) <= limit

    def within(self, h_range_m: tuple[float, float]) -> CoarseConfig:
        """These rules with jumps limited to a classifier's h_obs range: a jump it cannot
        judge is no candidate (the coarse path would only find it refused)."""
        lo, hi = h_range_m
        return replace(
            self,
            max_jump_height_m=min(self.max_jump_height_m, hi) if hi > 0 else 0.0,
            max_jump_drop_m=min(self.max_jump_drop_m, -lo if lo < 0 else 0.0),
        )


@dataclass(frozen=True)
class Forbidden:
    """A crossing of one edge that the refinement rejected (J_FA empty there)."""

    edge_index: int
    point_world_m: tuple[float, float]


@dataclass(frozen=True)
class CoarsePath:
    """Vertices (x, y), the surface under each, and what each segment is."""

    points_world_m: FloatArray  # (n, 2)
    surfaces: tuple[int, ...]
    kinds: tuple[str, ...]  # per segment: "walk" or "jump"
    crossings: tuple[tuple[int, tuple[float, float]] | None, ...]  # per segment: edge, point
    time_s: float

    @property
    def jumps(self) -> int:
        return sum(k == "jump" for k in self.kinds)

    @property
    def length_m(self) -> float:
        return float(np.sum(np.linalg.norm(np.diff(self.points_world_m, axis=0), axis=1)))


class PlanningTimeUpError(Exception):
    """The time limit ran out while the planner prepared its maps (the search says so)."""


# Cells a surface's clearance window reaches beyond the surface's bounding box: the
# bilinear look-ups of points on the surface, and 1 cm beside them, stay inside it.
_WINDOW_PAD_CELLS = 4


@dataclass(frozen=True)
class SurfaceClearance:
    """A surface's `ClearanceMap` computed on a window around the surface: within it, the
    values (and bilinear look-ups) of the whole map's, to the bit; beyond it, the value at
    its border (as the whole map's beyond the map). Inside the surface the nearest other
    cell always lies in the window (its padding ring is no part of the surface) and outside
    it the nearest surface cell does, so the window's distances are the whole map's."""

    values_m: NDArray[np.float64]  # rows y, columns x, at the window's cell centres
    rows: slice
    cols: slice
    x0_m: float  # centre of the whole map's column 0
    y0_m: float  # centre of the whole map's row 0
    res_m: float

    def __call__(self, x_m: FloatArray, y_m: FloatArray) -> FloatArray:
        """As `ClearanceMap.__call__` on the whole map (the window's offset is an integer
        subtracted exactly, so the interpolation weights are the same floats)."""
        tx = (x_m - self.x0_m) / self.res_m - self.cols.start
        ty = (y_m - self.y0_m) / self.res_m - self.rows.start
        return bilinear(self.values_m, tx, ty)


class TerrainIndex:
    """Per-surface clearance maps (`SurfaceClearance`: how far, in metres, a point lies
    inside its surface's cells, negative outside), for the validity checks. Each is
    computed on a window around its surface: the work grows with the surfaces' areas,
    not with their number times the map's."""

    def __init__(self, terrain: Terrain, cache: PlanCache | None = None) -> None:
        self.terrain = terrain
        self.cache = cache  # clearance windows of earlier plans (by their cells)
        hm = terrain.heightmap
        self.res = hm.resolution_m
        self.labels = terrain.labels
        self.heights = np.array([s.height_m for s in terrain.surfaces])
        self._maps: dict[int, SurfaceClearance] = {}
        self._values: dict[tuple[tuple[int, ...], bytes], NDArray[np.float64]] = {}
        self._rooms: dict[float, NDArray[np.int8]] = {}
        self._boxes: NDArray[np.intp] | None = None
        self._packed: tuple[FloatArray, NDArray[np.intp]] | None = None
        # The labels as the compiled loops take them (the types `kernels.warm_up` compiles
        # for: a terrain's own labels are read-only int32, which would compile afresh).
        self._labels_intp = np.ascontiguousarray(self.labels, dtype=np.intp)
        _warm_kernels()

    def boxes(self) -> NDArray[np.intp]:
        """Per surface, the bounding box of its cells (`kernels.label_boxes`: first row, row
        past the last, first column, column past the last; first row -1: no cells)."""
        if self._boxes is None:
            self._boxes = kernels.label_boxes(self._labels_intp, len(self.terrain.surfaces))
        return self._boxes

    def _window(self, sid: int) -> tuple[slice, slice]:
        """Rows and columns of the surface's bounding box, padded, within the map."""
        boxes = self.boxes()
        ny, nx = self.labels.shape
        if not (0 <= sid < len(boxes)) or boxes[sid, 0] < 0:  # no cells: a small window
            return slice(0, min(2, ny)), slice(0, min(2, nx))
        r0, r1, c0, c1 = (int(v) for v in boxes[sid])
        pad = _WINDOW_PAD_CELLS
        return (
            slice(max(0, r0 - pad), min(ny, r1 + pad)),
            slice(max(0, c0 - pad), min(nx, c1 + pad)),
        )

    def map(self, sid: int) -> SurfaceClearance:
        if sid not in self._maps:
            hm = self.terrain.heightmap
            x0, y0 = hm.origin_m[0] + 0.5 * self.res, hm.origin_m[1] + 0.5 * self.res
            rows, cols = self._window(sid)
            values = self.window_values(self.labels[rows, cols] == sid, "surface_clearance")
            self._maps[sid] = SurfaceClearance(values, rows, cols, x0, y0, self.res)
        return self._maps[sid]

    def window_values(self, window: NDArray[np.bool_], kind: str) -> NDArray[np.float64]:
        """`ClearanceMap.from_mask`'s values for a window of this map's cells, computed
        once in a plan for the same cells: they depend on the cells and the cell size
        alone, and a surface's window and a walk map's are often the same cells (the
        ground's: the whole map). With `cache`, looked up under ``kind`` among what
        earlier plans computed."""
        # The cells themselves as the key (bits, with the shape): cheaper than a digest.
        here = (window.shape, np.packbits(window).tobytes())
        found = self._values.get(here)
        if found is None:

            def make() -> NDArray[np.float64]:
                return ClearanceMap.from_mask(window, 0.0, 0.0, self.res).values_m

            if self.cache is None:
                found = make()
            else:
                found = self.cache.get_or_make(kind, digest(window, self.res), make)
            self._values[here] = found
        return found

    def prepare(self, radius_m: float, deadline_s: float) -> None:
        """Compute the maps `valid` needs for ``radius_m`` now, one surface at a time,
        raising `PlanningTimeUpError` once ``time.perf_counter()`` passes ``deadline_s``."""
        for sid in range(len(self.terrain.surfaces)):
            if time.perf_counter() > deadline_s:
                raise PlanningTimeUpError
            self.map(sid)
        self.room(radius_m)

    def _packed_maps(self) -> tuple[FloatArray, NDArray[np.intp]]:
        """Every surface's clearance window, flat, and where each lies, as the compiled
        checks read them (`kernels.segment_samples`)."""
        if self._packed is None:
            metas, flats, start = [], [], 0
            for sid in range(len(self.terrain.surfaces)):
                cm = self.map(sid)
                values = np.ascontiguousarray(cm.values_m, dtype=np.float64)
                metas.append((start, *values.shape, cm.rows.start, cm.cols.start))
                flats.append(values.reshape(-1))
                start += values.size
            self._packed = (
                np.concatenate(flats) if flats else np.zeros(1),
                np.array(metas, dtype=np.intp).reshape(-1, 5),
            )
        return self._packed

    def _check_args(self, radius_m: float) -> tuple[Any, ...]:
        """The compiled checks' arguments after the point or segment (`kernels._sample`)."""
        maps, meta = self._packed_maps()
        ox, oy = self.terrain.heightmap.origin_m
        return (
            float(ox), float(oy), float(self.res), self._labels_intp, self.room(radius_m),
            float(radius_m), maps, meta, ox + 0.5 * self.res, oy + 0.5 * self.res,
        )  # fmt: skip

    def segment(
        self, p0: FloatArray, p1: FloatArray, n: int, radius_m: float
    ) -> tuple[NDArray[np.intp], NDArray[np.bool_]]:
        """`surface_at` and `valid` at ``n`` points from p0 to p1 (``np.linspace``'s), in
        one compiled loop (`plan.kernels.segment_samples`)."""
        sid, ok = kernels.segment_samples(
            float(p0[0]), float(p0[1]), float(p1[0]), float(p1[1]), int(n),
            *self._check_args(radius_m),
        )  # fmt: skip
        return sid, ok

    def point_valid(self, x: float, y: float, radius_m: float) -> bool:
        """`valid` at one point, in one compiled call (`plan.kernels.point_valid`)."""
        return bool(kernels.point_valid(float(x), float(y), *self._check_args(radius_m)))

    def surface_at(self, x: FloatArray, y: FloatArray) -> NDArray[np.intp]:
        """Surface id under each point (-1 none, -2 obstacle, -3 off the map)."""
        i, j, on = self.terrain.heightmap.cell_index(x, y)
        return np.where(on, self.labels[i, j], -3).astype(np.intp)

    def clearance(self, sid: int, x: FloatArray, y: FloatArray) -> FloatArray:
        """Bilinear clearance of points on surface ``sid`` (m)."""
        return self.map(sid)(x, y)

    def valid(self, x: FloatArray, y: FloatArray, radius_m: float) -> NDArray[np.bool_]:
        """Whether the disc of ``radius_m`` about each point lies on the surface under it.

        Cells whose centre has half a cell diagonal more room than needed, or that much
        less, decide at once (the clearance changes by at most the distance moved); only
        points in the cells between are interpolated.
        """
        x, y = np.atleast_1d(x), np.atleast_1d(y)
        i, j, on = self.terrain.heightmap.cell_index(x, y)
        verdict = np.where(on, self.room(radius_m)[i, j], 0)
        ok: NDArray[np.bool_] = verdict == 1
        unsure = np.nonzero(verdict == 2)[0]
        if len(unsure):
            sid = self.labels[i[unsure], j[unsure]]
            for s in np.unique(sid):
                m = unsure[sid == s]
                ok[m] = self.clearance(int(s), x[m], y[m]) >= radius_m
        return ok

    def room(self, radius_m: float) -> NDArray[np.int8]:
        """Per cell: 1 every point in it has room, 0 none has, 2 it depends where."""
        key = round(radius_m, 9)
        if key not in self._rooms:
            slack = 0.5 * math.sqrt(2.0) * self.res
            out = np.zeros(self.labels.shape, dtype=np.int8)
            for sid in range(len(self.terrain.surfaces)):
                cm = self.map(sid)
                kernels.room_of_surface(
                    self._labels_intp, cm.rows.start, cm.cols.start, sid,
                    np.ascontiguousarray(cm.values_m), radius_m - slack, radius_m + slack, out,
                )  # fmt: skip
            self._rooms[key] = out
        return self._rooms[key]


_warmed = threading.Event()


def _warm_kernels() -> None:
    """Load the compiled motion check once per process, before a search's clock matters."""
    if not _warmed.is_set():
        kernels.warm_up()
        _warmed.set()


@dataclass
class _Checker:
    index: TerrainIndex
    params: CoarseConfig
    forbidden: tuple[Forbidden, ...]
    _edges: dict[tuple[int, int], list[int]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for k, e in enumerate(self.index.terrain.edges):
            if e.to_surface is not None:
                self._edges.setdefault((e.from_surface, e.to_surface), []).append(k)

    def state_valid(self, x: float, y: float) -> bool:
        return self.index.point_valid(x, y, self.params.relaxed_radius_m)

    def classify(
        self, p0: FloatArray, p1: FloatArray
    ) -> tuple[str, tuple[int, tuple[float, float]] | None] | None:
        """ "walk", "jump" (with the edge and crossing point) or None (not allowed)."""
        pr = self.params
        length = float(np.linalg.norm(p1 - p0))
        n = max(2, math.ceil(length / pr.check_step_m) + 1)
        # The samples of np.linspace(0, 1, n) along the motion: surfaces and room.
        sid, valid = self.index.segment(p0, p1, n, pr.relaxed_radius_m)
        a, b = int(sid[0]), int(sid[-1])
        if a < 0 or b < 0:
            return None
        h = self.index.heights
        # Walk: every sample valid on its own surface, neighbouring surfaces a step apart.
        if valid.all():
            if a == b and (sid == a).all():
                return ("walk", None)
            on = sid[sid >= 0]
            steps = np.abs(np.diff(h[on]))
            if steps.size == 0 or steps.max() <= pr.max_walk_step_m:
                return ("walk", None)
        if a == b:
            return None
        dh = float(h[b] - h[a])
        # To within the map's height noise: a scanned step at the limit measures a hair above.
        limit = pr.jump_limit_m(dh) + self.index.terrain.height_noise_m
        if not pr.max_walk_step_m < abs(dh) <= limit:
            return None  # too high or too deep
        if not (valid[0] and valid[-1]):
            return None
        # One transition: A, then at most the unlabelled band of the step, then B.
        runs = [int(sid[0])] + [int(v) for u, v in itertools.pairwise(sid) if v != u]
        if runs not in ([a, b], [a, -1, b]):
            return None
        crossing = self._crossing(a, b, p0, p1)
        if crossing is None:
            return None
        k, c = crossing
        d_i = float(np.linalg.norm(np.asarray(c) - p0))
        d_f = float(np.linalg.norm(p1 - np.asarray(c)))
        if not (pr.min_jump_reach_m <= d_i <= pr.max_jump_reach_m):
            return None
        if not (pr.min_jump_reach_m <= d_f <= pr.max_jump_reach_m):
            return None
        for f in self.forbidden:
            if f.edge_index == k and math.dist(f.point_world_m, c) < pr.forbid_radius_m:
                return None
        return ("jump", crossing)

    def _crossing(
        self, a: int, b: int, p0: FloatArray, p1: FloatArray
    ) -> tuple[int, tuple[float, float]] | None:
        """The edge from A to B the segment p0-p1 crosses, and where (None: none, or it
        crosses the edge at a shallow angle or past its ends)."""
        best = None
        for k in self._edges.get((a, b), []):
            e = self.index.terrain.edges[k]
            q0, q1 = np.asarray(e.start_world_m), np.asarray(e.end_world_m)
            d, f = p1 - p0, q1 - q0
            den = d[0] * f[1] - d[1] * f[0]
            if abs(den) < 1e-12:
                continue
            w = q0 - p0
            t = (w[0] * f[1] - w[1] * f[0]) / den
            u = (w[0] * d[1] - w[1] * d[0]) / den
            if 0.0 <= t <= 1.0 and 0.0 <= u <= 1.0:
                # The jump runs along the edge normal (the optimiser's frame): the motion
                # must cross it steeply enough for its ends to be the take-off and landing.
                n = np.asarray(e.normal_world)
                if d @ n < 0.7 * np.linalg.norm(d):
                    continue
                c = p0 + t * d
                if best is None or t < best[2]:
                    best = (k, (float(c[0]), float(c[1])), t)
        return None if best is None else (best[0], best[1])


def _seed_ompl(ou: Any, seed: int) -> None:
    """Reset OMPL's seed generator, so that the random generators made after this (the
    planner's sampler, its nearest-neighbour structure's, the path simplifier's) draw
    their seeds from ``seed`` alone, whatever OMPL drew before in this process.

    ``RNG.setSeed`` reseeds the process-wide generator every ``RNG`` takes its seed from
    when it is made. Once any has been made it logs an error (generators made earlier keep
    their seeds); this module makes all of its own after the call, so the log is silenced.
    """
    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    try:
        ou.RNG.setSeed(int(seed) % OMPL_SEED_MODULUS + 1)
    finally:
        ou.setLogLevel(ou.LogLevel.LOG_WARN)


def plan_coarse(
    terrain: Terrain,
    start_xy: tuple[float, float],
    goal_xy: tuple[float, float],
    params: CoarseConfig | None = None,
    forbidden: tuple[Forbidden, ...] = (),
    time_limit_s: float = 1.0,
    seed: int = 0,
    index: TerrainIndex | None = None,
    max_iterations: int | None = None,
) -> CoarsePath | None:
    """An RRT-Connect path from start to goal, simplified; None when none was found within
    ``time_limit_s`` and ``max_iterations`` RRT-Connect iterations (None: no such bound).

    The same arguments give the same path in any process, after any other plans: only
    the time limit, where it stops the search first, depends on the machine.
    """
    pr = params or CoarseConfig()
    if index is None or index.terrain is not terrain:
        index = TerrainIndex(terrain)  # a caller planning again passes its own: fields kept
    checker = _Checker(index, pr, forbidden)
    for name, p in (("start", start_xy), ("goal", goal_xy)):
        if not checker.state_valid(*p):
            raise InvalidInputError(
                name,
                tuple(round(v, 3) for v in p),
                f"a point on a flat surface with {pr.relaxed_radius_m} m of room around it",
            )
    t0 = time.perf_counter()
    with _ompl_lock:
        ob, og, ou = _ompl()
        _seed_ompl(ou, seed)
        path = _solve(
            ob, og, terrain, checker, start_xy, goal_xy, t0 + time_limit_s, max_iterations
        )
    if path is None:
        return None
    pts = np.array(path)
    kinds, crossings = [], []
    for p, q in itertools.pairwise(pts):
        c = checker.classify(p, q)
        if c is None:  # cannot happen: OMPL only joined motions the validator accepted
            raise RuntimeError("coarse path holds a motion its validator rejects")
        kinds.append(c[0])
        crossings.append(c[1])
    surfaces = tuple(int(v) for v in index.surface_at(pts[:, 0], pts[:, 1]))
    return CoarsePath(pts, surfaces, tuple(kinds), tuple(crossings), time.perf_counter() - t0)


def _solve(
    ob: Any,
    og: Any,
    terrain: Terrain,
    checker: _Checker,
    start_xy: tuple[float, float],
    goal_xy: tuple[float, float],
    deadline_s: float,
    max_iterations: int | None,
) -> list[list[float]] | None:
    """RRT-Connect's simplified path's vertices, or None (OMPL freshly seeded: every OMPL
    object, and so every random generator, is made here)."""
    x0, x1, y0, y1 = terrain.heightmap.extent_m
    space = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0, x0)
    bounds.setHigh(0, x1)
    bounds.setLow(1, y0)
    bounds.setHigh(1, y1)
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(lambda s: checker.state_valid(s[0], s[1]))

    class _Motions(ob.MotionValidator):  # type: ignore[misc]
        def checkMotion(self, s1: Any, s2: Any, *rest: Any) -> bool:  # noqa: N802 (OMPL's name)
            return checker.classify(np.array([s1[0], s1[1]]), np.array([s2[0], s2[1]])) is not None

    motions = _Motions(si)
    si.setMotionValidator(motions)
    si.setup()
    pdef = ob.ProblemDefinition(si)
    s, g = si.allocState(), si.allocState()
    s[0], s[1] = start_xy
    g[0], g[1] = goal_xy
    pdef.setStartAndGoalStates(s, g)
    planner = og.RRTConnect(si)
    planner.setRange(checker.params.range_m)
    planner.setProblemDefinition(pdef)
    planner.setup()
    # RRT-Connect asks the condition once per iteration (and a few times more, always the
    # same for the same seed): counting the questions is a budget the machine cannot change.
    asked = 0

    def stop() -> bool:
        nonlocal asked
        asked += 1
        if max_iterations is not None and asked > max_iterations:
            return True
        return time.perf_counter() >= deadline_s

    status = planner.solve(ob.PlannerTerminationCondition(stop))
    if not pdef.hasExactSolution() or "Exact" not in str(status):
        return None
    path = pdef.getSolutionPath()
    og.PathSimplifier(si).reduceVertices(path)
    return [[path.getState(i)[0], path.getState(i)[1]] for i in range(path.getStateCount())]
