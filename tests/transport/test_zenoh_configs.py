"""The zenoh configurations users get: never multicast, never every interface."""

import json
import re
from pathlib import Path

import pytest
import zenoh

from hsi.transport.zenoh_bus import zenoh_config

def endpoints(conf: zenoh.Config, key: str) -> list[str]:
    """The endpoints that apply to the config's own mode (zenoh keeps a list per mode by default)."""
    value = json.loads(conf.get_json(key))
    if isinstance(value, list):
        return value
    mode = json.loads(conf.get_json("mode"))
    assert mode in value, f"{key}: no endpoints for mode {mode!r} in {value}"  # never an empty list by default
    return value[mode]


LOOPBACK = re.compile(r"(tcp|tls|udp|quic)/(127\.0\.0\.1|\[::1\]):\d+")


def test_the_loopback_rule_refuses_what_it_must():
    for bad in ("tcp/0.0.0.0:7447", "tcp/[::]:7447", "tcp/127.0.0.1.example.com:7447", "tcp/127.0.0.10:7447",
                "tcp/192.168.1.10:7447", "tcp/localhost:7447"):
        assert not LOOPBACK.fullmatch(bad), bad
    assert LOOPBACK.fullmatch("tcp/127.0.0.1:7447") and LOOPBACK.fullmatch("tls/[::1]:0")


FILES = sorted((Path(__file__).parents[2] / "configs" / "zenoh").glob("*.json5"))


def test_there_are_shipped_configs():
    assert {f.name for f in FILES} >= {"hub.json5", "robot.json5"}


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_shipped_configs_scout_no_multicast_and_stay_on_loopback(path):
    conf = zenoh.Config.from_file(str(path))
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False
    mode = json.loads(conf.get_json("mode"))
    listen, connect = endpoints(conf, "listen/endpoints"), endpoints(conf, "connect/endpoints")
    if mode == "client":
        assert listen == [] and connect, (listen, connect)  # a client listens nowhere and connects somewhere
    else:
        assert listen, "a router or peer that listens on zenoh's default would listen on every interface"
    bad = [e for e in listen + connect if not LOOPBACK.fullmatch(e)]
    assert bad == [], bad


@pytest.mark.parametrize("mode", ["peer", "client", "router"])
def test_built_configs_scout_no_multicast_and_listen_on_loopback_only(mode):
    conf = zenoh_config(mode)
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False
    listen = endpoints(conf, "listen/endpoints")
    if mode == "client":
        assert listen == []  # a client listens nowhere
    else:
        assert listen == ["tcp/127.0.0.1:0"]  # an ephemeral port on loopback, never every interface


def test_a_file_keeps_its_own_mode_unless_told(tmp_path):
    conf = zenoh_config(None, file=FILES[0])
    assert json.loads(conf.get_json("mode")) == json.loads(zenoh.Config.from_file(str(FILES[0])).get_json("mode"))
    assert json.loads(zenoh_config("peer", file=FILES[0]).get_json("mode")) == "peer"
