"""The key space's one table of message kinds: every kind's keys are read back as that kind,
under any prefix, and keys outside the table are no kind."""

import pytest

from hsi.messages import CmdVelBatch, Odom, OdomBatch, Override, Scan, ScanBatch
from hsi.transport import Keys


def example_key(keys: Keys, expr: str) -> str:
    return expr.replace("**", "robot/3").replace("*", "17")


@pytest.mark.parametrize("prefix", ["hsi", "lab/a"])
def test_every_kinds_keys_are_read_back_as_that_kind(prefix):
    keys = Keys(prefix)
    kinds = keys.kinds()
    assert {"gesture", "estop", "resume", "odom", "cmd_vel", "state", "odom_batch", "cmd_vel_batch", "world_status", "eyes",
            "frame", "map", "presence", "scan", "scan_batch", "decision", "vote", "camera", "hand", "grammar"} == set(kinds)
    for name, kind in kinds.items():
        assert keys.kind(example_key(keys, kind.expr)).name == name, name


def test_the_batches_and_the_robot_keys_carry_their_messages():
    keys = Keys()
    assert keys.kind(keys.odom_batch).message is OdomBatch and keys.kind(keys.cmd_vel_batch).message is CmdVelBatch
    assert keys.kind(keys.odom(4)).message is Odom and keys.kind(keys.estop).message is Override is keys.kind(keys.resume).message
    assert keys.kind("hsi/alive").name == "presence"  # a recording's presence channel
    assert keys.kind(keys.scan(4)).message is Scan and keys.kind(keys.scan_batch).message is ScanBatch


@pytest.mark.parametrize("key", ["hsi/robot/3/pose", "hsi/robot/3/twist", "hsi/robot/x/odom", "hsi/robot/3/odom/more",
                                 "other/gesture", "hsi/gesture/log", "hsi/robot", "hsi/swarm/odomx"])
def test_keys_outside_the_table_are_no_kind(key):
    assert Keys().kind(key) is None
