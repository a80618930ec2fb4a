"""``omnijump bench robustness``: how often plans succeed under process noise, by method.

The paper's claim (Section IV-C), measured: jumps at the PIA of J_FA survive the variability
of their take-off better than any feasible jump (``random-feasible``) or the centre of the
collision-free set (``terrain-centre``), and planners restricted to ``sagittal`` (facing the
edge) or ``frontal`` (side-on) jumps fail on terrain that needs omnidirectional ones.

Each trial of a scene draws the take-off displacements once (the same draws for every
method: common random numbers make the comparison sharper). ``fast`` mode places the robot
standing at each planned take-off moved by its draw and runs the jump (re-optimised from the
actual state, judged on the scene); a trial succeeds when every jump of the plan lands.
``full`` mode executes the whole plan (walking there, so the walking error adds to the draw)
and succeeds when the robot reaches the goal. A method without a plan on a scene fails all
its trials there ("no plan").

Results go to ``OUT/results.jsonl`` one trial per line as they finish, so an interrupted run
resumes where it stopped, and `summarise_folder` summarises what a folder holds without
running a trial; trials run in parallel processes, which end with the run. One run
at a time writes a folder (``OUT/.lock``); a resumed run counts each (scene, method, trial)
once, whatever duplicate, cut or foreign lines the file holds. Every input (the scenes
included) is checked before the folder is created.
"""

from __future__ import annotations

import functools
import json
import math
import os
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from omnijump.bench.common import failure_kind, machine_info
from omnijump.bench.margin import by_margin, format_margin, wilson_interval
from omnijump.errors import InvalidInputError, check_count, check_seed
from omnijump.execute import PlanExecutor
from omnijump.files import atomic_write, atomic_write_text, check_output_path
from omnijump.jobs import completed, lock_folder, worker_pool
from omnijump.plan import (
    JumpSegment,
    PlanOptions,
    PlanSettings,
    SelectionMethod,
    plan_scene,
    terrain_of,
)
from omnijump.plan.plan import plan_from_dict
from omnijump.progress import Progress
from omnijump.robot import Robot, load_robot
from omnijump.robust import JumpSelector
from omnijump.sim import Perturbation, draw_perturbation
from omnijump.terrain import Scene, Terrain, load_scene

METHODS = ("pia", "random-feasible", "terrain-centre", "sagittal", "frontal")
MODES = ("fast", "full")
RESULTS_FILE = "results.jsonl"
# The most trials per scene and method one run may ask for (1,000 times the default): each
# is a line of the results file and a row held in memory while summarising.
MAX_TRIALS = 100_000
IN_FLIGHT_PER_WORKER = 2  # trials submitted ahead per worker


def default_scenes() -> list[Path]:
    """The demo course (shipped), and the repository's example scenes where they are found."""
    course = Path(str(resources.files("omnijump") / "data" / "demo_course.yaml"))
    here = [Path("scenes") / n for n in ("lateral-jump.yaml", "rotational-jump.yaml")]
    return [course, *(p for p in here if p.is_file())]


@dataclass(frozen=True)
class RobustnessConfig:
    scenes: tuple[str, ...]
    trials: int = 100
    seed: int = 0
    mode: str = "fast"
    noise_pos_m: float = 0.03
    noise_yaw_rad: float = math.radians(5.0)
    methods: tuple[str, ...] = METHODS
    # The whole trial's ground friction and each motor's strength, relative changes (the
    # "typical" noise of `Perturbation.typical` is 0.10 and 0.05): what the plan cannot know,
    # where a take-off displacement is re-optimised away at take-off.
    noise_friction_frac: float = 0.0
    noise_motor_frac: float = 0.0

    def __post_init__(self) -> None:
        check_count("trials", self.trials, 1, MAX_TRIALS)
        check_seed(self.seed)
        if self.mode not in MODES:
            raise InvalidInputError("mode", self.mode, " or ".join(MODES))
        for m in self.methods:
            if m not in METHODS:
                raise InvalidInputError("methods", m, f"one of {', '.join(METHODS)}")
        if not self.scenes:
            raise InvalidInputError("scenes", self.scenes, "at least one scene")
        self.perturbation(seed=0)  # checks the noise's standard deviations

    def perturbation(self, seed: int) -> Perturbation:
        """What a trial draws: the take-off displacement (x and y alike) and yaw, the ground's
        friction and the motors' strength."""
        return Perturbation(
            pos_x_m=self.noise_pos_m, pos_y_m=self.noise_pos_m, yaw_rad=self.noise_yaw_rad,
            friction_frac=self.noise_friction_frac, motor_strength_frac=self.noise_motor_frac,
            seed=seed,
        )  # fmt: skip

    def noise_dict(self) -> dict[str, float]:
        """The noise as summaries report it (friction and motors only where drawn, as in the
        summaries of runs made before they could be)."""
        out = {"pos_m": self.noise_pos_m, "yaw_rad": round(self.noise_yaw_rad, 5)}
        if self.noise_friction_frac or self.noise_motor_frac:
            out |= {"friction_frac": self.noise_friction_frac, "motor_frac": self.noise_motor_frac}
        return out


# ---------------------------------------------------------------------- one trial (worker)
@functools.cache
def _robot() -> Robot:
    return load_robot()


@functools.cache
def _executor(path: str) -> PlanExecutor:
    """Per process and scene: the scene's executor (its jump optimisation built once)."""
    return PlanExecutor(_robot(), load_scene(path))


class Planner:
    """The plans of a run, made once each in the calling process.

    A seeded plan is the same in any process, after any other plans; each search is bounded
    by RRT-Connect iterations per attempt (the time limit is a backstop), so a plan, or its
    absence, does not depend on the machine's load either: the same every run.
    """

    TIME_LIMIT_S = 60.0
    COARSE_ITERATIONS = 20_000

    def __init__(self, cfg: RobustnessConfig) -> None:
        self.cfg = cfg
        self._states: dict[int, tuple[Scene, Terrain, JumpSelector]] = {}
        self._plans: dict[tuple[int, str, int], tuple[dict[str, Any] | None, str]] = {}

    def _state(self, scene_index: int) -> tuple[Scene, Terrain, JumpSelector]:
        if scene_index not in self._states:
            scene = load_scene(self.cfg.scenes[scene_index])
            self._states[scene_index] = (scene, terrain_of(scene), JumpSelector())
        return self._states[scene_index]

    def scene_name(self, scene_index: int) -> str:
        return str(self._state(scene_index)[0].name)

    def plan(
        self, scene_index: int, method: str, plan_seed: int
    ) -> tuple[dict[str, Any] | None, str]:
        """(the plan as a dict, or None, and why there is none)."""
        key = (scene_index, method, plan_seed)
        if key not in self._plans:
            scene, terrain, selector = self._state(scene_index)
            # The benchmark's methods are the planner's selection methods, one for one.
            settings = PlanSettings(
                SelectionMethod(method),
                seed=plan_seed,
                time_limit_s=self.TIME_LIMIT_S,
                coarse_iterations=self.COARSE_ITERATIONS,
            )
            result = plan_scene(scene, PlanOptions(settings), terrain=terrain, selector=selector)
            plan = None if result.plan is None else result.plan.to_dict()
            self._plans[key] = (plan, result.reason)
        return self._plans[key]


def plan_seed_of(method: str, trial: int) -> int:
    """random-feasible draws its jumps anew each trial; the other methods' plans are fixed."""
    return trial if method == "random-feasible" else 0


def run_trial(
    cfg: RobustnessConfig,
    scene_index: int,
    method: str,
    trial: int,
    scene_name: str,
    plan_dict: dict[str, Any] | None,
    no_plan_reason: str,
) -> dict[str, Any]:
    """One trial of a method's plan (made by `Planner`) under its noise draws."""

    t0 = time.perf_counter()
    path = cfg.scenes[scene_index]
    # Noise depends on (seed, scene, trial) only: every method meets the same draws.
    noise_seed = (cfg.seed * 1000 + scene_index) * 100_000 + trial
    row: dict[str, Any] = {
        "scene": scene_name,
        "scene_index": scene_index,
        "method": method,
        "trial": trial,
    }
    if plan_dict is None:
        return row | {
            "success": False,
            "failure_reason": f"no plan: {no_plan_reason}",
            "jumps": 0,
            "jumps_ok": 0,
            "wall_time_s": time.perf_counter() - t0,
        }
    plan = plan_from_dict(plan_dict)
    perturbation = cfg.perturbation(noise_seed)
    executor = _executor(path)
    if cfg.mode == "full":
        run = executor.execute(plan, perturbation)
        ok, reason, jumps_ok = run.success, run.failure_reason, run.jumps_ok
        details = [j.to_dict() for j in run.jumps]
    else:
        # The same stream as the full mode's, so both modes meet the same displacements,
        # friction and motors.
        draw = draw_perturbation(perturbation, plan.jumps, velocity=False)
        ok, reason, jumps_ok, details = True, None, 0, []
        for k, seg in enumerate(s for s in plan.segments if isinstance(s, JumpSegment)):
            report = executor.execute_jump(
                seg, draw.takeoff_offset(k), friction_scale=draw.friction_scale,
                motor_scale=np.asarray(draw.motor_scale), index=k,
            )  # fmt: skip
            details.append(report.to_dict())
            if not report.ok:
                ok, reason = False, report.failure_reason
                break
            jumps_ok += 1
    return row | {
        "success": bool(ok),
        "failure_reason": reason,
        "jumps": plan.jumps,
        "jumps_ok": jumps_ok,
        "gamma_sigma": [s.gamma_sigma for s in plan.segments if isinstance(s, JumpSegment)],
        "details": details,
        "wall_time_s": time.perf_counter() - t0,
    }


# ---------------------------------------------------------------------- the run
Key = tuple[int, str, int]  # (scene index, method, trial): what identifies a trial


def _trial_key(row: Any, cfg: RobustnessConfig) -> Key | None:
    """The key of a well-formed trial line of this run's settings, else None."""
    if not isinstance(row, dict):
        return None
    s, m, t = row.get("scene_index"), row.get("method"), row.get("trial")
    if not (type(s) is int and 0 <= s < len(cfg.scenes) and m in cfg.methods):
        return None
    if not (type(t) is int and 0 <= t < cfg.trials):
        return None
    reason = row.get("failure_reason")
    if not (isinstance(row.get("success"), bool) and isinstance(row.get("scene"), str)):
        return None
    return (s, str(m), t) if reason is None or isinstance(reason, str) else None


def _load_done(out: Path, cfg: RobustnessConfig) -> list[dict[str, Any]]:
    """The trials ``out`` holds for these settings, each (scene, method, trial) once.

    A duplicate line (two runs that wrote one file before the lock, a copy pasted twice)
    counts once, the first; a cut line (a kill in mid-write) or any other line that is not
    a trial of these settings is dropped, and that trial runs again.
    """
    path = out / RESULTS_FILE
    if not path.exists():
        return []
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidInputError("out", str(path), f"a readable results file ({exc})") from None
    if not any(line.strip() for line in lines[1:]):
        return []  # no trial yet (a run stopped while planning): nothing to resume or keep
    try:
        header = json.loads(lines[0])
    except json.JSONDecodeError:
        header = None
    if not isinstance(header, dict) or not _same_settings(header.get("config"), cfg):
        raise InvalidInputError(
            "out", str(out), "a new folder, or the settings of the run it holds (to resume)"
        )
    rows: dict[Key, dict[str, Any]] = {}
    for line in lines[1:]:
        try:
            row = json.loads(line)
        except (json.JSONDecodeError, RecursionError):
            continue
        key = _trial_key(row, cfg)
        if key is not None and key not in rows:
            rows[key] = row
    return list(rows.values())


# Settings added after runs were made: left out of a file's header while zero, so that the
# folders of those runs (which drew none of them) still resume and summarise.
_ZERO_UNLESS_SET = ("noise_friction_frac", "noise_motor_frac")


def _without_unset(settings: dict[str, Any]) -> dict[str, Any]:
    """``settings`` less the zeros of `_ZERO_UNLESS_SET`."""
    return {k: v for k, v in settings.items() if not (k in _ZERO_UNLESS_SET and v == 0.0)}


def _config_dict(cfg: RobustnessConfig) -> dict[str, Any]:
    """The settings as JSON gives them back (tuples as lists), to compare with a file's."""
    return _without_unset(json.loads(json.dumps(asdict(cfg))))


def _same_settings(header: Any, cfg: RobustnessConfig) -> bool:
    """Whether a results file's settings are ``cfg``'s (a zero of `_ZERO_UNLESS_SET` written
    out counts as left out)."""
    return isinstance(header, dict) and _without_unset(header) == _config_dict(cfg)


def bench_robustness(
    cfg: RobustnessConfig,
    out: Path,
    *,
    workers: int | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run (or resume) every (scene, method, trial) and summarise the success rates.

    Every input is checked (every scene loaded) before ``out`` is created, and ``out`` is
    locked for the run: a second run on it is refused (`omnijump.jobs.FolderBusyError`).
    """
    if workers is not None:
        check_count("workers", workers, 1)
    check_output_path(out, "out", folder=True)
    planner = Planner(cfg)
    for s in range(len(cfg.scenes)):
        planner.scene_name(s)  # loads the scene: a bad one is refused here
    out.mkdir(parents=True, exist_ok=True)
    with lock_folder(out):
        return _run(cfg, out, planner, workers, progress)


def _run(
    cfg: RobustnessConfig, out: Path, planner: Planner, workers: int | None, progress: bool
) -> dict[str, Any]:
    done = _load_done(out, cfg)
    path = out / RESULTS_FILE
    # The settings, then the trials kept (no cut, duplicate or foreign line), replaced whole.
    atomic_write_text(
        path,
        json.dumps({"config": _config_dict(cfg)})
        + "\n"
        + "".join(json.dumps(r) + "\n" for r in done),
    )
    have = {(r["scene_index"], r["method"], r["trial"]) for r in done}

    def todo() -> Iterator[Key]:
        for s in range(len(cfg.scenes)):
            for m in cfg.methods:
                for t in range(cfg.trials):
                    if (s, m, t) not in have:
                        yield (s, m, t)

    total = len(cfg.scenes) * len(cfg.methods) * cfg.trials
    n_todo = total - len(done)
    bar = Progress(total, "trials", progress, initial=len(done))
    rows = list(done)
    n_workers = workers if workers is not None else max(1, min(n_todo, os.cpu_count() or 1))
    started = time.perf_counter()
    needed = sorted({(s, m, plan_seed_of(m, t)) for s, m, t in todo()})
    plan_bar = Progress(len(needed), "plans", progress)
    for k, (s, m, ps) in enumerate(needed):
        planner.plan(s, m, ps)
        plan_bar.step(k + 1)
    plan_bar.close()
    jobs = (
        (cfg, s, m, t, planner.scene_name(s), *planner.plan(s, m, plan_seed_of(m, t)))
        for s, m, t in todo()
    )

    def record(row: dict[str, Any]) -> None:
        rows.append(row)
        sink.write(json.dumps(row) + "\n")
        sink.flush()
        bar.step(len(rows))

    with path.open("a") as sink:
        if n_workers <= 1:
            for job in jobs:
                record(run_trial(*job))
        else:
            with worker_pool(min(n_workers, n_todo)) as pool:
                for row in completed(pool, run_trial, jobs, IN_FLIGHT_PER_WORKER * n_workers):
                    record(row)
    bar.close()
    return summarise(cfg, rows) | {
        "wall_time_s": round(time.perf_counter() - started, 1),
        "machine": machine_info(),
    }


def summarise(cfg: RobustnessConfig, rows: list[dict[str, Any]]) -> dict[str, Any]:
    per_method: dict[str, dict[str, Any]] = {}
    per_scene: dict[str, dict[str, Any]] = {}
    # A scene by the name its trials give it (a scene file's own), for every method: a
    # method with no trial there yet (a run still going) is listed under the same name.
    names = {r["scene_index"]: r["scene"] for r in rows}
    for m in cfg.methods:
        mine = [r for r in rows if r["method"] == m]
        k = sum(r["success"] for r in mine)
        lo, hi = wilson_interval(k, len(mine))
        per_method[m] = {"successes": k, "trials": len(mine), "ci95": [round(lo, 4), round(hi, 4)]}
        for s, name in enumerate(cfg.scenes):
            here = [r for r in mine if r["scene_index"] == s]
            ks = sum(r["success"] for r in here)
            lo_s, hi_s = wilson_interval(ks, len(here))
            reasons: dict[str, int] = {}
            for r in here:
                if not r["success"]:
                    key = failure_kind(r["failure_reason"] or "")
                    reasons[key] = reasons.get(key, 0) + 1
            scene_name = names.get(s, Path(name).stem)
            per_scene.setdefault(scene_name, {})[m] = {
                "successes": ks,
                "trials": len(here),
                "ci95": [round(lo_s, 4), round(hi_s, 4)],
                "failures": reasons,
                "stepped_back": sum(_stepped_back(r) for r in here),
            }
    return {
        "mode": cfg.mode,
        "trials": cfg.trials,
        "seed": cfg.seed,
        "noise": cfg.noise_dict(),
        "scenes": [str(s) for s in cfg.scenes],
        "per_scene": per_scene,
        "per_method": per_method,
        "success_rate": {
            m: round(v["successes"] / v["trials"], 4) if v["trials"] else None
            for m, v in per_method.items()
        },
        # Single jumps against their planned margin, all methods and scenes pooled: the
        # margin, not the method, is what should predict a landing (`bench.margin`).
        "by_margin": by_margin(rows),
    }


def summarise_folder(out: Path) -> dict[str, Any]:
    """The summary of the trials folder ``out`` holds, under the settings its results file
    names; no trial runs, nothing is written or locked (a running run's folder reads too)."""
    path = out / RESULTS_FILE
    if not path.is_file():
        raise InvalidInputError("out", str(out), f"a folder holding a {RESULTS_FILE}")
    try:
        with path.open() as f:
            header = json.loads(f.readline())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError):
        header = None
    config = header.get("config") if isinstance(header, dict) else None
    cfg = None
    if isinstance(config, dict):
        # JSON gave the tuples back as lists; the values are checked by the config itself.
        fields: dict[str, Any] = {
            k: tuple(v) if isinstance(v, list) else v for k, v in config.items()
        }
        try:
            cfg = RobustnessConfig(**fields)
        except (TypeError, ValueError):  # unknown or missing keys, values out of range
            cfg = None
    if cfg is None:
        raise InvalidInputError(
            "out", str(path), "a results file whose first line holds a run's settings"
        )
    rows = _load_done(out, cfg)
    if not rows:
        raise InvalidInputError("out", str(path), "a results file holding at least one trial")
    return summarise(cfg, rows)


def _stepped_back(row: dict[str, Any]) -> bool:
    """Whether a trial's robot stepped back onto a planned take-off (its jump from where the
    noise put it could not be solved); trials run before this was recorded did not."""
    return any(
        d.get("reoptimisation", {}).get("stepped_back", False) for d in row.get("details", [])
    )


def noise_words(noise: dict[str, float]) -> str:
    """A summary's noise in words: "3 cm / 5 deg", with friction and motors where drawn."""
    words = f"{noise['pos_m'] * 100:.0f} cm / {math.degrees(noise['yaw_rad']):.0f} deg"
    if "friction_frac" in noise:
        words += (
            f" / friction {noise['friction_frac'] * 100:.0f} %"
            f" / motors {noise['motor_frac'] * 100:.0f} %"
        )
    return words


def format_robustness(r: dict[str, Any]) -> str:
    lines = [
        f"robustness, {r['mode']} mode, {r['trials']} trials per scene and method, noise "
        f"{noise_words(r['noise'])}:"
    ]
    for scene, methods in r["per_scene"].items():
        lines.append(f"  {scene}:")
        for m, v in methods.items():
            lo, hi = v["ci95"]
            fails = ", ".join(f"{k} {n}" for k, n in v["failures"].items())
            back = v.get("stepped_back", 0)
            lines.append(
                f"    {m:16s} {v['successes']:4d}/{v['trials']:<4d} "
                f"[{lo * 100:5.1f}, {hi * 100:5.1f}] %"
                + (f"  ({fails})" if fails else "")
                + (f"  [stepped back in {back}]" if back else "")
            )
    lines.append("  all scenes:")
    for m, v in r["per_method"].items():
        lo, hi = v["ci95"]
        count = f"{v['successes']:4d}/{v['trials']:<4d}"
        lines.append(f"    {m:16s} {count} [{lo * 100:5.1f}, {hi * 100:5.1f}] %")
    lines.append("  target: pia >= 95 % and clearly above random-feasible and terrain-centre")
    if "by_margin" in r:  # summaries made before it was added have none
        lines += format_margin(r["by_margin"])
    return "\n".join(lines)


def plot_robustness(r: dict[str, Any], out_path: Path) -> Path:
    """Success rate with its 95 % interval, per scene and method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    scenes = list(r["per_scene"])
    methods = list(r["per_method"])
    fig, ax = plt.subplots(figsize=(1.8 + 1.6 * len(scenes) * len(methods) / 3, 3.6))
    width = 0.8 / len(methods)
    for j, m in enumerate(methods):
        xs, ys, err = [], [], []
        for i, s in enumerate(scenes):
            v = r["per_scene"][s][m]
            p = v["successes"] / v["trials"] if v["trials"] else 0.0
            lo, hi = v["ci95"]
            xs.append(i + (j - (len(methods) - 1) / 2) * width)
            ys.append(100 * p)
            err.append([100 * (p - lo), 100 * (hi - p)])
        e = np.array(err).T
        ax.bar(xs, ys, width * 0.95, yerr=e, capsize=2, label=m)
    ax.set_xticks(range(len(scenes)), scenes)
    ax.set_ylabel("success rate (%)")
    ax.set_ylim(0, 105)
    ax.axhline(95, color="k", lw=0.6, ls="--")
    ax.set_title(
        f"{r['trials']} trials, {r['mode']} mode, noise {noise_words(r['noise'])} "
        "(95 % Wilson intervals)",
        fontsize=9,
    )
    ax.legend(fontsize=7, ncol=len(methods), loc="upper center", bbox_to_anchor=(0.5, -0.1))
    fig.tight_layout()
    atomic_write(out_path, lambda tmp: fig.savefig(tmp, dpi=120))
    plt.close(fig)
    return out_path.resolve()
