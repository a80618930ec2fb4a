"""Does the margin predict success? Single jumps of ``bench robustness`` by their planned margin.

The unit is one attempted jump: the per-jump reports (``details``) of a trial list the jumps
it attempted, each with whether it landed. A ``fast`` trial stops at its first failed jump,
a ``full`` one at its first failed walk or jump, so the jumps after it were never tried and
are not counted (neither as failures nor as landings); a trial with no plan has none.

The margin is the trial's ``gamma_sigma`` entry of the jump: the signed distance, in sigmas
of the selector's `NoiseScale`, of the planned jump to the boundary of J_FA (negative:
outside). It is that for every selection method: `JumpSelector` evaluates J_FA at the point
whatever method chose it (the J_T centre, a restricted PIA, a random draw), and so does the
planner for the mirror image it may keep instead. What the run's take-off noise was is the
summary's ``noise``; the margin's sigma is the metric's, whatever the run drew.

Success rates per bin come with 95 % Wilson intervals; whether success rises with the margin
is reported as data: Kendall's tau-b of margin against outcome with its one-sided p-value,
and whether the bins' rates are non-decreasing (as points, and within their intervals).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from omnijump.errors import InvalidInputError
from omnijump.files import atomic_write

MARGIN_FIELD = "gamma_sigma"  # the trial line's list of planned margins, one per jump
# Bin edges (sigmas): below the first, between neighbours, from the last up. Half a sigma
# apart where the margins of planned jumps mostly lie (the PIA's on the example scenes:
# 0.3 to 1.7), wider above, where few jumps are.
MARGIN_EDGES_SIGMA = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0)


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a success rate (sound at 0 % and 100 % too)."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


@dataclass(frozen=True)
class JumpOutcome:
    """One attempted jump: its planned J_FA margin and whether it landed."""

    margin_sigma: float
    landed: bool


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def attempted_jumps(row: dict[str, Any]) -> tuple[list[JumpOutcome], int]:
    """The jumps trial ``row`` attempted, each with its margin; and how many of its attempted
    jumps had no usable margin (or a malformed report), left out of the outcomes."""
    details, margins = row.get("details"), row.get(MARGIN_FIELD)
    if not isinstance(details, list):
        return [], 0  # no plan: nothing attempted
    margins = margins if isinstance(margins, list) else []
    out: list[JumpOutcome] = []
    seen: set[int] = set()
    unusable = 0
    for d in details:
        k = d.get("index") if isinstance(d, dict) else None
        ok = d.get("ok") if isinstance(d, dict) else None
        if type(k) is not int or k in seen or not isinstance(ok, bool):
            unusable += 1
            continue
        seen.add(k)
        if not (0 <= k < len(margins) and _is_number(margins[k])):
            unusable += 1
            continue
        out.append(JumpOutcome(float(margins[k]), ok))
    return out, unusable


def _bin_label(lo: float, hi: float) -> str:
    if math.isinf(lo):
        return f"<{hi:g}"
    return f">={lo:g}" if math.isinf(hi) else f"{lo:g}-{hi:g}"


def _bins(jumps: list[JumpOutcome], edges: tuple[float, ...]) -> list[dict[str, Any]]:
    bounds = [-math.inf, *edges, math.inf]
    out = []
    for lo, hi in itertools.pairwise(bounds):
        mine = [j for j in jumps if lo <= j.margin_sigma < hi]
        n, k = len(mine), sum(j.landed for j in mine)
        ci = wilson_interval(k, n)
        out.append(
            {
                "label": _bin_label(lo, hi),
                "lo_sigma": None if math.isinf(lo) else lo,  # JSON has no infinity
                "hi_sigma": None if math.isinf(hi) else hi,
                "jumps": n,
                "landed": k,
                "empty": n == 0,
                "rate": round(k / n, 4) if n else None,
                "ci95": [round(ci[0], 4), round(ci[1], 4)] if n else None,
            }
        )
    return out


def _trend(jumps: list[JumpOutcome], bins: list[dict[str, Any]]) -> dict[str, Any]:
    """Whether success rises with the margin, as figures: a rank correlation over the jumps
    and the order of the non-empty bins' rates."""
    full = [b for b in bins if not b["empty"]]
    # A later bin whose whole interval lies below an earlier one's: a fall the data show.
    drops = [
        [a["label"], b["label"]]
        for i, a in enumerate(full)
        for b in full[i + 1 :]
        if b["ci95"][1] < a["ci95"][0]
    ]
    rates = [b["rate"] for b in full]
    ordered = len(full) >= 2
    out: dict[str, Any] = {
        "kendall_tau_b": None,
        "p_value": None,  # one-sided: H1 success rises with the margin
        "note": None,
        "rates_non_decreasing": all(a <= b for a, b in itertools.pairwise(rates))
        if ordered
        else None,
        "non_decreasing_within_ci": not drops if ordered else None,
        "significant_drops": drops,
    }
    if len(jumps) < 2 or len({j.landed for j in jumps}) < 2:
        out["note"] = "no rank correlation: every attempted jump ended alike (or under two)"
    elif len({j.margin_sigma for j in jumps}) < 2:
        out["note"] = "no rank correlation: every attempted jump had the same margin"
    else:
        from scipy.stats import kendalltau

        # tau-b: the outcome is binary and margins repeat (a fixed plan's every trial).
        r = kendalltau(
            [j.margin_sigma for j in jumps], [int(j.landed) for j in jumps], alternative="greater"
        )
        out["kendall_tau_b"] = round(float(r.statistic), 4)
        out["p_value"] = float(f"{float(r.pvalue):.4g}")
    return out


def by_margin(
    rows: list[dict[str, Any]], edges: tuple[float, ...] = MARGIN_EDGES_SIGMA
) -> dict[str, Any]:
    """Success of the attempted jumps of ``rows`` (trial lines) in bins of planned margin."""
    if list(edges) != sorted(set(edges)) or not all(math.isfinite(e) for e in edges):
        raise InvalidInputError("edges", edges, "finite, strictly increasing bin edges")
    jumps: list[JumpOutcome] = []
    unusable = 0
    for row in rows:
        mine, bad = attempted_jumps(row)
        jumps += mine
        unusable += bad
    bins = _bins(jumps, edges)
    return {
        "unit": "attempted jump",
        "margin_field": MARGIN_FIELD,
        "margin": "planned jump's signed distance to the boundary of J_FA, sigmas",
        "jumps": len(jumps),
        "landed": sum(j.landed for j in jumps),
        "jumps_without_margin": unusable,
        "edges_sigma": list(edges),
        "bins": bins,
        "trend": _trend(jumps, bins),
    }


def format_margin(m: dict[str, Any]) -> list[str]:
    """The table's lines, indented to sit under `format_robustness`'s."""
    lines = [
        f"  single jumps by margin ({m['margin_field']}: planned J_FA signed distance, "
        f"sigmas): {m['jumps']} attempted, {m['landed']} landed"
        + (f", {m['jumps_without_margin']} without a margin" if m["jumps_without_margin"] else ""),
        "      margin landed/jumps  rate [95 % interval]",
    ]
    for b in m["bins"]:
        if b["empty"]:
            lines.append(f"    {b['label']:>8s}       empty")
            continue
        lo, hi = b["ci95"]
        count = f"{b['landed']:4d}/{b['jumps']:<4d}"
        lines.append(
            f"    {b['label']:>8s} {count} {b['rate'] * 100:5.1f} % "
            f"[{lo * 100:5.1f}, {hi * 100:5.1f}]"
        )
    t = m["trend"]
    if t["kendall_tau_b"] is None:
        corr = t["note"]
    else:
        corr = f"Kendall tau-b {t['kendall_tau_b']:+.3f}, one-sided p {t['p_value']:.3g}"

    def yes_no(v: bool | None) -> str:
        return "n/a" if v is None else ("yes" if v else "no")

    drops = ", ".join(f"{a} > {b}" for a, b in t["significant_drops"])
    lines.append(
        f"    trend: {corr}; bin rates non-decreasing: {yes_no(t['rates_non_decreasing'])}, "
        f"within their intervals: {yes_no(t['non_decreasing_within_ci'])}"
        + (f" (falls: {drops})" if drops else "")
    )
    return lines


def plot_margin(m: dict[str, Any], out_path: Path) -> Path:
    """Success rate of single jumps per margin bin, with its 95 % interval; empty bins
    marked so."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    bins = m["bins"]
    fig, ax = plt.subplots(figsize=(1.5 + 0.8 * len(bins), 3.6))
    for i, b in enumerate(bins):
        if b["empty"]:
            ax.text(i, 2, "empty", ha="center", va="bottom", fontsize=7, color="0.5")
            continue
        p, (lo, hi) = b["rate"], b["ci95"]
        ax.errorbar(
            [i], [100 * p], yerr=[[100 * (p - lo)], [100 * (hi - p)]], fmt="o", color="C0",
            capsize=3,
        )  # fmt: skip
        ax.text(i, 100 * hi + 1.5, f"n={b['jumps']}", ha="center", fontsize=7)
    ax.set_xticks(range(len(bins)), [b["label"] for b in bins])
    ax.set_xlim(-0.5, len(bins) - 0.5)
    ax.set_xlabel(f"planned J_FA margin {m['margin_field']} (sigmas)")
    ax.set_ylabel("jumps landed (%)")
    ax.set_ylim(0, 110)
    t = m["trend"]
    corr = (
        "" if t["kendall_tau_b"] is None
        else f", Kendall tau-b {t['kendall_tau_b']:+.2f} (p {t['p_value']:.2g})"
    )  # fmt: skip
    ax.set_title(f"{m['jumps']} attempted jumps (95 % Wilson intervals){corr}", fontsize=9)
    fig.tight_layout()
    atomic_write(out_path, lambda tmp: fig.savefig(tmp, dpi=120))
    plt.close(fig)
    return out_path.resolve()
