"""Bad files of every kind (world and robot TOML, per-robot parameters, zenoh JSON5, tracker
calibrations, plan strings), fuzzed: the loader accepts the file or raises its one error type
with one line that names the file (and the field, where a field is at fault); through the CLI
that line goes to stderr with exit code 2, never a traceback."""

import json
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hsi.config import AgentParams, ConfigError, WorldConfig, load_agent_params, load_world
from hsi.operator.plan import PlanError, format_plan, parse_plan
from hsi.tracker.calibration import Calibration, CalibrationError
from hsi.transport.zenoh_bus import zenoh_config
from tests.processes import hsi
from tests.fuzz.budget import FUZZ

ROOT = Path(__file__).resolve().parents[2]
EXTRA = "\ndt = 0.01\nodom_rate = 10.0\nclearance_every = 1\ngoal_tolerance = 0.08\n"
TB3 = (ROOT / "configs/worlds/testbed3.toml").read_text().replace("time_limit_s = 120.0", "time_limit_s = 120.0" + EXTRA)
TB3 += "max_v = 0.22\nv0 = 0.15\nradius = 0.105\nkp = 4.0\nwaypoints = 10\n[operator]\nhold_s = 1.0\nfps = 30.0\ntrigger = \"mean\"\n"
LINES = TB3.splitlines()
ASSIGNED = [i for i, line in enumerate(LINES) if re.match(r"^[\w-]+\s*=", line) and not line.startswith("description")]
LITERALS = ["inf", "-inf", "nan", "0", "-0.0", "1e308", "-1e308", "5e-324", "1e-300", "99999999999999999999", "-1", "10001",
            '"x"', '""', '"auto"', "true", "[1, 2]", "[]", "[[1, 2], [3]]", "{a = 1}", "1979-05-27", "2.0", "0.5", "3",
            '"0:Peace;0.1:Fits"', '"1:Peace;0.5:Palm"', '"soon:Peace"', "[[0.1, 0.2]]", "[[2, 1]]", "[["]
edits = st.lists(st.tuples(st.sampled_from(ASSIGNED), st.sampled_from(LITERALS)), min_size=1, max_size=3)
byte_edits = st.lists(st.tuples(st.integers(0, len(TB3)), st.binary(min_size=1, max_size=4)), min_size=1, max_size=4)


def one_line_naming(e: Exception, path) -> str:
    text = str(e)
    assert "\n" not in text and str(path) in text, text
    return text


def as_written(loaded: dict, written: dict, where: tuple = ()) -> None:
    """Every value the file wrote is the value loaded (the robot's profile name aside: it is
    replaced by the profile's values): a loader that accepts a file must not change what it says."""
    for k, v in written.items():
        if where == ("robot",) and k == "profile":
            continue
        assert k in loaded, (where, k)
        if isinstance(v, dict):
            as_written(loaded[k], v, (*where, k))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            assert len(loaded[k]) == len(v), (where, k)
            for a, b in zip(loaded[k], v):
                as_written(a, b, (*where, k))
        else:
            assert loaded[k] == v, (where, k, loaded[k], v)  # (a NaN that loads fails here too)


def builds(cfg: WorldConfig) -> None:
    """What a run does with a world that loaded: its derived values and every robot's parameters."""
    assert cfg.width > 0 and cfg.control_steps >= 1
    for i in range(cfg.swarm.count):
        AgentParams.from_world(cfg, i)
    parse_plan(cfg.plan)


@FUZZ


@given(edits)
def test_a_world_file_with_bad_values_is_one_line_naming_file_and_field(tmp_path_factory, changes):
    path = tmp_path_factory.mktemp("w") / "world.toml"
    lines = list(LINES)
    for i, value in changes:
        lines[i] = f"{lines[i].split('=')[0].strip()} = {value}"
    path.write_text("\n".join(lines) + "\n")
    try:
        cfg = load_world(path)
    except ConfigError as e:
        text = one_line_naming(e, path)
        fields = {lines[i].split("=")[0].strip() for i, _ in changes}
        named = any(f in text for f in fields) or "invalid TOML" in text or "(top level)" in text or " < " in text
        assert named, text
        return
    builds(cfg)
    as_written(cfg.model_dump(mode="json"), tomllib.loads(path.read_text()))


@FUZZ


@given(byte_edits)
def test_a_world_file_with_bytes_changed_is_one_line_naming_the_file(tmp_path_factory, changes):
    path = tmp_path_factory.mktemp("w") / "world.toml"
    data = bytearray(TB3.encode())
    for pos, junk in changes:
        data[pos:pos] = junk
    path.write_bytes(bytes(data))
    try:
        cfg = load_world(path)
    except ConfigError as e:
        one_line_naming(e, path)
        return
    builds(cfg)
    as_written(cfg.model_dump(mode="json"), tomllib.loads(bytes(data).decode()))


@FUZZ


@given(st.dictionaries(st.sampled_from(["rank", "start_x", "goal_x", "spacing", "y_offset", "min_spacing", "max_spacing",
                                        "controller", "robot", "unknown"]),
                       st.one_of(st.floats(), st.integers(-10**20, 10**20), st.text(max_size=4), st.booleans(),
                                 st.dictionaries(st.sampled_from(["kp", "v0", "max_v", "junk"]), st.floats(), max_size=2)),
                       max_size=4))
def test_a_robot_parameter_file_is_loaded_or_one_line(tmp_path_factory, fields):
    path = tmp_path_factory.mktemp("p") / "robot0.toml"
    lines, tables = [], []
    for k, v in fields.items():
        if isinstance(v, dict):
            tables += [f"[{k}]", *(f"{kk} = {toml_value(vv)}" for kk, vv in v.items())]
        else:
            lines.append(f"{k} = {toml_value(v)}")
    path.write_text("\n".join(lines + tables) + "\n")
    try:
        params = load_agent_params(load_world("testbed3"), 0, path)
    except ConfigError as e:
        one_line_naming(e, path)
        return
    assert params.robot == 0  # the file may not make robot 0 another robot
    as_written(params.model_dump(mode="json"), {k: v for k, v in tomllib.loads(path.read_text()).items() if k != "robot"})


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return {"nan": "nan", "inf": "inf", "-inf": "-inf"}.get(repr(v), repr(v))
    if isinstance(v, str):
        return json.dumps(v)
    return str(v)


anything = st.one_of(st.floats(), st.integers(-10**30, 10**30), st.text(max_size=3), st.none(), st.booleans(),
                     st.lists(st.floats(), max_size=4))
matrix = st.one_of(st.lists(st.one_of(st.lists(anything, max_size=4), anything), max_size=4), anything,
                   st.lists(st.lists(st.floats(), min_size=3, max_size=3), min_size=3, max_size=3))
calibration = st.fixed_dictionaries({"floor_from_pixel": matrix}, optional={
    "marker_size_m": anything, "dictionary": st.one_of(st.text(max_size=12), anything, st.just("DICT_4X4_50")),
    "robots": st.one_of(st.dictionaries(st.text(max_size=3), anything, max_size=3), anything),
    "heading_offset_deg": anything, "image_size": st.one_of(st.lists(anything, max_size=3), anything),
    "rms_error_m": anything, "junk": anything})


@FUZZ


@given(calibration)
def test_a_calibration_file_is_usable_or_one_line(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("c") / "cam.json"
    path.write_text(json.dumps(data, allow_nan=True))
    try:
        calib = Calibration.load(path)
    except CalibrationError as e:
        one_line_naming(e, path)
        return
    # the map loaded is the file's: a pixel lands where the file's matrix puts it
    h = np.array(data["floor_from_pixel"], dtype=float)
    u, v, w = h @ [10.0, 20.0, 1.0]
    floor = calib.to_floor(np.array([[10.0, 20.0]]))
    assert floor.shape == (1, 2) and np.allclose(floor[0], [u / w, v / w], rtol=1e-12, atol=0, equal_nan=False)
    for k in ("marker_size_m", "dictionary", "heading_offset_deg", "rms_error_m"):
        if k in data:
            assert getattr(calib, k) == data[k], k


@FUZZ


@given(st.binary(max_size=200) | st.text(max_size=200).map(str.encode))
def test_a_zenoh_config_file_of_junk_is_one_line_naming_the_file(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("z") / "z.json5"
    path.write_bytes(data)
    try:
        conf = zenoh_config("client", file=path)
    except ConfigError as e:
        one_line_naming(e, path)
        return
    assert json.loads(conf.get_json("mode")) == "client"  # the caller's mode wins over the file's


json5_values = st.one_of(st.integers(), st.text(max_size=5), st.booleans(), st.none(), st.lists(st.integers(), max_size=2))


@FUZZ


@given(st.dictionaries(st.sampled_from(["mode", "connect", "listen", "scouting", "mdoe", "transport", "id"]), json5_values, max_size=3))
def test_a_zenoh_config_of_wrong_fields_is_one_line(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("z") / "z.json5"
    path.write_text(json.dumps(data))
    try:
        conf = zenoh_config("client", file=path)
    except ConfigError as e:
        one_line_naming(e, path)
        return
    assert json.loads(conf.get_json("mode")) == "client"  # the caller's mode wins over the file's
    if "id" in data:  # a field the file sets is the one loaded
        assert json.loads(conf.get_json("id")) == data["id"]


@FUZZ


@given(st.text(max_size=80) | st.lists(st.sampled_from(["0", "0.3", "-1", "nan", "1e999", ":", ";", ",", "Peace", "Fits",
                                                          "palm", "None", " ", "\n", "x"]), max_size=12).map("".join))
def test_a_plan_string_parses_or_is_one_line(text):
    try:
        steps = parse_plan(text)
    except PlanError as e:
        assert "\n" not in str(e)
        return
    assert steps and all(s.at >= 0 and s.gestures for s in steps)
    # what was read is what the text says: written back and read again, the same steps
    assert parse_plan(format_plan(steps)) == steps
    assert all(g.lower() in text.lower() for step in steps for g in step.gestures)  # every gesture read is in the text


# -- the same through the CLI: one line on stderr, exit code 2 ---------------------------------

@pytest.mark.parametrize("name, make, args, message", [
    ("world", lambda p: p.write_text(TB3.replace("length = 2.5", "length = inf")), ["run", "--no-out", "--world", "{p}"], "arena.length"),
    ("world", lambda p: p.write_text(TB3.replace('profile = "burger"', "profile = 3")), ["run", "--no-out", "--world", "{p}"], "robot.profile"),
    ("world", lambda p: p.write_text(TB3.replace("radius = 0.105", "radius = 5e-324")), ["robot", "--id", "0", "--world", "{p}"], "robot.radius"),
    ("world", lambda p: p.write_text(TB3.replace("0.3:Palm", "0.3:Plam")), ["operator", "--world", "{p}"], "plan: plan step"),
    ("params", lambda p: p.write_text("kp = nan\n"), ["robot", "--id", "0", "--params", "{p}"], "kp"),
    ("zenoh", lambda p: p.write_text('{ mode: "client", connect: { endpoints: 5 } }'), ["status", "--zenoh-config", "{p}"], "line 1, column"),
    ("zenoh", lambda p: p.write_text('{ mdoe: "client" }'), ["robot", "--id", "0", "--zenoh-config", "{p}"], "unknown field `mdoe`"),
    ("calibration", lambda p: p.write_text('{"floor_from_pixel": [[0,0,0],[0,0,0],[0,0,0]]}'), ["track", "--source", "x", "--calib", "{p}"], "all zeros"),
    ("calibration", lambda p: p.write_text('{"floor_from_pixel": [[1,0,0],[0,1,0],[0,0,1]], "heading_offset_deg": NaN}'),
     ["track", "--source", "x", "--calib", "{p}"], "heading_offset_deg"),
])
@pytest.mark.slow
def test_the_cli_says_one_line_and_exits_2(tmp_path, name, make, args, message):
    suffix = {"world": ".toml", "params": ".toml", "zenoh": ".json5", "calibration": ".json"}[name]
    path = tmp_path / f"bad{suffix}"
    make(path)
    p = hsi(*[a.format(p=path) for a in args])
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr, p.stderr
    assert str(path) in p.stderr and message in p.stderr, p.stderr


