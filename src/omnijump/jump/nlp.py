"""The jump optimisation's NLP assembled from its stages, with the derivatives each solver reads.

The problem's Lagrangian is a sum over stages of functions of w_k = (x_k, u_k) alone, plus the
step constraints' x_{k+1}, which enter linearly. Its Hessian is therefore block diagonal, one
block per stage, and its constraint Jacobian block bidiagonal: both are assembled here from
the stage kinds' own derivatives (``StageFunctions``) instead of being derived by CasADi
from the whole problem. The solver gets them through nlpsol's function cache under the names
and signatures it asks for (``nlp_f``, ``nlp_g``, ``nlp_grad_f``, ``nlp_jac_g``,
``nlp_hess_l``; IPOPT and FATROP differ in what the last two return).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from omnijump.geometry import FloatArray
from omnijump.jump.layout import STAGE_NX, StageLayout
from omnijump.jump.stages import StageFunctions, StageKind
from omnijump.robot.model import N_JOINTS

# Function -> the implementation to call (itself, or its compiled twin).
Implementation = Callable[[ca.Function], ca.Function]


@dataclass(frozen=True)
class StageNlp:
    """The NLP of the stage-form problem and the functions each solver is given."""

    nlp: dict[str, Any]  # for nlpsol: x, p, f, g (MX)
    g_lb: FloatArray
    g_ub: FloatArray
    equality: list[bool]
    functions: dict[str, dict[str, ca.Function]]  # solver -> nlpsol's cache


def assemble(
    stages: StageLayout,
    kinds: list[StageKind],
    fns: dict[StageKind, StageFunctions],
    implementation: Implementation,
) -> StageNlp:
    """The NLP over ``stages`` whose stage k is of kind ``kinds[k]``.

    The parameter vector: terrain (4), friction (1), CoM references (3 per knot), yaw
    references (1 per knot), joint references (12 per knot), the stance's feet (12).
    """
    N = stages.n_knots
    starts = [min(e.start for e in stages.entries if e.stage == k) for k in range(N)]
    nx = stages.size
    n_p = 5 + N * (3 + 1 + N_JOINTS) + 12
    x = ca.MX.sym("x", nx)
    p = ca.MX.sym("p", n_p)
    lam_f = ca.MX.sym("lam_f")
    rows = [(fns[kind].n_next + fns[kind].n_g) for kind in kinds]
    ng = int(sum(rows))
    lam_g = ca.MX.sym("lam_g", ng)

    def w_of(k: int) -> Any:
        return x[starts[k] : (starts[k + 1] if k + 1 < N else nx)]

    def p_of(k: int) -> Any:
        com = 5 + 3 * k
        yaw = 5 + 3 * N + k
        joints = 5 + 4 * N + N_JOINTS * k
        feet = n_p - 12
        return ca.vertcat(
            p[0:5], p[feet:n_p], p[com : com + 3], p[yaw], p[joints : joints + N_JOINTS]
        )

    def next_state(k: int) -> Any:
        return x[starts[k + 1] : starts[k + 1] + STAGE_NX]

    row0 = np.concatenate([[0], np.cumsum(rows)]).astype(int)

    def build(impl: Implementation) -> dict[str, Any]:
        """f, g, gradients, Jacobian and Hessian blocks with the stage functions ``impl``."""
        cost, g_parts, grads, jac_blocks, hess_blocks, lgrads = 0, [], [], [], [], []
        for k, kind in enumerate(kinds):
            fn = fns[kind]
            w, pk = w_of(k), p_of(k)
            F, G, c = impl(fn.eval)(w, pk)
            cost += c
            dF, dG = impl(fn.jac)(w, pk)
            _, dcost = impl(fn.grad)(w, pk)
            lamF = lam_g[row0[k] : row0[k] + fn.n_next]
            lamG = lam_g[row0[k] + fn.n_next : row0[k + 1]]
            dL, d2L = impl(fn.hess)(w, pk, lam_f, lamF, lamG)
            if fn.n_next:
                g_parts += [next_state(k) - F, G]
                jac_blocks.append(ca.vertcat(-dF, dG))
            else:
                g_parts.append(G)
                jac_blocks.append(dG)
            grads.append(dcost)
            hess_blocks.append(d2L)
            # x_k enters the previous step constraint as +x_k: its multiplier adds to dL/dx_k.
            if k > 0:
                prev = kinds[k - 1]
                lam_prev = lam_g[row0[k - 1] : row0[k - 1] + fns[prev].n_next]
                dL = dL + ca.vertcat(lam_prev, ca.MX.zeros(fn.n_w - STAGE_NX))
            lgrads.append(dL)
        identity = _step_identity(ng, nx, starts, kinds, fns, row0)
        return {
            "f": cost,
            "g": ca.vertcat(*g_parts),
            "grad_f": ca.vertcat(*grads),
            "jac_g": ca.diagcat(*jac_blocks) + identity,
            "grad_l": ca.vertcat(*lgrads),
            "hess_l": ca.diagcat(*hess_blocks),
        }

    interpreted = build(lambda f: f)
    fast = build(implementation)
    nlp = {"x": x, "p": p, "f": interpreted["f"], "g": interpreted["g"]}

    def fn(name: str, ins: list[Any], outs: list[Any], names_in: list[str], names_out: list[str]):
        return ca.Function(name, ins, outs, names_in, names_out)

    xp, xpl = [x, p], [x, p, lam_f, lam_g]
    common = {
        "nlp_f": fn("nlp_f", xp, [fast["f"]], ["x", "p"], ["f"]),
        "nlp_g": fn("nlp_g", xp, [fast["g"]], ["x", "p"], ["g"]),
        "nlp_jac_g": fn("nlp_jac_g", xp, [fast["g"], fast["jac_g"]], ["x", "p"], ["g", "jac_g_x"]),
    }
    lam_names = ["x", "p", "lam_f", "lam_g"]
    functions = {
        "fatrop": common
        | {
            "nlp_grad_f": fn("nlp_grad_f", xp, [fast["grad_f"]], ["x", "p"], ["grad_f_x"]),
            "nlp_hess_l": fn(
                "nlp_hess_l",
                xpl,
                [fast["grad_l"], fast["hess_l"]],
                lam_names,
                ["grad_gamma_x", "hess_gamma_x_x"],
            ),
        },
        "ipopt": common
        | {
            "nlp_grad_f": fn(
                "nlp_grad_f", xp, [fast["f"], fast["grad_f"]], ["x", "p"], ["f", "grad_f_x"]
            ),
            "nlp_hess_l": fn(
                "nlp_hess_l", xpl, [ca.triu(fast["hess_l"])], lam_names, ["triu_hess_gamma_x_x"]
            ),
        },
    }
    g_lb, g_ub = [], []
    for kind in kinds:
        f_k = fns[kind]
        g_lb += [np.zeros(f_k.n_next), f_k.g_lb]
        g_ub += [np.zeros(f_k.n_next), f_k.g_ub]
    lb, ub = np.concatenate(g_lb), np.concatenate(g_ub)
    return StageNlp(
        nlp=nlp,
        g_lb=lb,
        g_ub=ub,
        equality=[bool(v) for v in lb == ub],
        functions=functions,
    )


def _step_identity(
    ng: int,
    nx: int,
    starts: list[int],
    kinds: list[StageKind],
    fns: dict[StageKind, StageFunctions],
    row0: FloatArray,
) -> ca.DM:
    """The +I of each step constraint x_{k+1} - F_k on x_{k+1}'s columns."""
    rows: list[int] = []
    cols: list[int] = []
    for k, kind in enumerate(kinds):
        n = fns[kind].n_next
        rows += [int(row0[k]) + i for i in range(n)]
        cols += [starts[k + 1] + i for i in range(n)] if n else []
    sp = ca.Sparsity.triplet(ng, nx, rows, cols)
    return ca.DM(sp, 1.0)
