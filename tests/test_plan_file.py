"""The plan file against hostile and careless input: the loader's rules (the scene loader's:
numbers are numbers, no unknown or duplicate keys, bounded sizes and nesting), fuzzed, and
`Plan.verify`'s refusal of positions off the map or off their surfaces."""

from __future__ import annotations

import copy
import json
import time
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from omnijump.errors import InputFileError
from omnijump.plan import PlanOptions, PlanSettings, plan_scene, terrain_of
from omnijump.plan.plan import MAX_WAYPOINTS, Plan, parse_plan, plan_from_dict
from omnijump.robust import JumpSelector
from omnijump.terrain import load_scene
from omnijump.terrain.surfaces import Terrain

SCENES = Path(__file__).resolve().parents[1] / "scenes"


@pytest.fixture(scope="module")
def lateral() -> tuple[Terrain, dict[str, Any]]:
    """The lateral-jump scene's terrain and its plan as the file holds it (walk, jump, walk)."""
    scene = load_scene(SCENES / "lateral-jump.yaml")
    terrain = terrain_of(scene)
    r = plan_scene(
        scene, PlanOptions(PlanSettings(seed=0)), terrain=terrain, selector=JumpSelector()
    )
    assert r.plan is not None
    data = json.loads(json.dumps(r.plan.to_dict()))
    assert [s["type"] for s in data["segments"]] == ["walk", "jump", "walk"]
    return terrain, data


def _problems(terrain: Terrain, data: dict[str, Any]) -> str:
    check = plan_from_dict(data, "p.json").verify(terrain, check_jfa=False)
    assert not check.ok
    return " ".join(check.problems)


def test_the_plan_verifies(lateral) -> None:
    terrain, data = lateral
    assert plan_from_dict(data).verify(terrain, check_jfa=False).ok


def test_a_walk_off_the_map_is_refused(lateral) -> None:
    """Look-ups clamp at the map's edge: a waypoint 1 km away passed, and execute walked."""
    terrain, good = lateral
    for x in (1000.0, 4.5, 5e6):  # the map ends at x = 4 m
        data = copy.deepcopy(good)
        data["segments"][2]["waypoints"].append([x, 0.6, 0.0])
        data["goal"] = [x, 0.6]
        t0 = time.perf_counter()
        text = _problems(terrain, data)
        assert "segment 2: waypoint" in text and "off the map" in text
        assert "the goal" in text
        assert time.perf_counter() - t0 < 2.0  # nothing walked towards x = 5e6 every 2 cm
    data = copy.deepcopy(good)
    data["start"] = [-30.0, 0.0, 0.0]
    data["segments"][0]["waypoints"][0] = [-30.0, 0.0, 0.0]
    assert "the start (-30, 0) is off the map" in _problems(terrain, data)


@pytest.mark.parametrize("value", [1e300, -1e8, 1e5 * 1e300])
def test_absurd_positions_are_refused_at_load(lateral, value: float) -> None:
    _, good = lateral
    data = copy.deepcopy(good)
    data["segments"][0]["waypoints"][1][0] = value
    with pytest.raises(InputFileError, match=r"segments\[0\]\.waypoints\[1\]\[0\].*finite number"):
        plan_from_dict(data, "p.json")


def test_a_jump_off_its_edge_or_surfaces_is_refused(lateral) -> None:
    terrain, good = lateral
    data = copy.deepcopy(good)
    data["segments"][1]["to_surface"] = 99  # a surface that does not exist
    assert "does not exist" in _problems(terrain, data)
    data = copy.deepcopy(good)
    for k in (0, 1):  # an edge the terrain does not have (frame, poses and walks moved with it)
        data["segments"][1]["edge"][k][0] += 0.3
    assert "no edge of the terrain" in _problems(terrain, data)
    data = copy.deepcopy(good)
    data["segments"][0]["height_m"] = 0.5  # the executor walks at this height
    assert "height" in _problems(terrain, data)


def test_segments_out_of_order_are_refused(lateral) -> None:
    terrain, good = lateral
    data = copy.deepcopy(good)
    data["segments"] = [good["segments"][i] for i in (0, 2, 1)]
    assert "does not" in _problems(terrain, data)
    data["segments"] = [good["segments"][1], good["segments"][1]]
    assert not plan_from_dict(data).verify(terrain, check_jfa=False).ok


def _edit(good: dict[str, Any], path: tuple[Any, ...], value: Any) -> dict[str, Any]:
    data = copy.deepcopy(good)
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return data


@pytest.mark.parametrize(
    ("path", "value", "words"),
    [
        (("segments", 0, "surface"), "0", "segments[0].surface"),  # strings for numbers
        (("segments", 0, "surface"), True, "segments[0].surface"),
        (("segments", 0, "surface"), 0.5, "segments[0].surface"),
        (("segments", 0, "height_m"), "0.0", "segments[0].height_m"),
        (("segments", 1, "params", "d_i_m"), "0.3", "segments[1].params.d_i_m"),
        (("segments", 1, "gamma_sigma"), "2", "segments[1].gamma_sigma"),
        (("segments", 1, "from_surface"), -1, "segments[1].from_surface"),
        (("segments", 0, "waypoints", 0), ["0", 0, 0], "segments[0].waypoints[0][0]"),
        (("segments", 0, "speed"), 1.0, "segments[0].speed: expected no unknown key"),
        (("segments", 1, "params", "h"), 1.0, "segments[1].params.h"),
        (("extra",), 1, "extra: expected no unknown key"),
        (("omnijump_plan",), True, "omnijump_plan"),
        (("omnijump_plan",), "1", "omnijump_plan"),
        (("scene",), ["a"], "scene"),
        (("stats",), {"a": {"b": 1}}, "stats.a"),
        (("stats",), [1], "stats"),
        (("goal",), [1.0, 2.0, 3.0], "goal"),
    ],
)
def test_the_loader_has_the_scene_loaders_rules(lateral, path, value, words: str) -> None:
    _, good = lateral
    with pytest.raises(InputFileError) as info:
        plan_from_dict(_edit(good, path, value), "p.json")
    assert str(info.value).startswith("p.json: ")
    assert words in str(info.value)


def test_missing_keys_are_named(lateral) -> None:
    _, good = lateral
    for path in (("start",), ("segments", 0, "waypoints"), ("segments", 1, "gamma_sigma")):
        data = copy.deepcopy(good)
        node = data
        for key in path[:-1]:
            node = node[key]
        del node[path[-1]]
        with pytest.raises(InputFileError, match="required"):
            plan_from_dict(data, "p.json")


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ('{"omnijump_plan": 1, "omnijump_plan": 1}', "omnijump_plan: expected no duplicate key"),
        ('{"a": {"x": 1, "x": 2}}', "x: expected no duplicate key"),
        ('{"omnijump_plan": NaN}', "NaN and Infinity are not JSON"),
        ('{"omnijump_plan": -Infinity}', "NaN and Infinity"),
        ("[" * 100_000 + "]" * 100_000, "levels"),  # a RecursionError in the parser
        ('{"a": ' * 50_000 + "1" + "}" * 50_000, "levels"),
        ('{"omnijump_plan": ' + "9" * 5000 + "}", "JSON"),  # past int's digit limit
        ('{"omnijump_plan": 1e999}', "omnijump_plan"),
        ("{", "line 1"),
        ("", "line 1"),
        ('"[[[[[[[[[[[[[[[[[[[[[["', "plan"),  # brackets in strings do not nest
    ],
)
def test_bad_json_is_refused(text: str, words: str) -> None:
    with pytest.raises(InputFileError) as info:
        parse_plan(text, "p.json")
    assert str(info.value).startswith("p.json: ")
    assert words in str(info.value)


def test_huge_files_and_lists_are_refused(lateral, tmp_path: Path) -> None:
    _, good = lateral
    data = copy.deepcopy(good)
    data["segments"][2]["waypoints"] += [[2.0, 0.6, 0.0]] * MAX_WAYPOINTS
    with pytest.raises(InputFileError, match=r"segments: expected at most 10000"):
        plan_from_dict(data, "p.json")
    big = tmp_path / "big.json"
    big.write_text('{"omnijump_plan": 1, "segments": [' + "[0,0,0]," * 2_000_000 + "]}")
    t0 = time.perf_counter()
    with pytest.raises(InputFileError, match="at most 10 MB"):
        Plan.load(big)
    assert time.perf_counter() - t0 < 1.0
    with pytest.raises(InputFileError, match="not found"):
        Plan.load(tmp_path / "missing.json")
    with pytest.raises(InputFileError, match="not a regular file"):
        Plan.load(tmp_path)  # a folder
    binary = tmp_path / "binary.json"
    binary.write_bytes(b"\xff\xfe{}")
    with pytest.raises(InputFileError, match="UTF-8"):
        Plan.load(binary)


def test_the_round_trip_still_loads(lateral, tmp_path: Path) -> None:
    terrain, good = lateral
    plan = plan_from_dict(good)
    back = Plan.load(plan.save(tmp_path / "plan.json"))
    assert back.to_dict() == plan.to_dict()
    assert back.verify(terrain, check_jfa=False).ok


# ---------------------------------------------------------------------- fuzzing
JSON_VALUES = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(10**30), 10**30)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=5),
    lambda inner: (
        st.lists(inner, max_size=4)
        | st.dictionaries(
            st.sampled_from(["type", "surface", "waypoints", "x", "params", "edge", "d_i_m"]),
            inner,
            max_size=4,
        )
    ),
    max_leaves=12,
)


def _loads_or_names_a_problem(data: Any) -> None:
    try:
        plan_from_dict(data, "fuzz.json")
    except InputFileError as exc:
        assert str(exc).startswith("fuzz.json: ")


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(JSON_VALUES)
def test_fuzz_any_json_value(value: Any) -> None:
    _loads_or_names_a_problem(value)


def _paths(node: Any, here: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [here] if here else []
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, (*here, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += _paths(v, (*here, i))
    return out


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_fuzz_mutations_of_a_real_plan(lateral, data: st.DataObject) -> None:
    """One to three fields of a real plan replaced, deleted or given a sibling; what loads
    verifies or names its problems (no exception but the file's)."""
    terrain, good = lateral
    plan = copy.deepcopy(good)
    for _ in range(data.draw(st.integers(1, 3))):
        paths = _paths(plan)
        if not paths:
            break
        path = data.draw(st.sampled_from(paths))
        parent = plan
        for key in path[:-1]:
            parent = parent[key]
        action = data.draw(st.sampled_from(["replace", "delete", "add"]))
        if action == "replace":
            parent[path[-1]] = data.draw(JSON_VALUES)
        elif action == "delete":
            del parent[path[-1]]
        elif isinstance(parent, dict):
            parent[data.draw(st.text(max_size=3))] = data.draw(JSON_VALUES)
        else:
            parent.append(data.draw(JSON_VALUES))
    try:
        loaded = plan_from_dict(plan, "fuzz.json")
    except InputFileError as exc:
        assert str(exc).startswith("fuzz.json: ")
        return
    loaded.verify(terrain, check_jfa=False)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(
        st.sampled_from(
            [
                '{"omnijump_plan": 1',
                '"segments": [',
                "]",
                "}",
                "{",
                "[",
                ",",
                ":",
                '"type"',
                '"walk"',
                '"jump"',
                '"waypoints"',
                "[0, 0, 0]",
                "NaN",
                "1e999",
                '"',
                "\\",
                "-",
                '"start": [0, 0, 0]',
                '"goal": [1, 1]',
                "null",
                "true",
                "0",
                "\n",
            ]
        ),
        max_size=40,
    ).map("".join)
)
def test_fuzz_plan_like_text(text: str) -> None:
    try:
        parse_plan(text, "fuzz.json")
    except InputFileError as exc:
        assert str(exc).startswith("fuzz.json: ")


def test_walks_too_long_to_check_are_refused_quickly(lateral) -> None:
    """9000 waypoints back and forth along the corridor: 1.35 million poses, half a minute
    of checking, are refused at once."""
    terrain, good = lateral
    data = copy.deepcopy(good)
    wps = data["segments"][2]["waypoints"]
    wps[1:1] = [[0.5 + 3 * (k % 2), 0.6, 0.0] for k in range(9000)]
    t0 = time.perf_counter()
    assert "more than the 500000 checked" in _problems(terrain, data)
    assert time.perf_counter() - t0 < 2.0


def test_a_device_is_not_a_plan() -> None:
    with pytest.raises(InputFileError, match="not a regular file"):
        Plan.load("/dev/zero")  # read whole, it never ends


def test_jump_parameters_beyond_physical_sense_are_the_files_error(lateral) -> None:
    _, data = lateral
    bad = copy.deepcopy(data)
    bad["segments"][1]["params"]["h_obs_m"] = 50.0
    with pytest.raises(InputFileError, match=r"p\.json: segments\[1\]\.params\.h_obs_m"):
        plan_from_dict(bad, "p.json")
