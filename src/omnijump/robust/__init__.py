"""Maximally robust jumps (paper Sections IV-C, V-C, VI-D): J_T, J_FA = J_P ∩ J_T, its PIA.

Data flow, one value to the next::

    Terrain, edge index, crossing point --crossing_on_edge--> Crossing
    Crossing --build_terrain_set--> TerrainSet (J_T: take-off, landing, sweep)
    JFC --build_field--> FeasibleField (J_P as a signed distance, shipped) --slice_at(h)-->
    PhysicalSlice;  both --FeasibleActionSet--> J_FA --pia_search--> PiaResult
    JumpSelector.select(terrain, crossing, method) -> JumpSelection (params, gamma_sigma)

Distances are in sigmas of process noise (`NoiseScale`: 3 cm, 5 deg by default).
"""

from omnijump.robust.grid import FREE_PARAMS, Axis, Grid, NoiseScale
from omnijump.robust.physical import FeasibleField, PhysicalSlice, build_field, jfc_fingerprint
from omnijump.robust.pia import (
    DEFAULT_TOLERANCE_SIGMA,
    FeasibleActionSet,
    PiaResult,
    dense_grid_max,
    pia_search,
)
from omnijump.robust.reuse import PlanCache
from omnijump.robust.select import SELECTION_METHODS, JumpSelection, JumpSelector
from omnijump.robust.terrain_set import (
    DEFAULT_MARGIN_M,
    Crossing,
    TerrainSet,
    build_terrain_set,
    crossing_on_edge,
)

__all__ = [
    "DEFAULT_MARGIN_M",
    "DEFAULT_TOLERANCE_SIGMA",
    "FREE_PARAMS",
    "SELECTION_METHODS",
    "Axis",
    "Crossing",
    "FeasibleActionSet",
    "FeasibleField",
    "Grid",
    "JumpSelection",
    "JumpSelector",
    "NoiseScale",
    "PhysicalSlice",
    "PiaResult",
    "PlanCache",
    "TerrainSet",
    "build_field",
    "build_terrain_set",
    "crossing_on_edge",
    "dense_grid_max",
    "jfc_fingerprint",
    "pia_search",
]
