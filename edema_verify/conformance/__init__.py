"""The conformance kit: grade any backend (yours included) by the checks the suite's own pass.

>>> from edema_verify.conformance import check_backend        # doctest: +SKIP
>>> report = check_backend("fd")                              # doctest: +SKIP
>>> print(report.summary_line())                              # doctest: +SKIP
edema-verify conformance: fd: 9 checks, 9 passed, 0 failed, 0 skipped, 0 expected failures -> PASS

:func:`check_backend` runs every check of :data:`~edema_verify.conformance.checks.CHECKS`
that applies and returns pass/fail per check with a one-line reason, in the manner of
scikit-learn's ``check_estimator``. A check is skipped only when the backend's
``serves`` excludes what it needs; a backend may declare an expected failure with a
reason (``Backend.expected_failures = {check: reason}``), which is printed; an expected
failure that passes is reported as a failure (the declaration is stale). Nothing turns
the kit green by skipping: a backend that serves nothing fails ``honours_serves``.

The checks follow the geometry in ``serves``: a backend serving radial scenes (pairs) is
graded by the radial checks exactly as before; one serving axisymmetric lesion scenes
(triples ``(kinematics, "steady", "axisymmetric")``) by the same named checks made for
that geometry (:mod:`edema_verify.conformance.lesion`: the exact off-centre reference,
manufactured (ρ, z) cases, rays at d = 0 against spectral, lesion-scene properties); a
check with no version for a geometry is skipped as "not applicable" with the reason.

In a test module::

    from edema_verify.conformance import parametrize_checks

    @parametrize_checks("mypkg.solver:MyBackend")
    def test_edema_conformance(check):
        check()

or, with the pytest plugin (installed with edema-verify), ``pytest --edema-backend
mypkg.solver:MyBackend`` (add ``-m convergence`` or ``-m properties`` for those
suites alone; ``--junitxml=report.xml`` for CI).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

from .checks import CHECKS, CheckFailed, NotApplicable

__all__ = ["check_backend", "CheckResult", "KitReport", "parametrize_checks", "run_check", "as_pytest_outcome", "CHECKS",
           "MARKERS", "summary_line", "release_memory"]

#: the pytest marker of each check (so ``-m convergence`` / ``-m properties`` select them)
MARKERS = {"manufactured_convergence": "convergence", "dynamic_convergence": "convergence",
           "properties": "properties", "stiff_sweep": "slow"}


@dataclass
class CheckResult:
    name: str
    status: str            # passed | failed | skipped | xfail | xpass
    reason: str
    seconds: float = 0.0


@dataclass
class KitReport:
    backend: str
    results: list = field(default_factory=list)

    def counts(self) -> dict:
        c = {s: 0 for s in ("passed", "failed", "skipped", "xfail", "xpass")}
        for r in self.results:
            c[r.status] += 1
        return c

    @property
    def ok(self) -> bool:
        c = self.counts()
        return c["failed"] == 0 and c["xpass"] == 0 and c["passed"] > 0

    def summary_line(self) -> str:
        c = self.counts()
        return summary_line(self.backend, c["passed"], c["failed"] + c["xpass"], c["skipped"], c["xfail"])

    def table(self) -> str:
        lines = [f"{r.name:<26} {r.status.upper():<8} {r.seconds:7.1f} s  {r.reason}" for r in self.results]
        return "\n".join(lines + [self.summary_line()])


def summary_line(backend, passed, failed, skipped, xfail) -> str:
    """The kit's count line (CLI, :class:`KitReport` and the pytest plugin alike); an expected
    failure that passed counts as failed."""
    n = passed + failed + skipped + xfail
    ok = failed == 0 and passed > 0
    return (f"edema-verify conformance: {backend}: {n} checks, {passed} passed, {failed} failed, {skipped} skipped, "
            f"{xfail} expected failures -> {'PASS' if ok else 'FAIL'}")


_trim = None


def release_memory():
    """Hand freed memory back to the operating system (between checks and between the stiff
    sweep's cases). glibc keeps freed buffers below its dynamic mmap threshold in the heap, so
    the large reference solves of successive stiff cases stacked up: the quick kit on spectral
    held 1.2 GB after its sweep although its live data was under 100 MB. A no-op without glibc."""
    import gc
    global _trim
    gc.collect()
    if _trim is None:
        try:
            import ctypes
            import ctypes.util
            _trim = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").malloc_trim
        except (OSError, AttributeError, TypeError):
            _trim = False
    if _trim:
        _trim(0)


def _backend(spec):
    from ..api import get_backend
    return get_backend(spec)


def run_check(be, name, quick=True) -> CheckResult:
    """One check on a backend instance, as a :class:`CheckResult`."""
    expected = dict(getattr(be, "expected_failures", {}) or {})
    t0 = time.perf_counter()
    try:
        info = CHECKS[name](be, quick=quick)
        status, reason = "passed", info or "ok"
    except NotApplicable as exc:
        status, reason = "skipped", f"not applicable: {exc}"
    except (CheckFailed, AssertionError) as exc:
        status, reason = "failed", " ".join(str(exc).split())[:300]
    except Exception as exc:            # a crash inside the backend is a failed check, with its type
        status, reason = "failed", f"{type(exc).__name__}: {' '.join(str(exc).split())[:260]}"
    finally:
        release_memory()
    if name in expected:
        if status == "failed":
            status, reason = "xfail", f"expected failure: {expected[name]} ({reason})"
        elif status == "passed":
            status, reason = "xpass", f"declared as an expected failure ({expected[name]}) but it passed"
    return CheckResult(name, status, reason, time.perf_counter() - t0)


def check_backend(backend, checks=None, quick=True, log=None) -> KitReport:
    """Run every applicable check (or those named in ``checks``) on a backend (name, spec or
    instance). ``quick`` uses smaller samples and the quick stiff grid."""
    be = _backend(backend)
    names = list(checks or CHECKS)
    bad = [n for n in names if n not in CHECKS]
    if bad:
        from ..errors import ValidationError
        raise ValidationError(f"unknown check {bad[0]!r}; checks: {', '.join(CHECKS)}")
    rep = KitReport(backend if isinstance(backend, str) else be.name)
    for name in names:
        if log:
            log(f"check {name}")
        rep.results.append(run_check(be, name, quick))
    return rep


def as_pytest_outcome(r: CheckResult):
    """Turn a check's result into pytest's: skip, xfail, fail (strict: an xpass fails), or pass."""
    import pytest
    if r.status == "skipped":
        pytest.skip(r.reason)
    if r.status == "xfail":
        pytest.xfail(r.reason)
    if r.status in ("failed", "xpass"):
        pytest.fail(f"{r.name}: {r.reason}", pytrace=False)


def parametrize_checks(backend, checks=None, quick=True):
    """A pytest decorator parametrizing a test over the kit's checks for ``backend``: the test
    receives ``check`` and calls it; failures fail, inapplicable checks skip, expected
    failures xfail (strictly: an expected failure that passes fails)."""
    import pytest

    def make(name):
        def check():
            as_pytest_outcome(run_check(_backend(backend), name, quick))
        check.__name__ = name
        return check
    names = list(checks or CHECKS)
    params = [pytest.param(make(n), id=n, marks=[getattr(pytest.mark, MARKERS[n])] if n in MARKERS else [])
              for n in names]
    return pytest.mark.parametrize("check", params)
