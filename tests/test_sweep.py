"""hsi sweep: seed syntax, the summary's statistics, a parallel sweep equal to runs one by one."""

import csv
import json
import subprocess
import sys

import pytest

from hsi.config import ConfigError, load_world, with_safety
from hsi.nodes.sweep import SweepOptions, aggregate, parse_seeds, percentile, run_one, sweep, write_table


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


def test_percentile_interpolates_between_ranks():
    assert percentile([3.0, 1.0, 2.0, 4.0, 5.0], 0.5) == 3.0
    assert percentile([0.0, 10.0], 0.25) == 2.5
    assert percentile([1.0, 2.0, 3.0], 0.0) == 1.0 and percentile([1.0, 2.0, 3.0], 1.0) == 3.0


def test_summary_of_hand_made_rows():
    rows = [
        {"seed": 0, "success": True, "collisions": 0, "min_clearance_m": 0.09, "sim_time_s": 20.0, "wall_time_s": 1.0},
        {"seed": 1, "success": False, "collisions": 3, "min_clearance_m": -0.01, "sim_time_s": 120.0, "wall_time_s": 2.0},
        {"seed": 2, "success": True, "collisions": 0, "min_clearance_m": 0.08, "sim_time_s": 22.0, "wall_time_s": 3.0},
    ]
    s = aggregate(load_world("testbed3"), rows)
    assert s["success_rate"] == pytest.approx(2 / 3)
    assert s["runs_with_collisions"] == 1 and s["collisions"]["total"] == 3
    assert s["min_clearance_m"]["min"] == -0.01 and s["min_clearance_m"]["p50"] == 0.08
    assert s["completion_time_s"] == {"min": 20.0, "p50": 21.0, "p95": pytest.approx(21.9), "max": 22.0}


@pytest.mark.slow
def test_a_parallel_sweep_equals_the_runs_one_by_one(tmp_path):
    world = with_safety(load_world("testbed3", plan="0:Peace"), False)  # the negative control without the filter: collisions, so rows differ by seed
    rows = sweep(SweepOptions(world=world, seeds=(0, 1, 2), jobs=2))
    assert [r["seed"] for r in rows] == [0, 1, 2]
    for row in rows:
        alone = run_one(world, row["seed"])
        assert {k: v for k, v in row.items() if k != "wall_time_s"} == {k: v for k, v in alone.items() if k != "wall_time_s"}
    assert all(not r["success"] and r["collisions"] > 0 for r in rows)
    write_table(tmp_path, rows, aggregate(world, rows))
    table = list(csv.DictReader((tmp_path / "runs.csv").open()))
    assert [int(r["seed"]) for r in table] == [0, 1, 2]
    assert json.loads((tmp_path / "summary.json").read_text())["success_rate"] == 0.0


def test_the_cli_writes_the_table_and_refuses_bad_input(tmp_path):
    hsi = [sys.executable, "-m", "hsi"]
    ok = subprocess.run([*hsi, "sweep", "--world", "testbed3", "--seeds", "0..1", "--jobs", "1", "--out", str(tmp_path), "--json"],
                        capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0, ok.stderr
    summary = json.loads(ok.stdout.strip().splitlines()[-1])
    assert summary["runs"] == 2 and summary["success_rate"] == 1.0
    assert len(list(csv.DictReader((tmp_path / "runs.csv").open()))) == 2
    for args in (["--seeds", "9..1"], ["--jobs", "0"], ["--world", "nowhere"], ["--robots", "0"], ["--agents", "gpu"]):
        bad = subprocess.run([*hsi, "sweep", *args], capture_output=True, text=True, timeout=60)
        assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1, (args, bad.stderr)


def test_a_vector_sweep_gives_the_rows_of_a_coroutine_sweep():
    world = load_world("field", robots=25)
    rows = {agents: sweep(SweepOptions(world=world, seeds=(0, 1), jobs=1, agents=agents)) for agents in ("coroutine", "vector")}
    strip = [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rows["coroutine"]]
    assert strip == [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rows["vector"]]
    assert all(r["success"] for r in rows["vector"])
