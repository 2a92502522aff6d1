"""pytest plugin of the conformance kit (registered under the ``pytest11`` entry point).

``pytest --edema-backend SPEC`` (repeatable) adds the kit's checks for that backend to the
session as test items, one per check, marked ``convergence`` (manufactured orders),
``properties`` (the physical properties) or ``slow`` (the stiff sweep), so
``pytest -m convergence --edema-backend pkg.mod:Class`` runs the project's convergence
suite against that backend. Expected failures declared by the backend xfail strictly
(an expected failure that passes fails). The terminal summary ends with the kit's
count line per backend; ``--junitxml`` writes the usual JUnit report. Without
``--edema-backend`` the plugin only registers the markers.
"""
from __future__ import annotations

import os

KIT = os.path.join(os.path.dirname(__file__), "test_edema_kit.py")
_MARKERS = {"convergence": "observed-order studies on manufactured/exact solutions",
            "properties": "hypothesis property-based suites",
            "slow": "long-running work excluded from quick runs"}


def pytest_addoption(parser):
    g = parser.getgroup("edema-verify")
    g.addoption("--edema-backend", action="append", default=[], metavar="SPEC",
                help="run the edema-verify conformance kit against this backend (name or package.module:Class)")
    g.addoption("--edema-full", action="store_true", help="the kit's full samples (default: quick)")


_RESULTS: dict = {}


def pytest_configure(config):
    for name, what in _MARKERS.items():
        config.addinivalue_line("markers", f"{name}: {what}")
    if config.getoption("edema_backend"):
        config.args.append(KIT)


def pytest_runtest_logreport(report):
    if "test_edema_conformance[" not in report.nodeid:
        return
    if report.when == "call" or (report.when == "setup" and report.skipped):
        spec = report.nodeid.split("[", 1)[1].rsplit("::", 1)[0]
        status = "xfail" if hasattr(report, "wasxfail") else report.outcome
        _RESULTS.setdefault(spec, []).append(status)


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    results = _RESULTS
    if not results:
        return
    from . import summary_line
    for spec, st in results.items():
        c = {k: st.count(k) for k in ("passed", "failed", "skipped", "xfail")}
        terminalreporter.write_line(summary_line(spec, c["passed"], c["failed"], c["skipped"], c["xfail"]))
