"""Any terrain input to a height map, chosen by the file's extension (for the CLI and scripts).

``.yaml``/``.yml``: a scene, rasterised; ``.npz``: a height map; ``.npy``/``.ply``/``.pcd``: a
point cloud, filtered, gridded and filled (`omnijump.terrain.pointcloud`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from omnijump.errors import InputFileError, InvalidInputError
from omnijump.terrain.cloud_files import CLOUD_SUFFIXES, load_cloud
from omnijump.terrain.heightmap import DEFAULT_RESOLUTION_M, HeightMap, rasterize_scene
from omnijump.terrain.pointcloud import CloudGridding, heightmap_from_cloud
from omnijump.terrain.scene_file import SCENE_SUFFIXES, Scene, load_scene

SOURCE_SUFFIXES = (*SCENE_SUFFIXES, ".npz", *CLOUD_SUFFIXES)


@dataclass(frozen=True)
class TerrainSource:
    """A height map and where it came from: the scene or the cloud's gridding, if any."""

    heightmap: HeightMap
    kind: str  # "scene", "heightmap" or "cloud"
    scene: Scene | None = None
    gridding: CloudGridding | None = None


def load_source(path: str | Path, resolution_m: float = DEFAULT_RESOLUTION_M) -> TerrainSource:
    """Read a scene, height map or point cloud file into a height map."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix in SCENE_SUFFIXES:
        scene = load_scene(p)
        return TerrainSource(rasterize_scene(scene, resolution_m), "scene", scene=scene)
    if suffix == ".npz":
        return TerrainSource(HeightMap.load(p), "heightmap")
    if suffix in CLOUD_SUFFIXES:
        cloud = load_cloud(p)
        try:
            gridding = heightmap_from_cloud(cloud, resolution_m)
        except InputFileError:
            raise
        except InvalidInputError as exc:  # the cloud's fault, but for the cell size asked for
            if exc.field == "resolution_m":
                raise
            raise InputFileError(str(p), exc.field, exc.value, exc.expected) from None
        return TerrainSource(gridding.heightmap, "cloud", gridding=gridding)
    raise InputFileError(
        str(p), "file name", p.name, f"a terrain file ending in {', '.join(SOURCE_SUFFIXES)}"
    )
