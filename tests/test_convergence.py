"""Observed orders on manufactured solutions for every built-in backend × case.

The expected orders are theory's, stated here (not read from the backends, so
editing a backend cannot move its target; the conformance kit uses a plug-in's
declared orders): fd 2 (max, L2); fem P1 2 (L2); fem P2 3 (max, L2); collocation 4
(max). Tolerance ±0.15, at least 4 asymptotic refinements. "H1" is the error of
the recovered derivative (superconvergent patch recovery, degree k + 1 fit): theory
gives O(h^{k+1}) plus the fit's O(h^{k+2}), so the observed rate lies in
[k + 1 − 0.15, k + 2] (P2 measures 3.1–3.2 at 640 elements, falling towards 3).
Dynamic cases (u = r⁻² ∫ s² e ds is one order better than p in fem P2; the
dynamic p′ is the element derivative, order k). Spectral must gain at least half a
decade per added point, falling at every refinement, down to 1e-12.
"""
import numpy as np
import pytest

from edema_verify.api import backend_names, get_backend
from edema_verify.manufactured.cases import names
from edema_verify.studies import convergence_study, supported_pairs, time_convergence_study

pytestmark = [pytest.mark.convergence, pytest.mark.filterwarnings("ignore::UserWarning")]


STEADY = {"fd": {"max": 2.0, "L2": 2.0}, "fem": {"max": 3.0, "L2": 3.0, "H1": (3.0, 4.0)},
          "fem-p1": {"L2": 2.0, "H1": (2.0, 3.0)}, "collocation": {"max": 4.0}}
DYNAMIC = {"fd": {"p": {"max": 2.0, "L2": 2.0}, "u": {"max": 2.0, "L2": 2.0}},
           "fem": {"p": {"max": 3.0, "L2": 3.0, "H1": 2.0}, "u": {"max": 4.0, "L2": 4.0, "H1": 3.0}},
           "fem-p1": {"p": {"L2": 2.0, "H1": 1.0}, "u": {"L2": 2.0, "H1": 2.0}}}
BUILTIN = ["fd", "collocation", "fem", "fem-p1", "spectral"]


@pytest.mark.parametrize("backend,case", supported_pairs(BUILTIN))
def test_observed_orders(backend, case):
    from edema_verify.manufactured.cases import dynamic_names
    st = convergence_study(backend, case)
    if backend == "spectral":
        _check_exponential(st)
        return
    theory = DYNAMIC[backend] if case in dynamic_names() else {f: STEADY[backend] for f in ("p", "u")}
    checked = 0
    for (fld, norm), order in st.orders.items():
        expected = theory[fld].get(norm)
        if expected is None:
            continue
        checked += 1
        assert order is not None and len(st.used[(fld, norm)]) >= 4, \
            f"{backend}/{case}: too few asymptotic points for {fld} {norm}: {st.errors[(fld, norm)]}"
        lo, hi = (expected[0] - 0.15, expected[1]) if isinstance(expected, tuple) else (expected - 0.15, expected + 0.15)
        assert lo <= order <= hi, \
            f"{backend}/{case}: observed {fld} {norm} order {order:.3f}, expected {expected} (pairwise {st.pairwise[(fld, norm)]})"
    assert checked >= 2


def _check_exponential(st):
    """Geometric convergence: the error falls at every refinement above round-off,
    at ≥ 0.5 decades per added point (least squares), down to ≤ 1e-12."""
    ex = st.errors
    for key, errs in ex.items():
        use = st.used[key]
        assert len(use) >= 4, f"{st.backend}/{st.case}: too few points above round-off for {key}: {errs}"
        for i, j in zip(use, use[1:]):
            assert errs[j] < errs[i], f"{st.backend}/{st.case} {key}: no geometric decay {errs}"
        assert min(errs) <= 1e-12, f"{st.backend}/{st.case} {key}: finest error {min(errs):.2e} > 1e-12"
        assert st.orders[key] > 0.5, f"{st.backend}/{st.case} {key}: rate {st.orders[key]:.2f} decades/point"


def test_broken_boundary_closure_is_caught(monkeypatch):
    """A first-order Robin closure (p_{N−1} in place of p_N) must fail the order check."""
    from edema_verify.backends import fd
    orig = fd.FDSystem.residual

    def broken(self, x):
        F = orig(self, x)
        s = self.scene
        if 0 < s.gamma < np.inf:
            u, p = self.split(x)
            F[-1] += s.gamma * (p[-1] - p[-2]) / (1.0 + s.gamma)    # flux now uses p_{N-1}
        return F
    monkeypatch.setattr(fd.FDSystem, "residual", broken)
    st = convergence_study("fd", "small-smooth")
    order = st.orders[("p", "max")]
    assert order is not None and abs(order - 2.0) > 0.15, f"broken closure went unnoticed (order {order})"
    assert order == pytest.approx(1.0, abs=0.2)


def test_symbolic_forcing_satisfies_paper_equations():
    from edema_verify.manufactured import cases, symbolic
    for name in names():
        case = cases.case(name)
        sc = case.scene
        q, b, _ = symbolic.forcing_expressions(case.u, case.p, sc.kinematics, sc.lam, sc.mu, sc.Y)
        assert symbolic.check(case.u, case.p, q, b, sc.kinematics, sc.lam, sc.mu, sc.Y) < 1e-12
        assert symbolic.check(case.u, case.p, 1.001 * q, b, sc.kinematics, sc.lam, sc.mu, sc.Y) > 1e-6


def test_asymptotic_selection_drops_preasymptotic_and_roundoff():
    from edema_verify.studies import select_asymptotic
    h = [1 / 10, 1 / 20, 1 / 40, 1 / 80, 1 / 160, 1 / 320, 1 / 640]
    err = [1e-1, 9e-2, 2.25e-2, 5.6e-3, 1.4e-3, 3.5e-4, 1e-20]
    use = select_asymptotic(h, err, 1.0)
    assert use == [1, 2, 3, 4, 5]


@pytest.mark.parametrize("backend", ["fd", "fem"])
def test_time_error_is_controlled_by_rtol(backend):
    """Fixed grid, rtol refined: the time error (against rtol = 1e-12 on the same
    grid) falls with rtol and stays within 100 × rtol of the solution's scale."""
    st = time_convergence_study(backend, "dynamic-robin-jump", n=40, rtols=(1e-4, 1e-6, 1e-8))
    errs = [r["time_error"] for r in st.rows]
    for r in st.rows:
        assert r["time_error"] <= 100 * r["rtol"], st.rows
    assert errs[0] > errs[1] > errs[2], st.rows
    slope = np.polyfit(np.log10([r["rtol"] for r in st.rows]), np.log10(errs), 1)[0]
    assert slope > 0.7, f"time error against rtol slope {slope:.2f}"


def test_dynamic_manufactured_forcing_satisfies_paper_equations():
    from edema_verify.manufactured import cases, symbolic
    for name in cases.dynamic_names():
        case = cases.dynamic_case(name)
        sc = case.scene
        q, _ = symbolic.dynamic_forcing(case.p, sc.lam, sc.mu, sc.Y)
        assert symbolic.check_dynamic(case.u, case.p, q, sc.lam, sc.mu, sc.Y) < 1e-12
        assert symbolic.check_dynamic(case.u, case.p, 1.001 * q, sc.lam, sc.mu, sc.Y) > 1e-6
