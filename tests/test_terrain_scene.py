"""Scene files: the examples load, every mistake names its field, no input crashes the loader."""

import math
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from omnijump.errors import InvalidInputError, SceneFileError
from omnijump.geometry import Pose2
from omnijump.robot import Robot
from omnijump.sim import build_scene
from omnijump.terrain import load_scene, parse_scene
from omnijump.terrain.scene_file import ROBOT_FOOTPRINT_HALF_M, scene_from_dict, scene_to_dict

SCENES = Path(__file__).resolve().parents[1] / "scenes"
EXAMPLES = sorted(SCENES.glob("*.yaml"))

GOOD = """
omnijump_scene: 1
name: lateral-jump
bounds_m: {x: [-1.0, 4.0], y: [-1.5, 1.5]}
ground_height_m: 0.0
boxes:
  - center_m: [1.5, 0.54, 0.10]
    size_m: [4.0, 0.80, 0.20]
    yaw_rad: 0.0
start: {x_m: 0.0, y_m: -0.03, yaw_rad: 0.0}
goal: {x_m: 2.0, y_m: 0.60}
"""


def test_the_issue_example_loads_with_its_values() -> None:
    scene = parse_scene(GOOD)
    assert scene.name == "lateral-jump"
    assert scene.bounds.x_m == (-1.0, 4.0) and scene.bounds.y_m == (-1.5, 1.5)
    (box,) = scene.boxes
    assert box.center_m == (1.5, 0.54, 0.10) and box.size_m == (4.0, 0.80, 0.20)
    assert scene.start == Pose2(0.0, -0.03, 0.0)
    assert scene.goal == Pose2(2.0, 0.60, 0.0)
    assert scene.goal_height_m == pytest.approx(0.20)  # the goal stands on the platform
    assert scene.surface_height_m(0.0, -0.03) == 0.0


def test_the_repository_ships_the_example_scenes() -> None:
    names = {p.stem for p in EXAMPLES}
    assert {
        "lateral-jump",
        "rotational-jump",
        "staircase",
        "two-jumps",
        "unreachable-goal",
        "rotated-platform",
        "ledge-turn",
        "up-and-down",
    } <= names
    for path in EXAMPLES:
        scene = load_scene(path)
        assert scene.name == path.stem and scene.boxes and scene.goal is not None
    rotated = load_scene(SCENES / "rotated-platform.yaml")
    assert any(abs(math.sin(b.yaw_rad)) > 0.3 for b in rotated.boxes)


def test_defaults_and_a_round_trip() -> None:
    scene = parse_scene(
        "omnijump_scene: 1\nboxes: [{center_m: [2, 0, 0.1], size_m: [1, 1, 0.2]}]\n"
        "start: {x_m: 0, y_m: 0}\n",
        default_name="from-file",
    )
    assert scene.name == "from-file" and scene.goal is None and scene.ground_height_m == 0.0
    # Default bounds: everything plus 1 m.
    assert scene.bounds.x_m == (-1.0, 3.5) and scene.bounds.y_m == (-1.5, 1.5)
    again = scene_from_dict(yaml.safe_load(yaml.safe_dump(scene_to_dict(scene))))
    assert again == scene
    # YAML 1.2 numbers: 1e-1 is a number, not the string PyYAML's YAML 1.1 makes of it.
    small = parse_scene(GOOD.replace("ground_height_m: 0.0", "ground_height_m: 1e-1"))
    assert small.ground_height_m == pytest.approx(0.1)


def test_the_scene_builds_the_same_mujoco_world(robot: Robot) -> None:
    scene = load_scene(SCENES / "rotated-platform.yaml")
    model = build_scene(robot, scene.boxes, ground_height_m=scene.ground_height_m)
    import mujoco

    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    gid = model.geom("box_0").id
    top = data.geom_xpos[gid][2] + model.geom_size[gid][2]
    assert top == pytest.approx(scene.surface_height_m(*scene.boxes[0].center_m[:2]))


def test_the_footprint_covers_the_standing_robot(robot: Robot) -> None:
    feet = robot.site_positions_world(robot.stand_qpos)
    r = robot.foot_radius_m
    hx, hy = ROBOT_FOOTPRINT_HALF_M
    assert np.all(np.abs(feet[:, 0]) + r <= hx) and np.all(np.abs(feet[:, 1]) + r <= hy)
    assert hx - (np.abs(feet[:, 0]).max() + r) < 0.03  # and is not much larger


def _edit(text: str, old: str, new: str) -> str:
    assert old in text
    return text.replace(old, new)


BAD_CASES = [
    ("", ("scene", "empty")),
    ("# only a comment\n", ("scene", "empty")),
    ("[1, 2]", ("scene", "mapping")),
    (_edit(GOOD, "omnijump_scene: 1", "omnijump_scene: 2"), ("omnijump_scene", "version")),
    (_edit(GOOD, "omnijump_scene: 1", "omnijump_scene: '1'"), ("omnijump_scene",)),
    (_edit(GOOD, "omnijump_scene: 1\n", ""), ("omnijump_scene",)),
    (_edit(GOOD, "name: lateral-jump", "colour: red"), ("colour", "unknown key")),
    (_edit(GOOD, "yaw_rad: 0.0\nstart", "yaw: 0.0\nstart"), ("boxes[0].yaw", "unknown key")),
    (
        _edit(GOOD, "size_m: [4.0, 0.80, 0.20]", "size_m: [4.0, 0.0, 0.20]"),
        ("boxes[0].size_m", "positive"),
    ),
    (
        _edit(GOOD, "size_m: [4.0, 0.80, 0.20]", "size_m: [4.0, -1, 0.20]"),
        ("boxes[0].size_m", "positive"),
    ),
    (
        _edit(GOOD, "size_m: [4.0, 0.80, 0.20]", "size_m: [4.0, 0.80]"),
        ("boxes[0].size_m", "3 numbers"),
    ),
    (
        _edit(GOOD, "center_m: [1.5, 0.54, 0.10]", "center_m: [1.5, .nan, 0.10]"),
        ("boxes[0].center_m[1]", "finite"),
    ),
    (
        _edit(GOOD, "center_m: [1.5, 0.54, 0.10]", "center_m: [1.5, .inf, 0.10]"),
        ("boxes[0].center_m[1]", "finite"),
    ),
    (
        _edit(GOOD, "center_m: [1.5, 0.54, 0.10]", "center_m: [1.5, abc, 0.10]"),
        ("boxes[0].center_m[1]", "a number"),
    ),
    (
        _edit(GOOD, "center_m: [1.5, 0.54, 0.10]", "center_m: [1.5, true, 0.10]"),
        ("boxes[0].center_m[1]", "a number"),
    ),
    (
        _edit(GOOD, "center_m: [1.5, 0.54, 0.10]", "center_m: [1.5, 0.54, 0.5]"),
        ("boxes[0].center_m", "standing on the ground"),
    ),
    (
        _edit(GOOD, "start: {x_m: 0.0, y_m: -0.03, yaw_rad: 0.0}", "start: {x_m: 9.0, y_m: 0.0}"),
        ("start", "inside bounds_m"),
    ),
    (
        _edit(GOOD, "goal: {x_m: 2.0, y_m: 0.60}", "goal: {x_m: 2.0, y_m: 9.0}"),
        ("goal", "inside bounds_m"),
    ),
    (
        _edit(GOOD, "start: {x_m: 0.0, y_m: -0.03, yaw_rad: 0.0}", "start: {x_m: 1.0, y_m: 0.1}"),
        ("start", "boxes[0]"),
    ),
    (
        _edit(GOOD, "start: {x_m: 0.0, y_m: -0.03, yaw_rad: 0.0}", "start: {x_m: 0.0}"),
        ("start.y_m", "required"),
    ),
    (_edit(GOOD, "start: {x_m: 0.0, y_m: -0.03, yaw_rad: 0.0}\n", ""), ("start", "required")),
    (
        _edit(
            GOOD,
            "bounds_m: {x: [-1.0, 4.0], y: [-1.5, 1.5]}",
            "bounds_m: {x: [4.0, -1.0], y: [-1.5, 1.5]}",
        ),
        ("bounds_m.x", "low < high"),
    ),
    (
        _edit(GOOD, "bounds_m: {x: [-1.0, 4.0], y: [-1.5, 1.5]}", "bounds_m: {x: [-1.0, 4.0]}"),
        ("bounds_m.y", "required"),
    ),
    ("omnijump_scene: 1\nboxes: 3\nstart: {x_m: 0, y_m: 0}\n", ("boxes", "list")),
    (_edit(GOOD, "name: lateral-jump", "name: ''"), ("name",)),
    (_edit(GOOD, "name: lateral-jump", "name: a\nname: b"), ("duplicate key",)),
    (_edit(GOOD, "ground_height_m: 0.0", "ground_height_m: [0"), ("valid YAML",)),
    (
        _edit(GOOD, "ground_height_m: 0.0", "ground_height_m: !!python/object:os.system ls"),
        ("valid YAML",),
    ),
    (
        _edit(GOOD, "ground_height_m: 0.0", "ground_height_m: 2020-99-99"),
        ("ground_height_m", "a number"),
    ),
    (
        _edit(GOOD, "ground_height_m: 0.0", "ground_height_m: !!timestamp 2020-99-99"),
        ("valid YAML",),
    ),
    (
        _edit(GOOD, "ground_height_m: 0.0", f"ground_height_m: {10**400}"),
        ("ground_height_m", "finite"),
    ),
]


@pytest.mark.parametrize(("text", "words"), BAD_CASES)
def test_bad_scenes_name_the_field(text: str, words: tuple[str, ...]) -> None:
    with pytest.raises(SceneFileError) as info:
        parse_scene(text, source="bad.yaml")
    message = str(info.value)
    assert message.startswith("bad.yaml: ")
    for word in words:
        assert word in message, message
    assert isinstance(info.value, InvalidInputError)  # so the CLI exits 2


def test_file_problems_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(SceneFileError, match="not found"):
        load_scene(tmp_path / "missing.yaml")
    with pytest.raises(SceneFileError, match=r"\.yaml or \.yml"):
        load_scene(tmp_path / "scene.json")
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"\xff\xfe\x00bad")
    with pytest.raises(SceneFileError, match="UTF-8"):
        load_scene(binary)
    folder = tmp_path / "folder.yaml"
    folder.mkdir()
    with pytest.raises(SceneFileError, match="not found"):
        load_scene(folder)


def _assert_loads_or_names_a_problem(text: str) -> None:
    try:
        parse_scene(text, source="fuzz.yaml")
    except SceneFileError as exc:
        assert str(exc).startswith("fuzz.yaml: ")


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.text(max_size=300))
def test_fuzz_any_text(text: str) -> None:
    _assert_loads_or_names_a_problem(text)


YAML_SYMBOLS = st.sampled_from(
    [
        "omnijump_scene: 1\n",
        "boxes:\n",
        "  - ",
        "center_m: ",
        "size_m: ",
        "start: ",
        "goal: ",
        "{x_m: 0, y_m: 0}",
        "[1, 2, 3]",
        "[0.5, 0.5, 0.5]",
        "bounds_m: {x: [-1, 4], y: [-1, 1]}\n",
        "yaw_rad: ",
        ".nan",
        "-1",
        "1e309",
        "&a ",
        "*a",
        "!!str ",
        "? ",
        ": ",
        "\n",
        "    ",
        "- ",
        "{",
        "}",
        "[",
        "]",
        ",",
        "'",
        '"',
        "null",
        "true",
        "name: x\n",
        "<<: ",
        "0x1F",
        "~",
    ]
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(YAML_SYMBOLS, max_size=40).map("".join))
def test_fuzz_scene_like_text(text: str) -> None:
    _assert_loads_or_names_a_problem(text)


VALUES = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(10**30), 10**30)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=5),
    lambda inner: (
        st.lists(inner, max_size=4)
        | st.dictionaries(
            st.sampled_from(["x_m", "y_m", "yaw_rad", "x", "y", "center_m", "size_m"]),
            inner,
            max_size=4,
        )
    ),
    max_leaves=12,
)


@settings(max_examples=300, deadline=None)
@given(
    st.sampled_from(["name", "bounds_m", "ground_height_m", "boxes", "start", "goal", "extra"]),
    VALUES,
)
def test_fuzz_one_field_of_a_good_scene(key: str, value: object) -> None:
    data = yaml.safe_load(GOOD)
    data[key] = value
    try:
        scene_from_dict(data, source="fuzz.yaml")
    except SceneFileError as exc:
        assert str(exc).startswith("fuzz.yaml: ")


def _alias_bomb(levels: int, field: str) -> str:
    """The issue's "billion laughs" scene: 9**levels values from a few hundred bytes."""
    lists = ["&a0 [lol,lol,lol,lol,lol,lol,lol,lol,lol]"] + [
        f"&a{i} [" + ",".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, levels)
    ]
    bomb = "[" + ", ".join(lists) + "]"
    if field == "name":
        return f"omnijump_scene: 1\nname: {bomb}\nboxes: []\nstart: {{x_m: 0, y_m: 0}}\n"
    if field == "center_m":
        box = f"{{center_m: {bomb}, size_m: [1, 1, 1]}}"
        return f"omnijump_scene: 1\nboxes: [{box}]\nstart: {{x_m: 0, y_m: 0}}\n"
    # merge keys: each mapping merges nine copies of the one before
    maps = ["&m0 {a: [lol,lol,lol,lol,lol,lol,lol,lol,lol]}"] + [
        f"&m{i} {{" + ", ".join(f"k{j}: *m{i - 1}" for j in range(9)) + "}"
        for i in range(1, levels)
    ]
    return (
        "omnijump_scene: 1\nboxes: []\nstart: {x_m: 0, y_m: 0}\n"
        f"goal: {{<<: [{', '.join(maps)}], x_m: 0, y_m: 0}}\n"
    )


@pytest.mark.parametrize("field", ["name", "center_m", "merge"])
def test_an_alias_bomb_is_refused_before_it_is_expanded(field: str) -> None:
    text = _alias_bomb(9, field)  # 387 million values: 55 s and 6 GB before the fix
    assert len(text) < 1000
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        with pytest.raises(SceneFileError) as info:
            parse_scene(text, source="bomb.yaml")
        elapsed = time.perf_counter() - t0
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert elapsed < 0.5 and peak < 10_000_000, (elapsed, peak)
    message = str(info.value)
    assert message.startswith("bomb.yaml: line ") and "aliases expanded" in message, message
    assert len(message) < 300


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("[" * 10_000 + "]" * 10_000, ("line 1", "33 levels of nesting", "at most 32")),
        ("a: &a [1, *a]\n", ("line 1", "*a", "no alias inside its own anchor")),
        (
            "x: &x 1\ny: [" + ", ".join(["*x"] * 10_001) + "]\n",
            ("line 2", "10001 aliases", "at most 10000"),
        ),
        ("x: " + "0," * 600_000, ("file", "at most 1 MB")),
    ],
)
def test_yaml_nesting_self_reference_and_alias_count_are_bounded(
    text: str, words: tuple[str, ...]
) -> None:
    t0 = time.perf_counter()
    with pytest.raises(SceneFileError) as info:
        parse_scene(text, source="big.yaml")
    assert time.perf_counter() - t0 < 2.0
    for word in words:
        assert word in str(info.value), str(info.value)


def test_a_scene_may_share_values_through_aliases() -> None:
    text = _edit(GOOD, "size_m: [4.0, 0.80, 0.20]", "size_m: &slab [4.0, 0.80, 0.20]")
    text = _edit(text, "start:", "  - {center_m: [1.5, -0.9, 0.1], size_m: *slab}\nstart:")
    scene = parse_scene(text)
    assert [b.size_m for b in scene.boxes] == [(4.0, 0.8, 0.2)] * 2
