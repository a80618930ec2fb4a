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
    a = _Assembly(stages, kinds, fns)
    # The nlp itself (what nlpsol derives its structure and any function it is not given
    # from) calls the stage functions as built; the solver's functions call ``implementation``.
    interpreted = a.expressions(lambda f: f)
    fast = a.expressions(implementation)
    g_lb, g_ub = a.bounds()
    return StageNlp(
        nlp={"x": a.x, "p": a.p, "f": interpreted["f"], "g": interpreted["g"]},
        g_lb=g_lb,
        g_ub=g_ub,
        equality=[bool(v) for v in g_lb == g_ub],
        functions=a.solver_functions(fast),
    )


class _Assembly:
    """The symbols of the whole problem and the slices each stage reads."""

    def __init__(
        self, stages: StageLayout, kinds: list[StageKind], fns: dict[StageKind, StageFunctions]
    ) -> None:
        self.kinds, self.fns = kinds, fns
        self.N = stages.n_knots
        self.nx = stages.size
        self.starts = [min(e.start for e in stages.entries if e.stage == k) for k in range(self.N)]
        self.n_p = 5 + self.N * (3 + 1 + N_JOINTS) + 12
        rows = [fns[kind].n_next + fns[kind].n_g for kind in kinds]
        self.row0 = np.concatenate([[0], np.cumsum(rows)]).astype(int)
        self.ng = int(self.row0[-1])
        self.x = ca.MX.sym("x", self.nx)
        self.p = ca.MX.sym("p", self.n_p)
        self.lam_f = ca.MX.sym("lam_f")
        self.lam_g = ca.MX.sym("lam_g", self.ng)

    def w_of(self, k: int) -> Any:
        stop = self.starts[k + 1] if k + 1 < self.N else self.nx
        return self.x[self.starts[k] : stop]

    def p_of(self, k: int) -> Any:
        N, p = self.N, self.p
        com, yaw, joints = 5 + 3 * k, 5 + 3 * N + k, 5 + 4 * N + N_JOINTS * k
        feet = self.n_p - 12
        return ca.vertcat(
            p[0:5], p[feet : self.n_p], p[com : com + 3], p[yaw], p[joints : joints + N_JOINTS]
        )

    def lam_step(self, k: int) -> Any:
        """The multipliers of the step constraint from stage k."""
        return self.lam_g[self.row0[k] : self.row0[k] + self.fns[self.kinds[k]].n_next]

    def expressions(self, impl: Implementation) -> dict[str, Any]:
        """f, g, gradients, Jacobian and Hessian, from the stage functions ``impl``."""
        cost, g_parts, grads, jac_blocks, hess_blocks, lgrads = 0, [], [], [], [], []
        for k, kind in enumerate(self.kinds):
            fn = self.fns[kind]
            w, pk = self.w_of(k), self.p_of(k)
            F, G, c = impl(fn.eval)(w, pk)
            cost += c
            dF, dG = impl(fn.jac)(w, pk)
            _, dcost = impl(fn.grad)(w, pk)
            lamG = self.lam_g[self.row0[k] + fn.n_next : self.row0[k + 1]]
            dL, d2L = impl(fn.hess)(w, pk, self.lam_f, self.lam_step(k), lamG)
            if fn.n_next:
                next_state = self.x[self.starts[k + 1] : self.starts[k + 1] + STAGE_NX]
                g_parts += [next_state - F, G]
                jac_blocks.append(ca.vertcat(-dF, dG))
            else:
                g_parts.append(G)
                jac_blocks.append(dG)
            grads.append(dcost)
            hess_blocks.append(d2L)
            # x_k enters the previous step constraint as +x_k: its multiplier adds to dL/dx_k.
            if k > 0:
                dL = dL + ca.vertcat(self.lam_step(k - 1), ca.MX.zeros(fn.n_w - STAGE_NX))
            lgrads.append(dL)
        return {
            "f": cost,
            "g": ca.vertcat(*g_parts),
            "grad_f": ca.vertcat(*grads),
            "jac_g": ca.diagcat(*jac_blocks) + self.step_identity(),
            "grad_l": ca.vertcat(*lgrads),
            "hess_l": ca.diagcat(*hess_blocks),
        }

    def step_identity(self) -> ca.DM:
        """The +I of each step constraint x_{k+1} - F_k on x_{k+1}'s columns."""
        rows: list[int] = []
        cols: list[int] = []
        for k, kind in enumerate(self.kinds):
            n = self.fns[kind].n_next
            rows += [int(self.row0[k]) + i for i in range(n)]
            cols += [self.starts[k + 1] + i for i in range(n)]
        return ca.DM(ca.Sparsity.triplet(self.ng, self.nx, rows, cols), 1.0)

    def solver_functions(self, e: dict[str, Any]) -> dict[str, dict[str, ca.Function]]:
        """nlpsol's cache for each solver, under the names and signatures it asks for."""
        xp, xpl = [self.x, self.p], [self.x, self.p, self.lam_f, self.lam_g]
        n_xp, n_xpl = ["x", "p"], ["x", "p", "lam_f", "lam_g"]
        common = {
            "nlp_f": ca.Function("nlp_f", xp, [e["f"]], n_xp, ["f"]),
            "nlp_g": ca.Function("nlp_g", xp, [e["g"]], n_xp, ["g"]),
            "nlp_jac_g": ca.Function("nlp_jac_g", xp, [e["g"], e["jac_g"]], n_xp, ["g", "jac_g_x"]),
        }
        fatrop = {
            "nlp_grad_f": ca.Function("nlp_grad_f", xp, [e["grad_f"]], n_xp, ["grad_f_x"]),
            "nlp_hess_l": ca.Function(
                "nlp_hess_l",
                xpl,
                [e["grad_l"], e["hess_l"]],
                n_xpl,
                ["grad_gamma_x", "hess_gamma_x_x"],
            ),
        }
        ipopt = {
            "nlp_grad_f": ca.Function(
                "nlp_grad_f", xp, [e["f"], e["grad_f"]], n_xp, ["f", "grad_f_x"]
            ),
            "nlp_hess_l": ca.Function(
                "nlp_hess_l", xpl, [ca.triu(e["hess_l"])], n_xpl, ["triu_hess_gamma_x_x"]
            ),
        }
        return {"fatrop": common | fatrop, "ipopt": common | ipopt}

    def bounds(self) -> tuple[FloatArray, FloatArray]:
        """Step rows: 0 = 0; stage rows: their kind's bounds."""
        lb: list[FloatArray] = []
        ub: list[FloatArray] = []
        for kind in self.kinds:
            f = self.fns[kind]
            lb += [np.zeros(f.n_next), f.g_lb]
            ub += [np.zeros(f.n_next), f.g_ub]
        return np.concatenate(lb), np.concatenate(ub)
