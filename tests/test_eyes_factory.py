"""One factory of eyes (issue 26): ``hsi robot``'s own eyes and a simulated onboard robot's get the
same temporal filter for the same camera rate, scaled from the 30 frames/s windows."""

import asyncio

import pytest

from hsi.config import AgentParams, TransportConfig, load_world, with_perception
from hsi.transport import MemoryBus
from hsi.vision.config import FilterConfig
from hsi.vision.filter import filter_at


async def robot_process_eyes(monkeypatch, cfg, robot: int = 0):
    """The eyes ``hsi robot --perception onboard`` (`hsi.nodes.robot.robot_node`) hands its eyes
    task, caught on their way in (its bus in memory, its agent a stub)."""
    import hsi.nodes.onboard
    import hsi.nodes.robot

    got = {}

    async def no_bus(*args, **kwargs):
        return MemoryBus()

    async def no_agent(*args, **kwargs):
        return None

    async def catch(bus, keys, robot, eyes, sight, **kwargs):
        got["eyes"] = eyes

    monkeypatch.setattr(hsi.nodes.robot, "node_bus", no_bus)
    monkeypatch.setattr(hsi.nodes.robot, "run_agent", no_agent)
    monkeypatch.setattr(hsi.nodes.onboard, "run_eyes", catch)
    await asyncio.wait_for(hsi.nodes.robot.robot_node(AgentParams.from_world(cfg, robot), TransportConfig(kind="zenoh")), 60)
    return got["eyes"]


def durations(cfg: FilterConfig, fps: float) -> list[float]:
    return [cfg.window / fps, cfg.switch_window / fps, cfg.release_window / fps]


async def test_the_robot_process_and_the_simulated_robot_filter_a_15_fps_camera_alike(monkeypatch):
    from hsi.nodes.onboard import onboard_options

    cfg = with_perception(load_world("testbed3"), "onboard")
    assert cfg.perception.camera_fps == 15.0  # (the Pi camera's rate in every world here)
    real = (await robot_process_eyes(monkeypatch, cfg)).filter.cfg
    simulated = onboard_options(cfg).eyes(0).filter.cfg
    assert real == simulated
    assert real != FilterConfig()  # not the windows counted at 30 frames/s
    # each window spans at least its 30 frames/s duration, and less than one frame more
    for at15, at30 in zip(durations(real, 15.0), durations(FilterConfig(), 30.0)):
        assert at30 <= at15 < at30 + 1 / 15


@pytest.mark.parametrize("fps", [10.0, 15.0, 25.0, 60.0])
def test_the_filter_keeps_its_durations_and_shares_of_votes_at_any_rate(fps):
    base, cfg = FilterConfig(), filter_at(fps)
    for at_fps, at30 in zip(durations(cfg, fps), durations(base, 30.0)):
        assert at30 - 1e-9 <= at_fps < at30 + 1 / fps
    for votes, window, v30, w30 in ((cfg.min_votes, cfg.window, base.min_votes, base.window),
                                    (cfg.switch_votes, cfg.switch_window, base.switch_votes, base.switch_window),
                                    (cfg.release_votes, cfg.release_window, base.release_votes, base.release_window)):
        assert 1 <= votes <= window
        assert abs(votes / window - v30 / w30) <= 1 / window  # the same share, to a vote


def test_the_filter_at_30_fps_is_the_config_itself():
    custom = FilterConfig(window=1, min_votes=1, switch_window=4, switch_votes=3)
    assert filter_at(30.0) == FilterConfig() and filter_at(30.0, custom) == custom
