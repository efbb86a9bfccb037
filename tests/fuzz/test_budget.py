"""The fuzz budget is given to the fuzz tests and to nothing else."""

from hypothesis import HealthCheck, settings

from tests.fuzz import test_config_files
from tests.fuzz.budget import FUZZ


def test_the_fuzz_tests_run_with_the_fuzz_settings():
    tests = [f for name, f in vars(test_config_files).items() if name.startswith("test_") and hasattr(f, "hypothesis")]
    assert len(tests) >= 7
    for f in tests:
        used = f._hypothesis_internal_use_settings
        assert (used.max_examples, used.deadline, used.derandomize) == (FUZZ.max_examples, None, True), f.__name__


def test_the_fuzz_settings_leave_the_processs_default_alone():
    """(Loaded as the process's profile, they gave every property test elsewhere no deadline and
    derandomised examples, depending on which tests ran first.) Hypothesis itself picks "default",
    or "ci" where a CI variable is set; the process's settings stay that profile's."""
    name = settings.get_current_profile_name()
    assert name in ("default", "ci")
    assert repr(settings.default) == repr(settings.get_profile(name))
    assert HealthCheck.filter_too_much not in settings.default.suppress_health_check
