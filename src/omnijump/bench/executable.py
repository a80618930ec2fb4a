"""``omnijump bench executable``: collision-free is not executable (paper Section VI-C).

The paper argues that a jump clear of the terrain (in J_T) is often not one the robot can do
(outside J_P, the classifier's feasible set). Measured here on the crossings of scenes:

1. the share of J_T the classifier rejects, by volume. h_obs is fixed at a crossing by the
   terrain, so the volume is 4-D, over (d_i, psi_i, d_f, psi_f) on the classifier field's
   grid: every grid point stands for one cell of the grid, in J_T where every terrain term
   is >= 0 there and in J_P where the field's slice at h_obs is >= 0 (the signs the PIA
   search reads; J_FA = J_P ∩ J_T). Per crossing and pooled over all of them;
2. whether the PIA of J_T alone (the ``terrain-centre`` selection method, blind to the
   classifier) lies outside J_P;
3. as a check on the classifier, a seeded uniform sample of the rejected grid points (pooled
   over the crossings) solved by the jump optimiser and simulated on the canonical scene of
   their h_obs, as the dataset labels its samples (`omnijump.dataset.compute_sample`), and as
   many accepted ones from J_FA for contrast.

Which crossings: the midpoint of every edge the planner could jump (between two surfaces, a
height difference above a walking step and within the jump limits cut to the classifier's
h_obs range: `CoarseConfig.within`). That depends on the terrain alone, so it is defined on
any scene, where the crossings a plan proposes depend on the planner's random search and
skip the crossings whose J_FA is empty, the very ones this benchmark is about.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from omnijump.bench.common import machine_info
from omnijump.dataset import dataset_config
from omnijump.errors import InvalidInputError, check_count, check_seed
from omnijump.jump import JumpProblem
from omnijump.jump.params import JumpParams
from omnijump.plan import CoarseConfig, terrain_of
from omnijump.progress import Progress
from omnijump.robust import (
    Axis,
    Crossing,
    FeasibleActionSet,
    FeasibleField,
    Grid,
    JumpSelector,
    PlanCache,
    crossing_on_edge,
)
from omnijump.robust.physical import PhysicalSlice
from omnijump.sim import simulate_jump
from omnijump.terrain import load_scene
from omnijump.terrain.surfaces import Terrain

DEFAULT_SAMPLES = 20
# Each simulated sample is a solve and a simulation, seconds each: 10,000 of them is a day.
MAX_SAMPLES = 10_000
# Grid points whose J_FA value, as the PIA's compiled evaluation gives it, is checked
# against the grid reading per crossing: a few thousand cost a millisecond.
CHECK_POINTS = 4096
# The compiled evaluation interpolates at a grid point with weights a rounding off 0 and 1:
# values this close to 0 may take either sign there.
SIGN_TOLERANCE_SIGMA = 1e-6


def default_scenes() -> list[Path]:
    """The repository's example scenes where they are found, then the shipped demo course."""
    here = sorted(Path("scenes").glob("*.yaml"))
    course = Path(str(resources.files("omnijump") / "data" / "demo_course.yaml"))
    return [*here, course]


def jump_crossings(terrain: Terrain, h_range_m: tuple[float, float]) -> list[Crossing]:
    """The midpoint crossing of every edge the planner could jump with a classifier of
    ``h_range_m`` (its rule: `CoarseConfig.within`), whose h_obs the classifier covers."""
    rules = CoarseConfig().within(h_range_m)
    out = []
    for k, e in enumerate(terrain.edges):
        dh = e.height_diff_m
        if e.to_surface is None:
            continue
        if not rules.max_walk_step_m < abs(dh) <= rules.jump_limit_m(dh) + terrain.height_noise_m:
            continue
        crossing = crossing_on_edge(terrain, k)
        # The surfaces' heights, not the edge's probe, give h_obs: it may fall a hair outside.
        if h_range_m[0] - 1e-9 <= crossing.h_obs_m <= h_range_m[1] + 1e-9:
            out.append(crossing)
    return out


# ---------------------------------------------------------------------- J_T and J_P on the grid
def _on_axes(g: Grid, axes: tuple[Axis, Axis, Axis, Axis]) -> NDArray[np.float64]:
    """A terrain term's values at the field grid's points, shaped to broadcast over the 4-D
    grid: its own grid points where it lies on that grid, every other one where it is twice
    as fine (the two layouts `FeasibleActionSet` accepts)."""
    index: list[slice] = []
    for ax, d in zip(g.axes, g.dims, strict=True):
        base = axes[d]
        if (ax.lo, ax.hi) != (base.lo, base.hi) or (ax.n - 1) not in (base.n - 1, 2 * (base.n - 1)):
            raise InvalidInputError(
                f"terrain grid axis {ax.name}",
                (ax.lo, ax.hi, ax.n),
                f"the field's grid ({base.lo}, {base.hi}, {base.n})",
            )
        index.append(slice(None, None, (ax.n - 1) // (base.n - 1)))
    values = np.asarray(g.values, dtype=np.float64)[tuple(index)] * g.scale
    order = np.argsort(g.dims)  # the grid's axes in the order of the parameters
    values = values.transpose(order)
    shape = [1, 1, 1, 1]
    for d, n in zip(np.asarray(g.dims)[order], values.shape, strict=True):
        shape[int(d)] = n
    return values.reshape(shape)


def _physical_on_grid(physical: PhysicalSlice) -> NDArray[np.float64]:
    """The classifier field's slice at the crossing's h_obs at the grid points: there the
    interpolant is the blend of the two stored slices' values, exactly."""
    (g0, g1), (w0, w1) = physical.grids, physical.weights
    blend = w0 * g0.values.astype(np.float64) + w1 * g1.values.astype(np.float64)
    out: NDArray[np.float64] = blend * g0.scale
    return out


def grid_masks(fa: FeasibleActionSet) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """(J_T, J_P) at the points of the field's grid over (d_i, psi_i, d_f, psi_f).

    The box term (the classifier's parameter ranges) is >= 0 at every grid point: the grid
    spans the box, faces included."""
    if fa.terrain is None or fa.physical is None:
        raise InvalidInputError("feasible set", "a part left out", "both J_T and J_P")
    jt = np.ones(tuple(a.n for a in fa.axes), dtype=bool)
    for g in fa.terrain.terms:
        jt &= _on_axes(g, fa.axes) >= 0.0
    return jt, _physical_on_grid(fa.physical) >= 0.0


def grid_points(axes: tuple[Axis, ...], flat_index: NDArray[np.intp]) -> NDArray[np.float64]:
    """(d_i, psi_i, d_f, psi_f) of grid points given by their flat (C-order) indices."""
    idx = np.unravel_index(flat_index, tuple(a.n for a in axes))
    return np.column_stack([a.points()[i] for a, i in zip(axes, idx, strict=True)])


def _sign_mismatches(
    fa: FeasibleActionSet, masks: tuple[NDArray[np.bool_], NDArray[np.bool_]], seed: int
) -> int:
    """Grid points (a seeded draw) where the PIA's own evaluation of J_T and J_FA gives
    another sign than the grid reading (beyond the rounding of its interpolation weights)."""
    jt, jp = masks
    rng = np.random.default_rng(seed)
    flat = rng.integers(0, jt.size, size=min(CHECK_POINTS, jt.size))
    x = grid_points(fa.axes, flat)
    jt_only = FeasibleActionSet(
        fa.axes, fa.h_obs_m, None, fa.terrain, fa.box_lo, fa.box_hi, fa.noise
    )
    bad = 0
    for value, want in (
        (jt_only.value(x), jt.ravel()[flat]),
        (fa.value(x), (jt & jp).ravel()[flat]),
    ):
        bad += int(np.sum(((value >= 0) != want) & (np.abs(value) > SIGN_TOLERANCE_SIGMA)))
    return bad


# ---------------------------------------------------------------------- one crossing
@dataclass(frozen=True)
class CrossingVolumes:
    """How much of J_T the classifier rejects at one crossing, and whether it rejects the
    PIA of J_T alone. Volumes count the field grid's points (cells of ``cell_volume``)."""

    scene: str
    edge: int
    point_world_m: tuple[float, float]
    h_obs_m: float
    grid_cells: int
    jt_cells: int
    jp_cells: int
    fa_cells: int
    # J_T points where the field reads exactly 0 (within its 0.1 sigma step of the
    # boundary): counted accepted, as the PIA's ">= 0" does; a tie either way.
    fa_boundary_cells: int
    cell_volume: float  # m^2 rad^2: the product of the four grid steps
    terrain_centre: JumpParams | None  # None: J_T empty (to the search's tolerance)
    terrain_centre_physical_sigma: float | None  # the field there (< 0: rejected)
    terrain_centre_terrain_sigma: float | None  # its J_T margin (>= 0: clear)
    sign_mismatches: int  # of `_sign_mismatches`' draw; 0 when the reading is the PIA's

    @property
    def jt_rejected_cells(self) -> int:
        return self.jt_cells - self.fa_cells

    @property
    def jt_rejected_share(self) -> float | None:
        """Share of J_T's volume outside J_P (None: J_T holds no grid point)."""
        return self.jt_rejected_cells / self.jt_cells if self.jt_cells else None

    @property
    def terrain_centre_rejected(self) -> bool | None:
        if self.terrain_centre_physical_sigma is None:
            return None
        return self.terrain_centre_physical_sigma < 0.0

    def problems(self) -> list[str]:
        """What contradicts itself in these figures (empty: nothing)."""
        where = f"{self.scene} edge {self.edge}"
        out = []
        if not 0 <= self.fa_cells <= min(self.jt_cells, self.jp_cells) <= self.grid_cells:
            out.append(
                f"{where}: J_FA {self.fa_cells}, J_T {self.jt_cells}, J_P "
                f"{self.jp_cells} of {self.grid_cells} cells do not nest"
            )
        if not 0 <= self.fa_boundary_cells <= self.fa_cells:
            out.append(f"{where}: {self.fa_boundary_cells} boundary cells of {self.fa_cells}")
        if self.jt_cells + self.jp_cells - self.fa_cells > self.grid_cells:
            out.append(f"{where}: J_T and J_P together hold more cells than the grid")
        share = self.jt_rejected_share
        if share is not None and not 0.0 <= share <= 1.0:
            out.append(f"{where}: rejected share {share} outside [0, 1]")
        margin = self.terrain_centre_terrain_sigma
        if margin is not None and margin < -SIGN_TOLERANCE_SIGMA:
            out.append(f"{where}: the terrain-centre jump lies {margin:.3f} sigma outside J_T")
        if self.sign_mismatches:
            out.append(
                f"{where}: {self.sign_mismatches} grid points where the PIA's "
                "evaluation disagrees with the grid reading"
            )
        return out

    def to_dict(self) -> dict[str, Any]:
        def r(v: float | None, n: int = 4) -> float | None:
            return None if v is None else round(v, n)

        tc = self.terrain_centre
        return {
            "scene": self.scene,
            "edge": self.edge,
            "crossing": [round(v, 4) for v in self.point_world_m],
            "h_obs_m": round(self.h_obs_m, 4),
            "grid_cells": self.grid_cells,
            "jt_cells": self.jt_cells,
            "jp_cells": self.jp_cells,
            "fa_cells": self.fa_cells,
            "fa_boundary_cells": self.fa_boundary_cells,
            "jt_rejected_cells": self.jt_rejected_cells,
            "jt_rejected_share": r(self.jt_rejected_share, 5),
            "jt_volume_m2rad2": round(self.jt_cells * self.cell_volume, 8),
            # For scale: the share of the whole parameter box the classifier accepts here.
            "jp_share_of_grid": round(self.jp_cells / self.grid_cells, 5),
            "terrain_centre": None
            if tc is None
            else {k: round(v, 5) for k, v in tc.to_dict().items()},
            "terrain_centre_physical_sigma": r(self.terrain_centre_physical_sigma),
            "terrain_centre_terrain_sigma": r(self.terrain_centre_terrain_sigma),
            "terrain_centre_rejected": self.terrain_centre_rejected,
            "sign_mismatches": self.sign_mismatches,
        }


@dataclass(frozen=True)
class _Measured:
    """One crossing's figures, and the flat grid indices of its rejected and accepted
    points (J_T minus J_FA, and J_FA), which the simulation check draws from."""

    volumes: CrossingVolumes
    rejected: NDArray[np.intp]
    accepted: NDArray[np.intp]


def measure_crossing(
    selector: JumpSelector, terrain: Terrain, crossing: Crossing, scene: str, seed: int = 0
) -> _Measured:
    """J_T, J_P and J_FA of one crossing on the field's grid, and the terrain-centre jump."""
    cache = PlanCache()  # J_T once, for the grid and for the terrain-centre search
    fa = selector.feasible_set(terrain, crossing, selector.terrain_set(terrain, crossing, cache))
    if fa is None:
        raise InvalidInputError("crossing", crossing.h_obs_m, "an h_obs the classifier covers")
    jt, jp = grid_masks(fa)
    assert fa.physical is not None  # grid_masks refuses a set without it
    ties = jt & (_physical_on_grid(fa.physical) == 0.0)
    fa_mask = jt & jp
    sel = selector.select(terrain, crossing, "terrain-centre", seed=seed, cache=cache)
    physical = terrain_margin = None
    if sel.params is not None:
        p = sel.params
        x = np.array([[p.d_i_m, p.psi_i_rad, p.d_f_m, p.psi_f_rad]])
        parts = fa.parts(x)
        physical = float(parts.pop("physical")[0])
        terrain_margin = float(min(v[0] for v in parts.values()))
    volumes = CrossingVolumes(
        scene=scene,
        edge=crossing.edge_index,
        point_world_m=crossing.point_world_m,
        h_obs_m=crossing.h_obs_m,
        grid_cells=int(jt.size),
        jt_cells=int(jt.sum()),
        jp_cells=int(jp.sum()),
        fa_cells=int(fa_mask.sum()),
        fa_boundary_cells=int(ties.sum()),
        cell_volume=float(np.prod([a.step for a in fa.axes])),
        terrain_centre=sel.params,
        terrain_centre_physical_sigma=physical,
        terrain_centre_terrain_sigma=terrain_margin,
        sign_mismatches=_sign_mismatches(fa, (jt, jp), seed),
    )
    rejected = np.flatnonzero(jt & ~jp)
    return _Measured(volumes, rejected, np.flatnonzero(fa_mask))


def pooled(volumes: Sequence[CrossingVolumes]) -> dict[str, Any]:
    """The crossings together: J_T's volume the classifier rejects, by volume and the mean
    of the crossings' shares, and how often it rejects the terrain-centre jump."""
    jt = sum(v.jt_cells for v in volumes)
    rejected = sum(v.jt_rejected_cells for v in volumes)
    ties = sum(v.fa_boundary_cells for v in volumes)
    shares = [s for v in volumes if (s := v.jt_rejected_share) is not None]
    verdicts = [t for v in volumes if (t := v.terrain_centre_rejected) is not None]
    return {
        "crossings": len(volumes),
        "crossings_with_jt": len(shares),
        "jt_cells": jt,
        "jt_rejected_cells": rejected,
        "jt_volume_m2rad2": round(sum(v.jt_cells * v.cell_volume for v in volumes), 8),
        "jt_rejected_share": round(rejected / jt, 5) if jt else None,
        "jt_rejected_share_mean": round(float(np.mean(shares)), 5) if shares else None,
        # With the field's exact-0 points counted rejected instead: how much the tie moves it.
        "jt_rejected_share_ties_rejected": round((rejected + ties) / jt, 5) if jt else None,
        "terrain_centre_found": len(verdicts),
        "terrain_centre_rejected": sum(verdicts),
    }


def _pooled_problems(volumes: Sequence[CrossingVolumes], pool: dict[str, Any]) -> list[str]:
    """A volume-weighted share lies between the least and the largest of its parts."""
    shares = [s for v in volumes if (s := v.jt_rejected_share) is not None]
    share = pool["jt_rejected_share"]
    if share is None:
        return [] if not shares else ["pooled share missing though crossings have J_T"]
    if not min(shares) - 1e-5 <= share <= max(shares) + 1e-5:
        return [f"pooled share {share} outside the crossings' [{min(shares)}, {max(shares)}]"]
    return []


# ---------------------------------------------------------------------- the simulation check
def draw_jumps(
    measured: Sequence[_Measured],
    group: str,
    n: int,
    rng: np.random.Generator,
    axes: tuple[Axis, ...],
) -> list[tuple[int, JumpParams]]:
    """``n`` grid points drawn uniformly without replacement from ``group`` ("rejected" or
    "accepted") pooled over the crossings, as (crossing index, jump); fewer if fewer exist."""
    if group not in ("rejected", "accepted"):
        raise InvalidInputError("group", group, "'rejected' or 'accepted'")
    sizes = np.array([len(getattr(m, group)) for m in measured], dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    picks = rng.choice(int(offsets[-1]), size=min(n, int(offsets[-1])), replace=False)
    out = []
    for g in picks:
        c = int(np.searchsorted(offsets, g, side="right")) - 1
        flat = getattr(measured[c], group)[g - offsets[c]]
        x = grid_points(axes, np.array([flat]))[0]
        h = measured[c].volumes.h_obs_m
        out.append((c, JumpParams(h, *(float(v) for v in x))))
    return out


def simulate_draw(problem: JumpProblem, params: JumpParams) -> dict[str, Any]:
    """Label one jump as the dataset does: optimised cold, simulated when optimal on the
    canonical scene of its h_obs; it fails when either fails."""
    traj = problem.solve(params)
    row: dict[str, Any] = {
        "params": {k: round(v, 5) for k, v in params.to_dict().items()},
        "status": traj.status,
        "solve_time_s": round(float(traj.info.solve_time_s), 3),
    }
    if not traj.optimal:
        return row | {"success": False, "failure_kind": "optimisation", "reason": traj.status}
    sim = simulate_jump(problem.robot, traj)
    reason = None if sim.success else str(sim.failure_reason)
    return row | {
        "success": bool(sim.success),
        "failure_kind": "none" if sim.success else "simulation",
        # The reason's kind, without its figures, for counting.
        "reason": None if reason is None else reason.split(" (")[0].split(" at ")[0],
    }


def _group_summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    land = sum(r["success"] for r in rows)
    return {
        "jumps": len(rows),
        "optimal": sum(r["status"] == "optimal" for r in rows),
        "land": land,
        "fail": len(rows) - land,
        "failures": dict(
            Counter(f"{r['failure_kind']}: {r['reason']}" for r in rows if not r["success"])
        ),
    }


def sim_check(
    measured: Sequence[_Measured],
    axes: tuple[Axis, ...],
    samples: int,
    seed: int,
    progress: bool,
) -> dict[str, Any]:
    """Solve and simulate ``samples`` rejected jumps and as many accepted ones."""
    draws = {  # one stream per group: the rejected draw does not depend on the accepted one
        g: draw_jumps(measured, g, samples, np.random.default_rng([seed, k]), axes)
        for k, g in enumerate(("rejected", "accepted"))
    }
    total = sum(len(d) for d in draws.values())
    problem = JumpProblem(config=dataset_config()) if total else None
    bar = Progress(total, "jumps", progress)
    rows: dict[str, list[dict[str, Any]]] = {g: [] for g in draws}
    for group, picked in draws.items():
        for c, params in picked:
            assert problem is not None  # built whenever a jump was drawn
            v = measured[c].volumes
            rows[group].append({"scene": v.scene, "edge": v.edge} | simulate_draw(problem, params))
            bar.step(sum(len(r) for r in rows.values()))
    bar.close()
    return {
        "samples": samples,
        "seed": seed,
        "solver_max_iter": dataset_config().max_iter,
        **{g: _group_summary(r) for g, r in rows.items()},
        "jumps": rows,
    }


# ---------------------------------------------------------------------- the run
def bench_executable(
    scenes: Sequence[str | Path],
    samples: int = DEFAULT_SAMPLES,
    seed: int = 0,
    field_path: str | Path | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Every measure of the module doc over the jump crossings of ``scenes``; ``field_path``
    is the classifier's distance field (None: the shipped one). ``samples`` 0: no
    simulation. ``problems`` lists every self-check that failed (empty: none)."""
    samples = check_count("samples", samples, 0, MAX_SAMPLES)
    seed = check_seed(seed)
    if not scenes:
        raise InvalidInputError("scenes", list(scenes), "at least one scene file (.yaml)")
    for p in scenes:
        if not Path(p).is_file():
            raise InvalidInputError("scenes", str(p), "existing scene files (.yaml)")
    loaded = [load_scene(p) for p in scenes]  # every scene checked before the field loads
    if field_path is not None and not Path(field_path).is_file():
        raise InvalidInputError("field", str(field_path), "a distance field file (.npz)")
    selector = JumpSelector(FeasibleField.load(field_path))
    measured: list[_Measured] = []
    per_scene = []
    bar = Progress(len(loaded), "scenes", progress)
    for k, (path, scene) in enumerate(zip(scenes, loaded, strict=True)):
        terrain = terrain_of(scene)
        crossings = jump_crossings(terrain, selector.h_range_m)
        for c in crossings:
            measured.append(measure_crossing(selector, terrain, c, scene.name, seed))
        per_scene.append({"scene": scene.name, "file": str(path), "crossings": len(crossings)})
        bar.step(k + 1)
    bar.close()
    volumes = [m.volumes for m in measured]
    pool = pooled(volumes)
    problems = [p for v in volumes for p in v.problems()] + _pooled_problems(volumes, pool)
    sim = sim_check(measured, selector.axes, samples, seed, progress) if samples else None
    if sim is not None:
        for g in ("rejected", "accepted"):
            s = sim[g]
            if not s["land"] <= s["optimal"] <= s["jumps"] <= samples:
                problems.append(f"simulated {g} jumps: counts {s} do not nest")
    axes = selector.axes
    return {
        "scenes": per_scene,
        "crossing_rule": "midpoint of every edge the planner could jump (CoarseConfig.within)",
        "field": {
            "file": "shipped" if field_path is None else str(field_path),
            "jfc_sha256": selector.field.jfc_sha256,
        },
        "grid": {
            "axes": [[a.name, a.lo, a.hi, a.n] for a in axes],
            "cells": int(np.prod([a.n for a in axes])),
            "cell_volume_m2rad2": float(np.prod([a.step for a in axes])),
        },
        "crossings": [v.to_dict() for v in volumes],
        "pooled": pool,
        "sim_check": sim,
        "problems": problems,
        "seed": seed,
        "machine": machine_info(),
    }


def format_executable(r: dict[str, Any]) -> str:
    """The text table: one line per crossing, the pooled figures, the simulation check."""
    g = r["grid"]
    dims = " x ".join(str(a[3]) for a in g["axes"])
    lines = [
        f"collision-free is not executable: J_T on the field's grid ({dims} = {g['cells']:,} "
        f"cells per crossing), classifier {r['field']['jfc_sha256'][:12]} ({r['field']['file']})",
        f"  {'scene':18s} {'edge':>4s} {'h_obs':>6s} {'J_T cells':>10s} {'rejected':>9s} "
        f"{'(J_P/box)':>9s}  terrain-centre (field there)",
    ]
    for c in r["crossings"]:
        share = c["jt_rejected_share"]
        verdict = c["terrain_centre_rejected"]
        tc = "J_T empty"
        if verdict is not None:
            field_sigma = c["terrain_centre_physical_sigma"]
            tc = f"{'rejected' if verdict else 'accepted'} ({field_sigma:+.1f} sigma)"
        share_text = "-" if share is None else f"{share * 100:.1f} %"
        lines.append(
            f"  {c['scene']:18s} {c['edge']:4d} {c['h_obs_m']:6.3f} {c['jt_cells']:10,d} "
            f"{share_text:>9s} {c['jp_share_of_grid'] * 100:7.1f} %  {tc}"
        )
    p = r["pooled"]
    share, mean = p["jt_rejected_share"], p["jt_rejected_share_mean"]
    summary = "no J_T"
    if share is not None:
        summary = (
            f"{share * 100:.1f} % of J_T's volume rejected (mean per crossing {mean * 100:.1f} %)"
        )
    lines.append(
        f"  pooled over {p['crossings']} crossings ({p['crossings_with_jt']} with J_T): "
        f"{summary}; terrain-centre rejected at {p['terrain_centre_rejected']} of "
        f"{p['terrain_centre_found']}"
    )
    if share is not None:
        tied = p["jt_rejected_share_ties_rejected"]
        lines.append(
            f"  ({tied * 100:.1f} % with the cells where the field reads exactly 0, counted "
            "accepted above, counted rejected)"
        )
    s = r["sim_check"]
    if s is not None:
        for grp, label in (("rejected", "rejected (J_T minus J_P)"), ("accepted", "from J_FA")):
            v = s[grp]
            fails = ", ".join(f"{k} {n}" for k, n in v["failures"].items())
            lines.append(
                f"  simulated, {label}: {v['land']} of {v['jumps']} land, {v['fail']} fail "
                f"({v['optimal']} optimal)" + (f": {fails}" if fails else "")
            )
        lines.append(f"  (seed {s['seed']}, solver max_iter {s['solver_max_iter']} as the dataset)")
    for problem in r["problems"]:
        lines.append(f"  SELF-CHECK FAILED: {problem}")
    m = r["machine"]
    lines.append(f"  machine: {m['cpu']} ({m['cores']} cores), {m['date_utc']} UTC")
    return "\n".join(lines)
