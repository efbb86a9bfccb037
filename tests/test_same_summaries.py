"""A fixed seed's summary on the memory transport is the same, field by field and float by float,
as the one the code gave before the 2D formation and before the speed-ups.

The files were recorded from the old code with ``scripts/record_summaries.py`` (the formation's
from the commit before it, for the testbeds; the speed-ups' from the commit before them, for the
testbeds, the field at 3, 10, 30 and 100 robots and the gate)."""

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
from record_summaries import CASES, case_id, summary_of  # noqa: E402

BEFORE_FORMATION = json.loads((ROOT / "tests/data/summaries_before_formation.json").read_text())
BEFORE_SPEED = json.loads((ROOT / "tests/data/summaries_before_speed.json").read_text())


def test_the_formation_file_covers_the_testbeds():
    assert BEFORE_FORMATION.keys() == {case_id(*c) for c in CASES["testbeds"]}


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES["all"], ids=[case_id(*c) for c in CASES["all"]])
def test_the_same_summary_as_before_the_formation_and_the_speed_ups(case):
    """The run now, against each file that recorded it (the testbeds are in both): every field
    recorded then is the same now; fields added since (the security and console counters) are
    additions only."""
    now = json.loads(json.dumps(summary_of(*case)))  # as the files hold it (tuples as lists)
    for name, recorded in (("before the formation", BEFORE_FORMATION), ("before the speed-ups", BEFORE_SPEED)):
        if case_id(*case) in recorded:
            before = recorded[case_id(*case)]
            assert {k: now.get(k) for k in before} == before, name
