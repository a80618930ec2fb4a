"""Terrain: scene files, height maps, point clouds, simulated scans, flat-surface segmentation.

The pipeline (Section V-A of the paper), each stage a function from one value to the next::

    load_scene(path) -> Scene -> rasterize_scene -> HeightMap
    scan_scene(Scene) -> Scan.cloud -> heightmap_from_cloud -> CloudGridding.heightmap
    load_cloud(path) -> PointCloud -> heightmap_from_cloud ...
    HeightMap.load(path.npz) -> HeightMap
    segment(HeightMap) -> Terrain (surfaces, edges, obstacles; Terrain.check())
    omnijump.terrain.sigmoid_fit.fit_edge_sigmoid(Terrain, Edge) -> SigmoidFit (eq. 9)

See docs/TERRAIN.md for the conventions, the algorithms and their measured accuracy.
"""

from omnijump.geometry import Pose2
from omnijump.terrain.cloud_files import load_cloud, save_cloud
from omnijump.terrain.heightmap import HeightMap, rasterize_scene
from omnijump.terrain.pointcloud import CloudGridding, PointCloud, heightmap_from_cloud
from omnijump.terrain.scene_file import Bounds, Scene, load_scene, parse_scene
from omnijump.terrain.segment import MAX_JUMP_HEIGHT_M, SegmentConfig, segment
from omnijump.terrain.surfaces import Edge, Obstacle, Surface, Terrain, TerrainCheck

__all__ = [
    "MAX_JUMP_HEIGHT_M",
    "Bounds",
    "CloudGridding",
    "Edge",
    "HeightMap",
    "Obstacle",
    "PointCloud",
    "Pose2",
    "Scene",
    "SegmentConfig",
    "Surface",
    "Terrain",
    "TerrainCheck",
    "heightmap_from_cloud",
    "load_cloud",
    "load_scene",
    "parse_scene",
    "rasterize_scene",
    "save_cloud",
    "segment",
]
