"""The console's commands: one-line errors with exit code 2, and a replay served back into the page."""

import asyncio
import json
import socket

import aiohttp
import pytest

from hsi.config import TransportConfig, load_world
from hsi.console.recording import read_recording, summarise_recording
from hsi.messages import RobotState
from hsi.console.server import ConsoleOptions
from hsi.nodes.console import replay_node
from hsi.nodes.run import RunOptions, run
from tests.processes import hsi
from tests.waiting import stopped, until

pytestmark = pytest.mark.xdist_group("console-cli")  # its recorded run, made once: one worker runs the module


@pytest.mark.parametrize("args, says", [
    (["replay", "no/such.mcap"], "no such recording"),
    (["run", "--console", "--console-listen", "localhost", "--no-out"], "HOST:PORT"),
    (["console", "--console-listen", "127.0.0.1:99999"], "HOST:PORT"),
    (["replay", "README.md"], "not a readable MCAP"),
])
@pytest.mark.slow
def test_user_errors_are_one_line_and_exit_2(args, says):
    p = hsi(*args)
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert says in p.stderr and len(p.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_a_port_in_use_is_a_one_line_error():
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        p = hsi("run", "--console", "--console-listen", f"127.0.0.1:{busy.getsockname()[1]}", "--no-out")
    assert p.returncode == 2 and "cannot listen" in p.stderr and len(p.stderr.strip().splitlines()) == 1


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    summary = asyncio.run(run(RunOptions(world=load_world("testbed3"), transport=TransportConfig(kind="memory"), out=out,
                                         video=False)))
    return out / "run.mcap", summary


@pytest.mark.slow
def test_replay_prints_the_summary_of_the_recording(recording):
    path, summary = recording
    p = hsi("replay", str(path), "--json")
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)
    assert s["gestures"] == summary["gestures"] and s["reached"] == summary["reached"]
    assert s == summarise_recording(path)


@pytest.mark.slow
async def test_a_replay_plays_into_the_console_and_seeks(recording):
    path, summary = recording
    urls = []
    task = asyncio.create_task(replay_node(path, ConsoleOptions(port=0), speed=1.0, announce=urls.append))
    try:
        await until(lambda: urls, 10, "the replay's console URL", poll_s=0.02)
        async with aiohttp.ClientSession() as http:
            async with http.get(urls[0] + "api/state") as r:
                first = await r.json()
            assert first["map"]["name"] == "testbed3" and first["live"] is False
            assert first["replay"]["end"] > first["replay"]["start"]
            async with http.ws_connect(urls[0] + "ws") as ws:
                await ws.send_str(json.dumps({"type": "seek", "t": first["replay"]["end"]}))
                async with asyncio.timeout(10):
                    while True:
                        snap = json.loads((await ws.receive()).data)
                        if snap["status"] and snap["status"]["final"]:
                            break
        assert [g["gesture"] for g in snap["gestures"]] == summary["gestures"]
        last = {}  # each robot's last recorded state: what the page must show after a seek to the end
        for r in read_recording(path):
            if r.topic.endswith("/state"):
                st = RobotState.model_validate_json(r.data)
                last[st.robot] = st.mode.value
        assert [r["state"]["mode"] for r in snap["robots"]] == [last[i] for i in range(3)]
        assert "done" in last.values()
        assert snap["status"]["reached"] == summary["reached"]
    finally:
        await stopped(task)
