"""The command line as a user meets it: a subprocess, its stdout, stderr and exit code."""

import asyncio
import json
from pathlib import Path

import pytest
from tests.processes import hsi


@pytest.mark.slow
def test_run_prints_a_summary_and_json_last(tmp_path):
    p = hsi("run", "--world", "testbed3", "--transport", "memory", "--json", "--out", str(tmp_path / "r"))
    assert p.returncode == 0, p.stderr
    lines = p.stdout.strip().splitlines()
    assert "testbed3: SUCCESS" in lines[0]
    summary = json.loads(lines[-1])
    for field in ("world", "success", "reached", "collisions", "min_clearance_m", "sim_time_s", "wall_time_s", "gestures"):
        assert field in summary
    assert summary["success"] is True and summary["world"] == "testbed3"
    assert (tmp_path / "r" / "trajectory.png").stat().st_size > 1000


def test_a_failed_scenario_still_exits_zero():
    p = hsi("run", "--world", "testbed3", "--transport", "memory", "--plan", "0:Peace", "--eyes", "label", "--json", "--no-out")
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout.strip().splitlines()[-1])["success"] is False


def bad_world(tmp_path: Path, text: str) -> str:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return str(path)


TB3 = (Path(__file__).parents[1] / "configs" / "worlds" / "testbed3.toml").read_text()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--world", "atlantis"], "unknown world 'atlantis'"),
        (["--plan", "0:Peace;0.3:Palm,Fits"], "unknown gesture 'Fits'"),
        (["--plan", "soon:Peace"], "is not a distance"),
        (["--plan", "1:Peace;0.5:Palm"], "must not decrease"),
        (["--transport", "carrier-pigeon"], "--transport: use memory or zenoh, not 'carrier-pigeon'"),
        (["--robots", "0", "--world", "field"], "--robots must be at least 1"),
        (["--agents", "threads"], "--agents: use coroutine or vector, not 'threads'"),
        (["--agents", "vector"], "needs --transport memory"),  # (the default transport is zenoh)
        (["--agents", "vector", "--transport", "memory", "--loss", "0.1"], "use --agents coroutine"),
        (["--plan", "fuzz:soon"], "fuzz needs an integer seed"),
        (["--plan", "@2:Peace;@1:Palm"], "times must not decrease"),
        (["--safety", "maybe"], "--safety: use on or off"),
        (["--perception", "telepathy"], "--perception: use central or onboard"),
        (["--faulty", "1"], "it needs --perception onboard"),
        (["--perception", "onboard", "--faulty", "3"], "--faulty 3: needs 0 <= K < N = 3"),
        (["--perception", "onboard", "--radio-range", "-1"], "--radio-range must be positive"),
        (["--perception", "onboard", "--agents", "vector", "--transport", "memory"], "it needs the scripted operator and --agents coroutine"),
        (["--perception", "onboard", "--weights", "nowhere.onnx"], "nowhere.onnx"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(args, message):
    p = hsi("run", "--no-out", *args)
    assert p.returncode == 2
    assert message in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda t: t.replace("spacing = 0.6", "spacing = -0.6"), "swarm.spacing"),
        (lambda t: t.replace("[arena]", "[arena\n"), "invalid TOML"),
        (lambda t: t.replace('profile = "burger"', 'profile = "burger"\nv0 = 9.0'), "v0"),
        (lambda t: t.replace("x = 1.5", "x = 3.5"), "wall at x = 3.5"),
    ],
)
def test_invalid_config_values_are_one_line_errors(tmp_path, edit, message):
    p = hsi("run", "--no-out", "--world", bad_world(tmp_path, edit(TB3)))
    assert p.returncode == 2, p.stdout
    assert message in p.stderr and "Traceback" not in p.stderr


@pytest.mark.parametrize(
    "args, message",
    [
        (["run", "--trigger", "first"], "--trigger: use mean or last, not 'first'"),
        (["operator", "--recognizer", "LANDMARKS"], "--recognizer landmarks reads a camera"),  # (as before: in any case)
        (["sweep", "--agents", "threads"], "--agents: use coroutine or vector, not 'threads'"),
        (["world", "--safety", "maybe"], "--safety: use on or off, not 'maybe'"),
        (["robot", "--id", "0", "--perception", "telepathy"], "--perception: use central or onboard, not 'telepathy'"),
        (["operator", "--eyes", "x-ray"], "--eyes: use render or label, not 'x-ray'"),
        (["train", "--recognizer", "skin"], "--recognizer: use silhouette or landmarks, not 'skin'"),
        (["run", "--robots", "three"], "--robots: Input should be a valid integer"),
    ],
)
def test_a_choice_typer_refuses_is_one_line(args, message):
    """The choices are enums that typer checks (`hsi.config`'s), each refusal one line in our words."""
    p = hsi(*args)
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert p.stderr == f"error: {message}\n" or message in p.stderr and p.stderr.count("\n") == 1, p.stderr
    assert "Traceback" not in p.stderr and "╭" not in p.stderr


def test_keys_init_into_a_folder_it_cannot_make_is_one_line(tmp_path):
    """(As root every folder can be made, so: a folder under a file.)"""
    (tmp_path / "a-file").write_text("")
    p = hsi("keys", "init", str(tmp_path / "a-file" / "keys"))
    assert p.returncode == 2, p.stdout
    assert p.stderr == f"error: cannot make the key folder {tmp_path / 'a-file' / 'keys'}: Not a directory\n"


def test_status_to_a_closed_port_is_one_line_in_our_words():
    from hsi.transport.zenoh_bus import free_port

    port = free_port()  # nothing listens there
    p = hsi("status", "--connect", f"tcp/127.0.0.1:{port}", "--duration", "0.5", timeout=60)
    assert p.returncode == 2, p.stdout
    assert p.stderr.startswith(f"error: cannot connect to tcp/127.0.0.1:{port}: nothing there accepted the connection")
    assert p.stderr.count("\n") == 1 and ".rs" not in p.stderr and "Traceback" not in p.stderr, p.stderr


# every command a user can call, with an option only its own help shows
COMMANDS = {
    "run": "--transport", "sweep": "--seeds", "world": "--wait", "robot": "--ros2-odom", "operator": "--source", "track": "--calib",
    "calibrate": "--image", "hub": "--listen", "status": "--duration", "train": "--preset", "eval": "--weights", "classify": "--json",
    "console": "--record", "replay": "--speed",
    "keys": "init",
    "adapt": "--labels", "export": "--int8",
}


def test_help_on_every_command():
    import typer
    from typer.testing import CliRunner

    from hsi.cli import app

    runner = CliRunner()
    top = runner.invoke(app, ["--help"], terminal_width=200)
    assert top.exit_code == 0
    assert set(typer.main.get_command(app).commands) == set(COMMANDS)  # none missing from this test
    for command in COMMANDS:
        assert f"│ {command} " in top.output  # each listed, with its summary
    for command, option in COMMANDS.items():
        r = runner.invoke(app, [command, "--help"], terminal_width=200)
        assert r.exit_code == 0, (command, r.output)
        assert option in r.output, command


@pytest.mark.parametrize(
    "args, message",
    [
        (["run", "--no-out", "--source", "camera:7"], "cannot open camera 7"),
        (["operator", "--source", "camera:7"], "cannot open camera 7"),
        (["operator", "--source", "camera:0", "--silhouette", "chroma"], "--silhouette: use threshold or background"),
        (["run", "--no-out", "--eyes", "telepathy"], "--eyes: use render or label, not 'telepathy'"),
        (["track", "--source", "camera:7", "--calib", "missing.toml"], "calibration file not found"),
    ],
)
def test_camera_and_vision_errors_are_one_line(args, message):
    p = hsi(*args)
    assert p.returncode == 2
    assert message in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1, p.stderr  # no OpenCV warnings, no traceback


def test_run_with_onboard_perception_and_a_faulty_robot():
    p = hsi("run", "--world", "field", "--robots", "4", "--transport", "memory", "--perception", "onboard", "--faulty", "1",
            "--json", "--no-out")
    assert p.returncode == 0, p.stderr
    assert "onboard perception: every robot its own eyes; the swarm agreed on Peace Palm Fist C Peace Palm Fist L Peace" in p.stdout
    s = json.loads(p.stdout.strip().splitlines()[-1])
    assert s["success"] and s["perception"] == "onboard" and s["sequences_agree"]
    assert len(s["agreement"]["faulty"]) == 1


# the options renamed so that each name means one thing (docs/running.md#renamed-options): the
# old spelling still works, with a one-line note on stderr, and the value goes where the new goes
@pytest.mark.parametrize(
    "args, note, then",
    [
        (["run", "--no-out", "--operator", "camera:7"], "note: --operator SPEC on hsi run is now --source SPEC",
         "error: cannot open camera 7"),
        (["robot", "--id", "0", "--perception", "onboard", "--eyes", "camera:7"],
         "note: --eyes SPEC on hsi robot is now --source SPEC", "error: cannot open camera 7"),
        (["console", "--listen", "127.0.0.1:99999"], "note: --listen HOST:PORT on hsi console is now --console-listen HOST:PORT",
         "error: console address '127.0.0.1:99999'"),
        (["replay", "README.md", "--console", "--listen", "127.0.0.1:99999"],
         "note: --listen HOST:PORT on hsi replay is now --console-listen HOST:PORT", "error: console address '127.0.0.1:99999'"),
        (["track", "--frames", "3", "--source", "camera:7", "--calib", "missing.toml"],
         "note: --frames N on hsi track is now --count N", "error: calibration file not found"),
        (["track", "--frames", "3", "--count", "4", "--source", "camera:7", "--calib", "missing.toml"],
         "note: --frames N on hsi track is now --count N", "error: --frames is the old name of --count: give --count alone"),
    ],
)
def test_an_old_spelling_still_works_with_a_note(args, note, then):
    p = hsi(*args)
    assert p.returncode == 2, (p.stdout, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 2 and lines[0] == note and lines[1].startswith(then), p.stderr


def test_the_new_spellings_print_no_note():
    p = hsi("robot", "--id", "0", "--perception", "onboard", "--source", "camera:7")
    assert p.returncode == 2 and p.stderr == "error: cannot open camera 7\n", p.stderr


def test_track_frames_reaches_the_tracker_as_its_count(monkeypatch):
    """What ``hsi track --frames N`` (the old spelling) and ``--count N`` hand the tracker node: the same count."""
    from typer.testing import CliRunner

    import hsi.nodes.common
    import hsi.nodes.scenario
    import hsi.nodes.tracker
    import hsi.tracker.calibration
    from hsi.cli import app

    asked = []

    async def tracker_node(frames, calibration, net, **limits):
        asked.append(limits["max_frames"])

    monkeypatch.setattr(hsi.tracker.calibration.Calibration, "load", staticmethod(lambda path: object()))
    monkeypatch.setattr(hsi.nodes.scenario, "open_frames", lambda spec: object())
    monkeypatch.setattr(hsi.nodes.tracker, "tracker_node", tracker_node)
    monkeypatch.setattr(hsi.nodes.common, "run_until_signalled", lambda main: asyncio.run(main))
    runner = CliRunner()
    old = runner.invoke(app, ["track", "--source", "camera:0", "--calib", "c.toml", "--frames", "5"])
    new = runner.invoke(app, ["track", "--source", "camera:0", "--calib", "c.toml", "--count", "6"])
    assert (old.exit_code, new.exit_code) == (0, 0), (old.output, new.output)
    assert asked == [5, 6]
    assert "note: --frames N on hsi track is now --count N" in old.output and "note:" not in new.output
