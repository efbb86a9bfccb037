"""Hypothesis settings for the fuzz tests, given to each of them (``@FUZZ``), never loaded as
the process's profile: property tests elsewhere keep their own settings, whichever tests run
first. A fixed budget (``HSI_FUZZ_EXAMPLES``, default 100 per test), deterministic (a failure
reproduces), no deadline (zenoh and a loaded 2-core machine make per-example time
meaningless), no example database written into the tree. ``scripts/bench_security.py`` runs the
same strategies with 10 000 random cases per key."""

import os

from hypothesis import HealthCheck, settings

FUZZ = settings(
    max_examples=int(os.environ.get("HSI_FUZZ_EXAMPLES", "100")), deadline=None, derandomize=True, database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large],
)
