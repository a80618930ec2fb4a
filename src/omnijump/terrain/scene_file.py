"""Scene files: the versioned YAML format users write by hand, loaded into a checked `Scene`.

```yaml
omnijump_scene: 1
name: lateral-jump
bounds_m: {x: [-1.0, 4.0], y: [-1.5, 1.5]}   # optional; default: everything plus 1 m
ground_height_m: 0.0                          # optional; default 0
boxes:                                        # solid boxes standing on the ground
  - center_m: [1.5, 0.54, 0.10]               # box z is measured from the ground
    size_m: [4.0, 0.80, 0.20]                 # full extents along the box's own axes
    yaw_rad: 0.0                              # optional
start: {x_m: 0.0, y_m: -0.03, yaw_rad: 0.0}   # the robot's CoM in the plane, heading
goal: {x_m: 2.0, y_m: 0.60}                   # optional, as is its yaw_rad (none: any)
```

Every mistake is a :class:`~omnijump.errors.SceneFileError` naming the file, the field and
the problem; no input makes the loader fail otherwise (the tests fuzz it).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray
from shapely.geometry import Polygon
from shapely.geometry import box as shapely_box
from shapely.prepared import prep

from omnijump.errors import InvalidInputError, SceneFileError, short_repr
from omnijump.files import FieldReader
from omnijump.geometry import Box, Pose2

SCENE_FORMAT_VERSION = 1
SCENE_SUFFIXES = (".yaml", ".yml")
DEFAULT_MARGIN_M = 1.0
MAX_COORD_M = 1000.0  # a kilometre: far beyond any lab, small enough to rasterise sanely
MAX_FILE_BYTES = 1_000_000

# The Mini Cheetah standing (stand keyframe): feet at x -0.200..+0.180 m and y +-0.115 m
# about the trunk, foot radius 0.019 m, trunk box +-0.19 m by +-0.049 m. A symmetric rectangle
# around the CoM covering all of it; tests/test_terrain_scene.py pins it to the MJCF.
ROBOT_FOOTPRINT_HALF_M = (0.22, 0.135)
# The whole robot (trunk, thighs, shanks, feet) seen from above during a jump, from its
# stance to the moment its CoM crosses the edge: convex outlines (x ahead, y to the left, m)
# about the CoM in its yaw frame. The hind knees stick out behind the hind hips, 0.41 m
# behind the CoM; the standing footprint above covers neither them nor the legs, which
# spread as they push off: the outline at the stance (the crouch, the first 3 cm of the
# CoM's travel) grows by up to `ROBOT_SPREAD_PER_M` per metre the CoM has travelled, at most
# `ROBOT_SPREAD_MAX_M`, and lies within the flight's outline (0.24 m to a side). Measured on
# the optimiser's jumps (every geom's box, mirrored left to right, grown by 3 mm);
# tests/test_robust_flight.py pins them to its jumps.
ROBOT_STANCE_OUTLINE_M = (
    (-0.179, -0.178), (-0.367, -0.159), (-0.389, -0.154), (-0.403, -0.138), (-0.407, -0.117),
    (-0.407, 0.117), (-0.403, 0.138), (-0.389, 0.154), (-0.367, 0.159), (-0.179, 0.178),
    (0.206, 0.167), (0.227, 0.162), (0.257, 0.14), (0.259, 0.133), (0.259, -0.133),
    (0.257, -0.14), (0.227, -0.162), (0.206, -0.167),
)  # fmt: skip
ROBOT_FLIGHT_OUTLINE_M = (
    (-0.147, -0.24), (-0.277, -0.219), (-0.343, -0.187), (-0.399, -0.148), (-0.403, -0.138),
    (-0.408, -0.117), (-0.408, 0.117), (-0.403, 0.138), (-0.399, 0.148), (-0.343, 0.187),
    (-0.277, 0.219), (-0.147, 0.24), (0.107, 0.237), (0.143, 0.232), (0.226, 0.208),
    (0.248, 0.188), (0.261, 0.171), (0.262, 0.153), (0.262, -0.153), (0.261, -0.171),
    (0.248, -0.188), (0.226, -0.208), (0.143, -0.232), (0.107, -0.237),
)  # fmt: skip
ROBOT_SPREAD_PER_M = 0.67
ROBOT_SPREAD_MAX_M = 0.06
STEP_TOLERANCE_M = 0.01  # a box this much above the surface under a pose is "in the way"


def footprint_world_m(pose: Pose2) -> Polygon:
    """The robot's standing footprint at ``pose`` (see ``ROBOT_FOOTPRINT_HALF_M``)."""
    hx, hy = ROBOT_FOOTPRINT_HALF_M
    c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    corners = [(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)]
    return Polygon([(pose.x_m + c * u - s * v, pose.y_m + s * u + c * v) for u, v in corners])


@dataclass(frozen=True)
class Bounds:
    """The rectangle of the world the scene covers: x and y intervals (m)."""

    x_m: tuple[float, float]
    y_m: tuple[float, float]

    def contains(self, x: float, y: float) -> bool:
        return self.x_m[0] <= x <= self.x_m[1] and self.y_m[0] <= y <= self.y_m[1]

    @property
    def size_m(self) -> tuple[float, float]:
        return (self.x_m[1] - self.x_m[0], self.y_m[1] - self.y_m[0])


def box_covers(b: Box, x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Whether points (x, y) lie on the box's top, seen from above."""
    c, s = math.cos(b.yaw_rad), math.sin(b.yaw_rad)
    dx, dy = x - b.center_m[0], y - b.center_m[1]
    u, v = c * dx + s * dy, -s * dx + c * dy  # the point in the box's own frame
    # 1 nm of slack: a point on a face shared by two boxes is inside both, whatever the
    # rounding of either's centre (the higher one wins, as it does in MuJoCo).
    inside: NDArray[np.bool_] = (np.abs(u) <= 0.5 * b.size_m[0] + 1e-9) & (
        np.abs(v) <= 0.5 * b.size_m[1] + 1e-9
    )
    return inside


def box_footprint_world_m(b: Box) -> Polygon:
    """The box's footprint in the plane (its top seen from above), world frame."""
    hx, hy = 0.5 * b.size_m[0], 0.5 * b.size_m[1]
    c, s = math.cos(b.yaw_rad), math.sin(b.yaw_rad)
    cx, cy = b.center_m[0], b.center_m[1]
    corners = [(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)]
    return Polygon([(cx + c * u - s * v, cy + s * u + c * v) for u, v in corners])


@dataclass(frozen=True)
class Scene:
    """Boxes on a ground plane, a start pose and an optional goal: the terrain of one task.

    Box centres have z measured from the ground (as :func:`omnijump.sim.build_scene` places
    them); heights reported by the scene (``surface_height_m``) are world z.
    """

    name: str
    boxes: tuple[Box, ...]
    start: Pose2
    bounds: Bounds
    goal: Pose2 | None = None
    ground_height_m: float = 0.0
    # A goal with no yaw of its own: any heading will do (valid where one fits; the
    # planner chooses it). ``goal.yaw_rad`` is then 0 and means nothing.
    goal_yaw_free: bool = False
    _footprints: tuple[Polygon, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "boxes", tuple(self.boxes))
        object.__setattr__(self, "_footprints", tuple(box_footprint_world_m(b) for b in self.boxes))
        for i, b in enumerate(self.boxes):
            bottom_m = b.center_m[2] - 0.5 * b.size_m[2]
            if bottom_m > 1e-6:
                raise InvalidInputError(
                    f"boxes[{i}].center_m",
                    b.center_m,
                    f"a box standing on the ground (its bottom is {bottom_m:.3f} m above it; "
                    "a height map cannot hold overhangs)",
                )
            if b.top_m <= 0:
                raise InvalidInputError(
                    f"boxes[{i}].center_m", b.center_m, "a box whose top is above the ground"
                )
        self._check_pose("start", self.start)
        if self.goal is not None:
            self._check_pose("goal", self.goal, self.goal_yaw_free)

    def _check_pose(self, name: str, pose: Pose2, any_heading: bool = False) -> None:
        """A pose inside the bounds where the standing robot is clear of every box; with
        ``any_heading``, at one of the headings 15 degrees apart at least."""
        if not self.bounds.contains(pose.x_m, pose.y_m):
            raise InvalidInputError(
                name,
                (pose.x_m, pose.y_m),
                f"a position inside bounds_m x {list(self.bounds.x_m)}, y {list(self.bounds.y_m)}",
            )
        yaws = [math.radians(d) for d in range(0, 360, 15)] if any_heading else [pose.yaw_rad]
        blocked = [self._box_in_the_way(replace(pose, yaw_rad=yaw)) for yaw in yaws]
        if all(b is not None for b in blocked):
            i, top_m, under_m = blocked[0] or (0, 0.0, 0.0)
            where = "at every heading" if any_heading else "it"
            raise InvalidInputError(
                name,
                (pose.x_m, pose.y_m) if any_heading else (pose.x_m, pose.y_m, pose.yaw_rad),
                f"a pose where the standing robot is clear of every box ({where} would be "
                f"inside boxes[{i}], whose top at {top_m:.2f} m is above the surface "
                f"under the pose at {under_m:.2f} m)",
            )

    def _box_in_the_way(self, pose: Pose2) -> tuple[int, float, float] | None:
        """The first box the standing robot at ``pose`` would be inside (its index, top and
        the surface under the pose), or None."""
        under_m = self.surface_height_m(pose.x_m, pose.y_m)
        foot = prep(footprint_world_m(pose))
        for i, (b, fp) in enumerate(zip(self.boxes, self._footprints, strict=True)):
            top_m = self.ground_height_m + b.top_m
            if top_m > under_m + STEP_TOLERANCE_M and foot.intersects(fp):
                return i, top_m, under_m
        return None

    # ------------------------------------------------------------------ geometry
    def box_footprints_world_m(self) -> tuple[Polygon, ...]:
        return self._footprints

    def surface_heights_m(self, x_m: ArrayLike, y_m: ArrayLike) -> NDArray[np.float64]:
        """World z of the terrain (highest box top or the ground) at points (x, y)."""
        x = np.asarray(x_m, dtype=float)
        y = np.asarray(y_m, dtype=float)
        z = np.zeros(np.broadcast(x, y).shape)
        for b in self.boxes:
            z = np.where(box_covers(b, x, y), np.maximum(z, b.top_m), z)
        return z + self.ground_height_m

    def grid_heights_m(
        self, xc: NDArray[np.float64], yc: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """`surface_heights_m` on the grid of cell centres ``xc`` (columns) by ``yc`` (rows),
        each box evaluated only over the cells under its footprint's bounding rectangle: the
        same heights, in time that grows with the boxes' area, not boxes times the map."""
        z = np.zeros((len(yc), len(xc)))
        for b in self.boxes:
            x0, y0, x1, y1 = box_footprint_world_m(b).bounds
            i0, i1 = np.searchsorted(xc, [x0 - 1e-6, x1 + 1e-6])
            j0, j1 = np.searchsorted(yc, [y0 - 1e-6, y1 + 1e-6])
            if i0 >= i1 or j0 >= j1:
                continue
            window = z[j0:j1, i0:i1]
            inside = box_covers(b, xc[None, i0:i1], yc[j0:j1, None])
            z[j0:j1, i0:i1] = np.where(inside, np.maximum(window, b.top_m), window)
        return z + self.ground_height_m

    def surface_height_m(self, x_m: float, y_m: float) -> float:
        return float(self.surface_heights_m(x_m, y_m))

    @property
    def goal_height_m(self) -> float | None:
        """World z of the surface under the goal (the goal stands on it)."""
        return None if self.goal is None else self.surface_height_m(self.goal.x_m, self.goal.y_m)

    def bounds_polygon_world_m(self) -> Polygon:
        return shapely_box(
            self.bounds.x_m[0], self.bounds.y_m[0], self.bounds.x_m[1], self.bounds.y_m[1]
        )


# ---------------------------------------------------------------------- YAML reading
# What one scene may expand to, checked while PyYAML composes the node graph, before any
# value is built or read. An alias is a reference: nine aliases of a list of nine aliases
# of ... (a "billion laughs" bomb) is a few hundred bytes that expands to billions of values
# when anything walks it. A scene of 1 MB without aliases holds at most 500 000 values (each
# takes two bytes, "0,"), nests 4 deep (boxes, a box, its centre) and needs no alias at all.
MAX_YAML_VALUES = MAX_FILE_BYTES // 2  # counting each alias as the values it stands for
MAX_YAML_ALIASES = 10_000
MAX_YAML_DEPTH = 32


class _YamlTooLargeError(Exception):
    """The YAML expands beyond the limits above; carries the parts of a `SceneFileError`."""

    def __init__(self, line: int, value: str, expected: str) -> None:
        super().__init__(value)
        self.field, self.value, self.expected = f"line {line}", value, expected


def _composed(node: yaml.Node | None) -> yaml.Node:
    """PyYAML's composed node. Its composer returns one for every event it is asked to
    compose; types-PyYAML said "or None" until 6.0.12.20261223, and says "Node" since."""
    if node is None:
        raise AssertionError("PyYAML composed no node")
    return node


class _SceneLoader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2 numbers, no timestamps, no duplicate keys, and
    bounds on what its aliases expand to (``MAX_YAML_*``)."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._values = 0  # values composed so far, each alias counted as what it stands for
        self._aliases = 0
        self._depth = 0
        self._sizes: dict[str, int | None] = {}  # anchor -> values under it (None: still open)

    def compose_node(self, parent: yaml.Node | None, index: Any) -> yaml.Node:
        event = self.peek_event()  # type: ignore[no-untyped-call]
        line, anchor = event.start_mark.line + 1, event.anchor
        if isinstance(event, yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > MAX_YAML_ALIASES:
                raise _YamlTooLargeError(
                    line, f"{self._aliases} aliases", f"at most {MAX_YAML_ALIASES} aliases"
                )
            size = self._sizes.get(anchor, 1)  # an undefined one: PyYAML's own error
            if size is None:
                raise _YamlTooLargeError(line, f"*{anchor}", "no alias inside its own anchor")
            self._count(line, size)
            return _composed(super().compose_node(parent, index))
        self._depth += 1
        if self._depth > MAX_YAML_DEPTH:
            raise _YamlTooLargeError(
                line, f"{self._depth} levels of nesting", f"at most {MAX_YAML_DEPTH} levels"
            )
        before = self._values
        self._count(line, 1)
        if anchor is not None and anchor not in self._sizes:  # a duplicate: PyYAML's error
            self._sizes[anchor] = None
        node = _composed(super().compose_node(parent, index))
        if anchor is not None:
            self._sizes[anchor] = self._values - before
        self._depth -= 1
        return node

    def _count(self, line: int, values: int) -> None:
        self._values += values
        if self._values > MAX_YAML_VALUES:
            raise _YamlTooLargeError(
                line,
                f"more than {MAX_YAML_VALUES} values with its aliases expanded",
                f"at most {MAX_YAML_VALUES} values (an alias stands for all it refers to)",
            )


# YAML 1.1 (PyYAML) reads 1e-3 as a string; users mean the number, as YAML 1.2 does.
_SceneLoader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers if tag != "tag:yaml.org,2002:timestamp"]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_SceneLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def _construct_mapping_without_duplicates(
    loader: _SceneLoader, node: yaml.MappingNode, deep: bool = False
) -> dict[Any, Any]:
    seen: set[str] = set()
    for key_node, _ in node.value:
        if isinstance(key_node, yaml.ScalarNode) and key_node.tag != "tag:yaml.org,2002:merge":
            if key_node.value in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key_node.value!r}", key_node.start_mark
                )
            seen.add(key_node.value)
    return loader.construct_mapping(node, deep)


_SceneLoader.add_constructor(
    yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping_without_duplicates
)


class _Short:
    """A value's repr cut to a readable length for an error message (bounded first: a value
    may be a huge or self-referencing structure)."""

    def __init__(self, value: Any) -> None:
        text = short_repr(value)
        self.text = text if len(text) <= 80 else text[:77] + "..."

    def __repr__(self) -> str:
        return self.text


class _Reader(FieldReader):
    """Walks the parsed YAML, converting values and naming the field of every mistake."""

    max_number = MAX_COORD_M

    def fail(self, field: str, value: Any, expected: str) -> SceneFileError:
        return SceneFileError(self.source, field, _Short(value), expected)

    def vector(self, value: Any, field: str, n: int) -> tuple[float, ...]:
        if not isinstance(value, list) or len(value) != n:
            raise self.fail(field, value, f"a list of {n} numbers")
        return tuple(self.number(v, f"{field}[{i}]") for i, v in enumerate(value))

    def interval(self, value: Any, field: str) -> tuple[float, float]:
        lo, hi = self.vector(value, field, 2)
        if not lo < hi:
            raise self.fail(field, value, "[low, high] with low < high")
        return lo, hi

    def pose(self, value: Any, field: str) -> Pose2:
        d = self.mapping(value, field, ("x_m", "y_m"), ("yaw_rad",))
        yaw = self.number(d.get("yaw_rad", 0.0), f"{field}.yaw_rad", limit=100.0)
        return Pose2(
            self.number(d["x_m"], f"{field}.x_m"), self.number(d["y_m"], f"{field}.y_m"), yaw
        )

    def box(self, value: Any, field: str) -> Box:
        d = self.mapping(value, field, ("center_m", "size_m"), ("yaw_rad",))
        center = self.vector(d["center_m"], f"{field}.center_m", 3)
        size = self.vector(d["size_m"], f"{field}.size_m", 3)
        if min(size) <= 0:
            raise self.fail(f"{field}.size_m", d["size_m"], "three positive extents")
        yaw = self.number(d.get("yaw_rad", 0.0), f"{field}.yaw_rad", limit=100.0)
        return Box((center[0], center[1], center[2]), (size[0], size[1], size[2]), yaw)


def _default_bounds(boxes: tuple[Box, ...], poses: list[Pose2]) -> Bounds:
    xs = [p.x_m for p in poses]
    ys = [p.y_m for p in poses]
    for b in boxes:
        x0, y0, x1, y1 = box_footprint_world_m(b).bounds
        xs += [x0, x1]
        ys += [y0, y1]
    m = DEFAULT_MARGIN_M
    return Bounds((min(xs) - m, max(xs) + m), (min(ys) - m, max(ys) + m))


def scene_from_dict(data: Any, source: str = "<scene>", default_name: str = "scene") -> Scene:
    """Build a `Scene` from parsed YAML (dicts, lists, numbers), checking every field."""
    r = _Reader(source)
    if data is None:
        raise r.fail("scene", data, "a scene (the file is empty)")
    if not isinstance(data, dict):
        raise r.fail("scene", data, "a mapping starting with 'omnijump_scene: 1'")
    # The version first: a newer file may carry keys this version does not know.
    version = data.get("omnijump_scene")
    if type(version) is not int or version != SCENE_FORMAT_VERSION:
        raise r.fail(
            "omnijump_scene",
            version,
            f"the scene format version {SCENE_FORMAT_VERSION} (the only supported version)",
        )
    d = r.mapping(
        data,
        "",
        ("omnijump_scene", "boxes", "start"),
        ("name", "bounds_m", "ground_height_m", "goal"),
    )
    name = d.get("name", default_name)
    if not isinstance(name, str) or not name.strip() or len(name) > 200:
        raise r.fail("name", name, "a non-empty text of at most 200 characters")
    ground_m = r.number(d.get("ground_height_m", 0.0), "ground_height_m")
    if not isinstance(d["boxes"], list):
        raise r.fail("boxes", d["boxes"], "a list of boxes (may be empty: [])")
    boxes = tuple(r.box(b, f"boxes[{i}]") for i, b in enumerate(d["boxes"]))
    start = r.pose(d["start"], "start")
    goal = None if d.get("goal") is None else r.pose(d["goal"], "goal")
    if "bounds_m" in d:
        bd = r.mapping(d["bounds_m"], "bounds_m", ("x", "y"))
        bounds = Bounds(r.interval(bd["x"], "bounds_m.x"), r.interval(bd["y"], "bounds_m.y"))
    else:
        bounds = _default_bounds(boxes, [p for p in (start, goal) if p is not None])
    yaw_free = isinstance(d.get("goal"), dict) and "yaw_rad" not in d["goal"]
    try:
        return Scene(name.strip(), boxes, start, bounds, goal, ground_m, yaw_free)
    except InvalidInputError as exc:  # the scene's own checks: start in a box, overhangs
        raise SceneFileError(source, exc.field, _Short(exc.value), exc.expected) from None


def parse_scene(text: str, source: str = "<scene>", default_name: str = "scene") -> Scene:
    """Parse the text of a scene file; any problem is a `SceneFileError`."""
    if len(text) > MAX_FILE_BYTES:
        raise SceneFileError(source, "file", f"{len(text)} characters", "at most 1 MB")
    try:
        data = yaml.load(text, Loader=_SceneLoader)
    except _YamlTooLargeError as exc:
        raise SceneFileError(source, exc.field, exc.value, exc.expected) from None
    except yaml.MarkedYAMLError as exc:
        where = f"line {exc.problem_mark.line + 1}" if exc.problem_mark else "YAML"
        raise SceneFileError(source, where, _Short(exc.problem), "valid YAML") from None
    # The parser of untrusted text: whatever else it raises (a bad !!timestamp, a nesting
    # deeper than Python's stack, a huge !!int) is the file's fault, not omnijump's.
    except (yaml.YAMLError, ValueError, TypeError, OverflowError, RecursionError) as exc:
        raise SceneFileError(source, "YAML", _Short(str(exc)), "valid YAML") from None
    return scene_from_dict(data, source, default_name)


def load_scene(path: str | Path) -> Scene:
    """Read and check a scene file (``.yaml`` or ``.yml``)."""
    p = Path(path)
    src = str(p)
    if p.suffix.lower() not in SCENE_SUFFIXES:
        raise SceneFileError(src, "file name", p.name, "a scene file ending in .yaml or .yml")
    if not p.is_file():
        raise SceneFileError(src, "file", src, "an existing scene file (not found)")
    raw = _read_bytes(p, src)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise SceneFileError(src, "file", "undecodable bytes", "UTF-8 text") from None
    return parse_scene(text, src, default_name=p.stem)


def _read_bytes(p: Path, src: str) -> bytes:
    try:
        if p.stat().st_size > MAX_FILE_BYTES:
            raise SceneFileError(src, "file", f"{p.stat().st_size} bytes", "at most 1 MB")
        return p.read_bytes()
    except OSError as exc:
        raise SceneFileError(src, "file", exc.strerror, "a readable file") from None


def scene_to_dict(scene: Scene) -> dict[str, Any]:
    """The scene as the YAML mapping `scene_from_dict` reads (for writing files)."""

    def pose(p: Pose2) -> dict[str, float]:
        return {"x_m": p.x_m, "y_m": p.y_m, "yaw_rad": p.yaw_rad}

    out: dict[str, Any] = {
        "omnijump_scene": SCENE_FORMAT_VERSION,
        "name": scene.name,
        "bounds_m": {"x": list(scene.bounds.x_m), "y": list(scene.bounds.y_m)},
        "ground_height_m": scene.ground_height_m,
        "boxes": [
            {"center_m": list(b.center_m), "size_m": list(b.size_m), "yaw_rad": b.yaw_rad}
            for b in scene.boxes
        ],
        "start": pose(scene.start),
    }
    if scene.goal is not None:
        out["goal"] = pose(scene.goal)
        if scene.goal_yaw_free:
            del out["goal"]["yaw_rad"]
    return out
