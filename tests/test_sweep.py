"""hsi sweep: seeds and --vary, the summary's statistics, the table resumed, and the runs on a Dask
cluster: the same rows as in this process, none lost when a worker dies."""

import csv
import json
import os
import re
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from hsi.config import ConfigError
from hsi.nodes.sweep import Progress, SweepOptions, plan, sweep
from hsi.sweep.grid import Base, grid, parse_seeds, parse_vary, point_runs
from hsi.sweep.summary import aggregate, percentile, wilson
from hsi.sweep.table import SweepFolder, _read as read
from hsi.sweep.worker import run_spec
from tests.waiting import wait_for

REPO = Path(__file__).resolve().parents[1]
ENV = os.environ | {"PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""),
                    "DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED": "False", "DASK_DISTRIBUTED__ADMIN__TICK__INTERVAL": "1s"}
HSI = [sys.executable, "-m", "hsi"]
DASK = str(Path(sys.executable).with_name("dask"))


def same(a: dict, b: dict) -> bool:
    """Two rows alike but for the run's wall time."""
    return {k: v for k, v in a.items() if k != "wall_time_s"} == {k: v for k, v in b.items() if k != "wall_time_s"}


@pytest.mark.parametrize(("text", "seeds"), [
    ("0..3", [0, 1, 2, 3]), ("7", [7]), ("1,2,5", [1, 2, 5]), ("0..2, 9", [0, 1, 2, 9]), ("4..4", [4]),
])
def test_seed_syntax(text, seeds):
    assert parse_seeds(text) == seeds


@pytest.mark.parametrize("text", ["", "a", "3..1", "1,1", "-1", "0..", "1.5"])
def test_bad_seeds_are_one_line_errors(text):
    with pytest.raises(ConfigError) as e:
        parse_seeds(text)
    assert "\n" not in str(e.value)


def test_vary_makes_the_grid_in_the_order_given():
    vary = parse_vary(["robots=3,6", "safety=on,off", "delay=0.05"])
    assert vary == {"robots": ("3", "6"), "safety": ("on", "off"), "delay": ("0.05",)}
    assert grid(vary) == [{"robots": "3", "safety": "on", "delay": "0.05"}, {"robots": "3", "safety": "off", "delay": "0.05"},
                          {"robots": "6", "safety": "on", "delay": "0.05"}, {"robots": "6", "safety": "off", "delay": "0.05"}]
    assert grid({}) == [{}]
    assert parse_vary(["radio-range=1.5"]) == {"radio_range": ("1.5",)}


@pytest.mark.parametrize("text", ["robots", "speed=1,2", "robots=0", "robots=3,3", "safety=maybe", "loss=1", "delay=-1",
                                  "robots=", "perception=both", "faulty=1.5"])
def test_bad_vary_is_a_one_line_error(text):
    with pytest.raises(ConfigError) as e:
        parse_vary([text])
    assert "\n" not in str(e.value) and "--vary" in str(e.value)


def test_a_grid_point_that_cannot_run_is_named():
    with pytest.raises(ConfigError, match=r"at faulty=2"):
        point_runs(Base(), {"faulty": "2"}, [0])
    with pytest.raises(ConfigError, match=r"at delay=0.1"):
        point_runs(Base(agents="vector"), {"delay": "0.1"}, [0])
    runs = point_runs(Base(world="field"), {"robots": "5", "loss": "0.1"}, [0, 1])
    assert [r.key for r in runs] == [("5", "0.1", "0"), ("5", "0.1", "1")]
    assert runs[0].world.swarm.count == 5 and runs[0].loss == 0.1


def test_percentile_interpolates_between_ranks():
    assert percentile([3.0, 1.0, 2.0, 4.0, 5.0], 0.5) == 3.0
    assert percentile([0.0, 10.0], 0.25) == 2.5
    assert percentile([1.0, 2.0, 3.0], 0.0) == 1.0 and percentile([1.0, 2.0, 3.0], 1.0) == 3.0


def test_wilson_interval():
    assert wilson(10, 10) == (pytest.approx(0.7225, abs=1e-4), 1.0)
    assert wilson(0, 10) == (0.0, pytest.approx(0.2775, abs=1e-4))
    lo, hi = wilson(50, 100)
    assert lo == pytest.approx(0.4038, abs=1e-4) and hi == pytest.approx(0.5962, abs=1e-4)


def test_summary_of_hand_made_rows():
    rows = [
        {"seed": 0, "success": True, "collisions": 0, "min_clearance_m": 0.09, "sim_time_s": 20.0, "wall_time_s": 1.0, "spread_m": 0.3},
        {"seed": 1, "success": False, "collisions": 3, "min_clearance_m": -0.01, "sim_time_s": 120.0, "wall_time_s": 2.0, "spread_m": 0.5},
        {"seed": 2, "success": True, "collisions": 0, "min_clearance_m": 0.08, "sim_time_s": 22.0, "wall_time_s": 3.0, "spread_m": None},
    ]
    s = aggregate(rows)
    assert s["success_rate"] == pytest.approx(2 / 3) and s["success_ci95"] == list(wilson(2, 3))
    assert s["runs_with_collisions"] == 1 and s["collisions"]["total"] == 3
    assert s["min_clearance_m"]["min"] == -0.01 and s["min_clearance_m"]["p50"] == 0.08
    assert s["completion_time_s"] == {"min": 20.0, "p50": 21.0, "p95": pytest.approx(21.9), "max": 22.0}
    assert s["swarm"]["spread_m"] == 0.4  # the runs that have it


def test_the_table_is_resumed_and_a_cut_line_is_run_again(tmp_path):
    row = lambda seed: {"safety": "on", "seed": seed, "success": True, "reached": 3, "robots": 3, "collisions": 0,  # noqa: E731
                        "min_clearance_m": 0.1, "sim_time_s": 20.5, "wall_time_s": 0.3, "gestures": "Peace Palm", "spread_m": None}
    manifest = {"base": Base().as_dict(), "vary": {"safety": ["on"]}, "seeds": [0, 1, 2]}
    folder = SweepFolder(tmp_path, ["safety"])
    assert folder.open(manifest) == {}
    folder.append(row(0))
    folder.append(row(1))
    folder.close()
    text = (tmp_path / "runs.csv").read_text()
    (tmp_path / "runs.csv").write_text(text[:-12])  # the second row cut mid-write
    folder = SweepFolder(tmp_path, ["safety"])
    done = folder.open(manifest)
    folder.close()
    assert list(done) == [("on", "0")]
    assert done[("on", "0")]["success"] is True and done[("on", "0")]["sim_time_s"] == 20.5 and done[("on", "0")]["spread_m"] is None
    other = {**manifest, "vary": {"robots": ["3"]}}
    with pytest.raises(ConfigError, match="holds another sweep"):
        SweepFolder(tmp_path, ["robots"]).open(other)


@pytest.mark.slow
def test_a_sweep_started_again_runs_only_what_is_missing(tmp_path):
    opts = SweepOptions(base=Base(world="testbed3"), seeds=(0,), vary={"safety": ("on", "off")},
                        cluster="processes", jobs=1)
    first = sweep(opts, tmp_path)
    assert first["runs"] == 2
    seen: list[Progress] = []
    again = sweep(SweepOptions(**{**opts.__dict__, "seeds": (0, 1)}), tmp_path, seen.append)
    assert seen[0].done == 2 and seen[0].total == 4 and seen[-1].done == 4  # two found, two run
    table = list(csv.DictReader((tmp_path / "runs.csv").open()))
    assert sorted((r["safety"], r["seed"]) for r in table) == [("off", "0"), ("off", "1"), ("on", "0"), ("on", "1")]
    assert [p["params"] for p in again["points"]] == [{"safety": "on"}, {"safety": "off"}]
    assert {Path(p).name for p in again["plots"]} >= {"success_rate_vs_safety.png", "min_clearance_m_vs_safety.png"}
    assert json.loads((tmp_path / "summary.json").read_text())["runs"] == 4


@pytest.mark.slow
def test_a_local_dask_cluster_gives_the_rows_of_this_process(tmp_path):
    # the negative control without the filter: collisions, so rows differ by seed
    opts = SweepOptions(base=Base(world="testbed3", safety="off", plan="0:Peace"), seeds=(0, 1, 2), vary={"robots": ("3", "4")},
                        cluster="local", jobs=2)
    s = sweep(opts, tmp_path)
    table = {(r["robots"], r["seed"]): r for r in csv.DictReader((tmp_path / "runs.csv").open())}
    assert len(table) == 6 and s["runs"] == 6
    for spec in plan(opts)[::2]:  # half of them again, here
        alone = run_spec(spec)
        cluster_row = {c: read(text, c) for c, text in table[spec.key].items()}
        assert same(cluster_row, alone), spec.key
    assert any(r["collisions"] != "0" for r in table.values())


@pytest.mark.slow
def test_the_cli_writes_the_table_and_refuses_bad_input(tmp_path):
    ok = subprocess.run([*HSI, "sweep", "--world", "testbed3", "--seeds", "0..1", "--cluster", "processes", "--jobs", "1",
                         "--out", str(tmp_path), "--json"], capture_output=True, text=True, timeout=120, env=ENV)
    assert ok.returncode == 0, ok.stderr
    summary = json.loads(ok.stdout.strip().splitlines()[-1])
    assert summary["runs"] == 2 and summary["success_rate"] == 1.0
    assert len(list(csv.DictReader((tmp_path / "runs.csv").open()))) == 2
    for args in (["--seeds", "9..1"], ["--jobs", "0"], ["--world", "nowhere"], ["--robots", "0"], ["--agents", "gpu"],
                 ["--vary", "speed=1"], ["--vary", "robots=0,3"], ["--cluster", "mars"], ["--vary", "world=nowhere"],
                 ["--faulty", "1"]):
        bad = subprocess.run([*HSI, "sweep", *args], capture_output=True, text=True, timeout=60, env=ENV)
        assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1, (args, bad.stderr)


@pytest.mark.slow
def test_a_vector_sweep_gives_the_rows_of_a_coroutine_sweep(tmp_path):
    rows = {}
    for agents in ("coroutine", "vector"):
        opts = SweepOptions(base=Base(world="field", robots="25", agents=agents), seeds=(0, 1), cluster="processes", jobs=1)
        rows[agents] = [run_spec(s) for s in plan(opts)]
    assert all(same(a, b) for a, b in zip(rows["coroutine"], rows["vector"], strict=True))
    assert all(r["success"] for r in rows["vector"])


@pytest.mark.slow
def test_killing_one_of_two_workers_mid_sweep_loses_no_row(tmp_path):
    """A scheduler and two workers (no nanny: a killed worker stays dead), as on two machines; one
    worker killed once rows are coming in; the sweep ends with every row, on the other one."""
    procs = []
    try:
        sched = subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                  "--dashboard-address", "127.0.0.1:0"],
                                 stderr=subprocess.PIPE, text=True, env=ENV)
        procs.append(sched)
        said: list[str] = []  # the scheduler's log, read to its end by a thread (a full pipe would stall it)
        threading.Thread(target=lambda: said.extend(sched.stderr), daemon=True).start()
        found = lambda: next((m.group(1) for line in list(said)  # noqa: E731  ("Scheduler at:   tcp://127.0.0.1:PORT")
                              if (m := re.search(r"Scheduler at:\s+(tcp://127\.0\.0\.1:\d+)", line))), None)
        address = wait_for(lambda: found() or sched.poll() is not None, 60, "the scheduler's address")
        assert isinstance(address, str), said
        workers = [subprocess.Popen([DASK, "worker", address, "--nworkers", "1", "--nthreads", "1", "--no-nanny",
                                     "--host", "127.0.0.1", "--no-dashboard",
                                     "--dashboard-address", "127.0.0.1:0"], stderr=subprocess.DEVNULL, env=ENV)
                   for _ in range(2)]
        procs += workers
        out = tmp_path / "sweep"
        run = subprocess.Popen([*HSI, "sweep", "--world", "testbed3", "--seeds", "0..7", "--vary", "safety=on,off",
                                "--cluster", address, "--out", str(out), "--json"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
        procs.append(run)
        rows = lambda: len(list(csv.DictReader((out / "runs.csv").open()))) if (out / "runs.csv").exists() else 0  # noqa: E731
        wait_for(lambda: rows() >= 2 or run.poll() is not None, 120, "two rows of the sweep")
        assert run.poll() is None, run.communicate()
        workers[0].send_signal(signal.SIGKILL)
        at_kill = rows()
        stdout, stderr = run.communicate(timeout=240)
        assert run.returncode == 0, stderr
        assert at_kill < 16  # it died mid-sweep
        table = list(csv.DictReader((out / "runs.csv").open()))
        assert sorted((r["safety"], int(r["seed"])) for r in table) == sorted((s, i) for s in ("on", "off") for i in range(8))
        assert json.loads(stdout.strip().splitlines()[-1])["runs"] == 16
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.kill()
                p.wait(timeout=30)


@pytest.mark.slow
def test_no_scheduler_at_the_address_is_a_one_line_error(tmp_path):
    bad = subprocess.run([*HSI, "sweep", "--seeds", "0", "--cluster", "tcp://127.0.0.1:9", "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=60, env=ENV)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "no Dask scheduler" in bad.stderr, bad.stderr


@pytest.mark.slow
def test_a_sweep_killed_and_started_again_ends_with_every_row_once(tmp_path):
    args = [*HSI, "sweep", "--world", "testbed3", "--seeds", "0..5", "--cluster", "processes", "--jobs", "1", "--out", str(tmp_path)]
    first = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=ENV)
    try:
        rows = lambda: len(list(csv.DictReader((tmp_path / "runs.csv").open()))) if (tmp_path / "runs.csv").exists() else 0  # noqa: E731
        wait_for(lambda: rows() >= 2 or first.poll() is not None, 120, "two rows")
        first.send_signal(signal.SIGKILL)  # a crash, mid-sweep
        first.wait(timeout=30)
    finally:
        if first.poll() is None:
            first.kill()
    done_before = rows()
    assert 2 <= done_before < 6
    again = subprocess.run([*args, "--json"], capture_output=True, text=True, timeout=120, env=ENV)
    assert again.returncode == 0, again.stderr
    seeds = [int(r["seed"]) for r in csv.DictReader((tmp_path / "runs.csv").open())]
    assert sorted(seeds) == list(range(6))
    assert json.loads(again.stdout.strip().splitlines()[-1])["runs"] == 6


def test_a_sweeps_run_scans_on_one_thread():
    """A worker's run takes its one slot: its compiled scans run on one of numba's threads, and
    a scan outside a sweep on all of them (a fresh interpreter each)."""
    scan = ("from hsi.config import load_world\nfrom hsi.world.sim import World\nfrom hsi.world.lidar import Lidar\n"
            "import numba\nw = World(load_world('field', robots=300)); w.reset(seed=0)\n"
            "lidar = Lidar(w, w.cfg.robot.lidar, seed=0); lidar.compiled = True; lidar.returns(w.poses())\n"
            "print(numba.get_num_threads(), numba.config.NUMBA_NUM_THREADS)")
    for first, want in (("from hsi.sweep.worker import one_thread\none_thread()\n", "1"), ("", None)):
        out = subprocess.run([sys.executable, "-c", first + scan], capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, out.stderr
        threads, cores = out.stdout.split()
        assert threads == (want or cores)
