"""J_P, the physically feasible set: the classifier's boundary as a signed distance field.

The PIA search asks, millions of times, "how many sigmas is this jump from the classifier's
boundary?". Asking the SVM directly would cost microseconds per point and still not give a
distance, so the distance is precomputed once per classifier: the decision function is
sampled on a regular grid over all five parameters, thresholded, and turned into a signed
distance (`grid.signed_distance`: exact distances to the zero crossings sampled along
the grid's edges) in each h_obs slice over the four free parameters, in
sigmas of process noise. A jump location fixes h_obs; the field for it blends the two
nearest slices linearly.

Sampling the decision function on the grid is one matrix product per slice, not an SVM query
per point: the RBF kernel of standardised features is a product of one factor per feature,
and the features split into groups that each depend on one grid axis (h, d_i, d_f) or on the
yaw pair (psi_i, psi_f), so
``D[h, d_i, d_f, (psi_i, psi_f)] = sum_s alpha_s A_s(h) B_s(d_i) C_s(d_f) E_s(psi_i, psi_f)``,
a (d_i d_f) x m times m x (psi_i psi_f) product (m support vectors). The tests check it
equals `JFC.decision` at every grid point.

The field is stored like the models (`omnijump.learn.modelfile`: arrays and JSON, no
pickle), quantised to 0.1 sigma in int8. Distances saturate at +12.7 sigma (far beyond any
margin a jump can have) and at -1 sigma outside: how far an infeasible jump is from the
boundary never matters, and the constant outside compresses to nothing. A classifier with
mirror-invariant features has a mirror-symmetric field, so only the psi_i >= 0 half is
stored (1.1 MB instead of 7). The file names the classifier it was built from by a hash of
its arrays; loading refuses a field built from another classifier or for other noise.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from omnijump.errors import InvalidInputError, ModelFileError, short_repr
from omnijump.geometry import FloatArray
from omnijump.jump.params import PARAM_NAMES
from omnijump.learn.jfc import JFC, STANCE_REJECTED, features
from omnijump.learn.modelfile import open_model, save_model_file
from omnijump.robust.grid import (
    Axis,
    Grid,
    NoiseScale,
    cell_box_max_and_centre,
    cell_max,
    max_pyramid,
    signed_distance,
)
from omnijump.robust.kernels import PackedPyramid, pack_pyramid

KIND = "omnijump_jfc_distance_field"
VERSION = 1
QUANTUM_SIGMA = 0.1  # int8 steps: +-12.7 sigma
OUTSIDE_SIGMA = 1.0  # distances outside J_P are stored down to -1 sigma only
# Grid steps: 2.5 cm in distances (0.83 sigma), 0.1 rad in yaws (1.15 sigma), 2 cm in height.
DEFAULT_STEPS = {
    "h_obs_m": 0.02,
    "d_i_m": 0.025,
    "psi_i_rad": 0.1,
    "d_f_m": 0.025,
    "psi_f_rad": 0.1,
}

# Which columns of `learn.jfc.features` each grid group feeds, per feature mode.
_GROUPS = {
    "mirror": {"h": [0], "d_i": [1], "d_f": [2], "yaw": [3, 4, 5]},
    "raw": {"h": [0], "d_i": [1], "d_f": [3], "yaw": [2, 4]},
}


def jfc_fingerprint(jfc: JFC) -> str:
    """SHA-256 of everything a classifier's decision depends on."""
    h = hashlib.sha256()
    for arr in (jfc.support_vectors, jfc.dual_coef, jfc.scaler_mean, jfc.scaler_scale):
        h.update(np.ascontiguousarray(arr, dtype=np.float64).tobytes())
    h.update(np.array([jfc.intercept, jfc.gamma, jfc.threshold], dtype=np.float64).tobytes())
    h.update(jfc.feature_mode.encode())
    h.update(json.dumps(jfc.param_ranges, sort_keys=True).encode())
    if jfc.stance is not None:  # absent, the hash is what it was before the stance check
        for arr in jfc.stance.to_arrays().values():
            h.update(np.ascontiguousarray(arr, dtype=np.float64).tobytes())
    return h.hexdigest()


def default_axes(jfc: JFC) -> tuple[Axis, ...]:
    ranges = jfc.param_ranges
    return tuple(
        Axis.spanning(n, ranges[n][0], ranges[n][1], DEFAULT_STEPS[n]) for n in PARAM_NAMES
    )


def _factor(jfc: JFC, cols: list[int], feats: FloatArray) -> FloatArray:
    """exp(-gamma sum_cols (z - sv)^2) for feature rows ``feats`` (n, 6): shape (m, n)."""
    z = (feats[:, cols] - jfc.scaler_mean[cols]) / jfc.scaler_scale[cols]
    sv = jfc.support_vectors[:, cols]
    sq = ((sv[:, None, :] - z[None, :, :]) ** 2).sum(axis=2)
    out: FloatArray = np.exp(-jfc.gamma * sq)
    return out


def decision_grid(jfc: JFC, axes: tuple[Axis, ...], h_index: int) -> FloatArray:
    """The JFC decision on the grid of one h_obs slice: shape (d_i, psi_i, d_f, psi_f)."""
    groups = _GROUPS[jfc.feature_mode]
    h_ax, di_ax, pi_ax, df_ax, pf_ax = axes
    h = h_ax.points()[h_index]

    def rows(**values: Any) -> FloatArray:
        n = max(np.size(v) for v in values.values())
        base = {"h": h, "d_i": 0.3, "psi_i": 0.0, "d_f": 0.3, "psi_f": 0.0}
        cols = [np.broadcast_to(np.asarray(values.get(k, v), float), (n,)) for k, v in base.items()]
        return features(np.column_stack(cols), jfc.feature_mode)

    a = _factor(jfc, groups["h"], rows(h=np.array([h])))[:, 0]
    b = _factor(jfc, groups["d_i"], rows(d_i=di_ax.points()))  # (m, ndi)
    c = _factor(jfc, groups["d_f"], rows(d_f=df_ax.points()))  # (m, ndf)
    pi, pf = np.meshgrid(pi_ax.points(), pf_ax.points(), indexing="ij")
    e = _factor(jfc, groups["yaw"], rows(psi_i=pi.ravel(), psi_f=pf.ravel()))  # (m, npi npf)
    left = (jfc.dual_coef * a)[:, None, None] * b[:, :, None] * c[:, None, :]  # (m, ndi, ndf)
    d = left.reshape(len(a), -1).T @ e + jfc.intercept  # (ndi ndf, npi npf)
    d = np.ascontiguousarray(d.reshape(di_ax.n, df_ax.n, pi_ax.n, pf_ax.n).transpose(0, 2, 1, 3))
    if jfc.stance is not None:  # as `JFC.decision`: a refused stance is never feasible
        di, pi = np.meshgrid(di_ax.points(), pi_ax.points(), indexing="ij")
        n = di.size
        take_off = np.column_stack([np.full(n, h), di.ravel(), pi.ravel(), np.zeros((n, 2))])
        d[~jfc.stance.valid(take_off).reshape(di.shape)] = STANCE_REJECTED
    return d


@dataclass(frozen=True)
class PhysicalSlice:
    """J_P at one h_obs: the blend ``w0 grid0 + w1 grid1`` of two slices, with their pyramids."""

    h_obs_m: float
    grids: tuple[Grid, Grid]
    weights: tuple[float, float]
    pyramids: tuple[list[NDArray[np.int8]], list[NDArray[np.int8]]]
    # The pyramids as the compiled block bound reads them (`kernels.pack_pyramid`); None:
    # packed when first needed.
    packed: tuple[PackedPyramid, PackedPyramid] | None = None

    def packed_pyramids(self) -> tuple[PackedPyramid, PackedPyramid]:
        """Both slices' pyramids packed (`kernels.pack_pyramid`)."""
        if self.packed is not None:
            return self.packed
        return (pack_pyramid(self.pyramids[0]), pack_pyramid(self.pyramids[1]))

    @property
    def axes(self) -> tuple[Axis, ...]:
        return self.grids[0].axes

    def __call__(self, x: FloatArray) -> FloatArray:
        (g0, g1), (w0, w1) = self.grids, self.weights
        index, weights = g0.corners(x)  # both slices share the grid
        values = g0.values.reshape(-1)[index].astype(np.float64)
        if w1 > 0:
            values = w0 * values + w1 * g1.values.reshape(-1)[index]
        out: FloatArray = np.einsum("ij,ij->i", weights, values) * QUANTUM_SIGMA
        return out

    def box_max_and_centre(self, lo: FloatArray, hi: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Exact maximum over boxes (n, 4) that each lie within one grid cell, and the value
        at their centres (`grid.cell_box_max_and_centre`)."""
        return cell_box_max_and_centre(self.grids, self.weights, lo, hi)

    def block_max(self, level: int, index: tuple[NDArray[np.intp], ...]) -> FloatArray:
        """Upper bound over blocks of 2^level grid cells per axis (block indices per axis)."""
        (p0, p1), (w0, w1) = self.pyramids, self.weights
        out = w0 * p0[level][index].astype(np.float64)
        if w1 > 0:
            out += w1 * p1[level][index].astype(np.float64)
        return out * QUANTUM_SIGMA


@dataclass(frozen=True)
class FeasibleField:
    """Signed distance (sigmas) to the JFC's boundary on a 5-D grid; see the module doc."""

    axes: tuple[Axis, ...]  # PARAM_NAMES order
    sdf_q: NDArray[np.int8]  # (h, d_i, psi_i, d_f, psi_f), QUANTUM_SIGMA units
    noise: NoiseScale
    metadata: dict[str, Any]
    _pyramids: dict[int, list[NDArray[np.int8]]] = field(
        default_factory=dict, repr=False, compare=False
    )
    _packed_pyramids: dict[int, PackedPyramid] = field(
        default_factory=dict, repr=False, compare=False
    )

    @property
    def jfc_sha256(self) -> str:
        return str(self.metadata["jfc_sha256"])

    def check_for(self, jfc: JFC, noise: NoiseScale) -> None:
        """Refuse to stand for a classifier or noise other than those it was built for."""
        if self.jfc_sha256 != jfc_fingerprint(jfc):
            raise ModelFileError(
                f"distance field was built from classifier {self.jfc_sha256[:12]}, not from "
                f"the one in use ({jfc_fingerprint(jfc)[:12]}); rebuild it with "
                "`omnijump classifier field`"
            )
        if self.noise != noise:
            raise ModelFileError(
                f"distance field is in sigmas of {self.noise.to_dict()}, not {noise.to_dict()};"
                " rebuild it for this noise"
            )

    def slice_at(self, h_obs_m: float) -> PhysicalSlice:
        """The 4-D field over (d_i, psi_i, d_f, psi_f) at ``h_obs_m``: a blend of two slices."""
        h_ax = self.axes[0]
        if not (h_ax.lo - 1e-9 <= h_obs_m <= h_ax.hi + 1e-9):
            raise InvalidInputError("h_obs_m", h_obs_m, f"a height in [{h_ax.lo}, {h_ax.hi}]")
        t = min(max((h_obs_m - h_ax.lo) / h_ax.step, 0.0), h_ax.n - 1.0)
        i = min(int(t), h_ax.n - 2)
        grids = (
            Grid(self.axes[1:], (0, 1, 2, 3), self.sdf_q[i], QUANTUM_SIGMA),
            Grid(self.axes[1:], (0, 1, 2, 3), self.sdf_q[i + 1], QUANTUM_SIGMA),
        )
        return PhysicalSlice(
            float(h_obs_m),
            grids,
            (1.0 - (t - i), t - i),
            (self.pyramid(i), self.pyramid(i + 1)),
            (self.packed_pyramid(i), self.packed_pyramid(i + 1)),
        )

    def packed_pyramid(self, k: int) -> PackedPyramid:
        """`pyramid` ``k`` as one array (`kernels.pack_pyramid`; made once, kept)."""
        if k not in self._packed_pyramids:
            self._packed_pyramids[k] = pack_pyramid(self.pyramid(k))
        return self._packed_pyramids[k]

    def pyramid(self, k: int) -> list[NDArray[np.int8]]:
        """Max pyramid of slice ``k``'s grid cells (computed once, kept)."""
        if k not in self._pyramids:
            self._pyramids[k] = max_pyramid(cell_max(self.sdf_q[k]), -128)
        return self._pyramids[k]

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> Path:
        axes = np.array([[a.lo, a.hi, a.n] for a in self.axes], dtype=float)
        q = (
            self.sdf_q[:, :, self.axes[2].n // 2 :]
            if self.metadata.get("mirror_half_stored")
            else self.sdf_q
        )
        return save_model_file(
            path,
            KIND,
            VERSION,
            {"sdf_q": q, "axes": axes},
            {**self.metadata, "noise": self.noise.to_dict(), "quantum_sigma": QUANTUM_SIGMA},
        )

    @classmethod
    def load(cls, path: str | Path | None = None) -> FeasibleField:
        mf = open_model(path, "jfc_field", KIND, VERSION, check_robot="default")
        axes_arr = mf.array("axes", shape=(5, 3))
        counts = axes_arr[:, 2]
        if not np.all((counts == np.rint(counts)) & (counts >= 2) & (counts <= 10_000)):
            raise ModelFileError(
                f"{mf.source}: axes' point counts {counts.tolist()}, expected integers in "
                "[2, 10000]"
            )
        try:
            axes = tuple(
                Axis(n, float(lo), float(hi), int(k))
                for n, (lo, hi, k) in zip(PARAM_NAMES, axes_arr, strict=True)
            )
        except InvalidInputError as exc:
            raise ModelFileError(f"{mf.source}: {exc}") from None
        sdf_q = mf.arrays.get("sdf_q")
        full = tuple(a.n for a in axes)
        half = (*full[:2], full[2] // 2 + 1, *full[3:])
        mirrored = bool(mf.metadata.get("mirror_half_stored")) and _symmetric(axes)
        stored = half if mirrored else full
        if sdf_q is None or sdf_q.dtype != np.int8 or sdf_q.shape != stored:
            found = None if sdf_q is None else f"{sdf_q.dtype.str} {sdf_q.shape}"
            raise ModelFileError(
                f"{mf.source}: sdf_q is {found}, expected int8 of shape {stored} (the axes'"
                f"{', psi_i >= 0 half' if mirrored else ''})"
            )
        if mirrored:
            sdf_q = _unfold(sdf_q)
        if mf.meta("quantum_sigma") != QUANTUM_SIGMA:
            raise ModelFileError(
                f"{mf.source}: quantum_sigma {short_repr(mf.meta('quantum_sigma'))}, "
                f"expected {QUANTUM_SIGMA}"
            )
        noise_d = mf.meta("noise")
        try:
            noise = NoiseScale(float(noise_d["sigma_d_m"]), float(noise_d["sigma_yaw_rad"]))
        except (KeyError, TypeError, ValueError, IndexError, OverflowError) as exc:
            raise ModelFileError(
                f"{mf.source}: noise {short_repr(noise_d)}, expected positive sigma_d_m and "
                f"sigma_yaw_rad ({exc})"
            ) from None
        if not isinstance(mf.metadata.get("jfc_sha256"), str):
            raise ModelFileError(f"{mf.source}: metadata lacks the classifier's jfc_sha256")
        return cls(axes, sdf_q, noise, mf.metadata)


def build_field(
    jfc: JFC,
    noise: NoiseScale | None = None,
    axes: tuple[Axis, ...] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> FeasibleField:
    """Sample the classifier on the grid and compute its signed distance slice by slice."""
    noise = noise or NoiseScale()
    axes = axes or default_axes(jfc)
    if [a.name for a in axes] != list(PARAM_NAMES):
        raise InvalidInputError("axes", [a.name for a in axes], f"axes named {PARAM_NAMES}")
    steps_sigma = tuple(a.step / noise.sigma(a.name) for a in axes[1:])
    t0 = time.perf_counter()
    sdf_q = np.empty(tuple(a.n for a in axes), dtype=np.int8)
    feasible_share = np.zeros(axes[0].n)
    for k in range(axes[0].n):
        dec = decision_grid(jfc, axes, k)
        feasible_share[k] = float(np.mean(dec >= jfc.threshold))
        sdf = signed_distance(
            dec, jfc.threshold, steps_sigma, 127 * QUANTUM_SIGMA, OUTSIDE_SIGMA + QUANTUM_SIGMA
        )
        low = -round(OUTSIDE_SIGMA / QUANTUM_SIGMA)
        q = np.clip(np.rint(sdf / QUANTUM_SIGMA), low, 127).astype(np.int8)
        sdf_q[k] = q
        if progress is not None:
            progress(k + 1, axes[0].n)
    mirror = jfc.feature_mode == "mirror" and _symmetric(axes)
    if mirror:  # exact symmetry: the float rounding of the transforms may break ties unevenly
        half = sdf_q[:, :, axes[2].n // 2 :]
        sdf_q = _unfold(half)
    meta = {
        "mirror_half_stored": mirror,
        "jfc_sha256": jfc_fingerprint(jfc),
        "jfc_threshold": jfc.threshold,
        "feasible_share_per_h": [round(float(v), 5) for v in feasible_share],
        "build_time_s": round(time.perf_counter() - t0, 3),
        "robot_mjcf_sha256": jfc.metadata.get("robot_mjcf_sha256"),
    }
    return FeasibleField(axes, sdf_q, noise, meta)


def _symmetric(axes: tuple[Axis, ...]) -> bool:
    """Both yaw axes centred on zero with a point at zero (mirror images are grid points)."""
    return all(abs(a.lo + a.hi) < 1e-12 and a.n % 2 == 1 for a in (axes[2], axes[4]))


def _unfold(half: NDArray[np.int8]) -> NDArray[np.int8]:
    """The full field from its psi_i >= 0 half: f(-psi_i, -psi_f) = f(psi_i, psi_f)."""
    half = half.copy()
    # The psi_i = 0 plane is its own mirror image in psi_f; where rounding differs, keep the
    # smaller (safer) distance.
    half[:, :, 0] = np.minimum(half[:, :, 0], half[:, :, 0, :, ::-1])
    mirrored = half[:, :, :0:-1, :, ::-1]
    return np.ascontiguousarray(np.concatenate([mirrored, half], axis=2))
