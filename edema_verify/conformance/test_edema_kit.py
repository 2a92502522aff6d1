"""The conformance kit as pytest items (collected by the plugin when ``--edema-backend`` is given)."""
import pytest

from edema_verify.conformance import CHECKS, MARKERS, as_pytest_outcome, run_check


def pytest_generate_tests(metafunc):
    if "edema_check" not in metafunc.fixturenames:
        return
    specs = metafunc.config.getoption("edema_backend") or []
    params = [pytest.param(spec, name, id=f"{spec}::{name}",
                           marks=[getattr(pytest.mark, MARKERS[name])] if name in MARKERS else [])
              for spec in specs for name in CHECKS]
    metafunc.parametrize(("edema_spec", "edema_check"), params)


def test_edema_conformance(request, edema_spec, edema_check):
    from edema_verify.api import get_backend
    as_pytest_outcome(run_check(get_backend(edema_spec), edema_check, quick=not request.config.getoption("edema_full")))
