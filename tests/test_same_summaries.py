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


def test_the_formation_left_the_testbeds_alone():
    assert BEFORE_FORMATION.keys() == {case_id(*c) for c in CASES["testbeds"]}
    for key, summary in BEFORE_FORMATION.items():
        assert BEFORE_SPEED[key] == summary, key


@pytest.mark.parametrize("case", CASES["all"], ids=[case_id(*c) for c in CASES["all"]])
def test_the_same_summary_as_before_the_speed_ups(case):
    now = json.loads(json.dumps(summary_of(*case)))  # as the file holds it (tuples as lists)
    before = BEFORE_SPEED[case_id(*case)]
    # every field recorded then is the same now; fields added since (the security and console
    # counters) are additions only
    assert {k: now.get(k) for k in before} == before
