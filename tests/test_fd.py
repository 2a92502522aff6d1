import math

import numpy as np
import pytest

from edema_verify.api import solve
from edema_verify.exact import ExactSmallStrain, exact_solution
from edema_verify.quantities import probe, relative_differences, steady_quantities
from edema_verify.norms import fit_order, relative_max
from edema_verify.newton import ConvergenceError
from edema_verify.scene import named_scene

from conftest import GAMMAS


def rel_errors(sol, ex):
    e = ex.eval(sol.R)
    return relative_max(sol.p, e["p"]), relative_max(sol.u, e["u"])


@pytest.mark.parametrize("G", GAMMAS)
def test_fd_matches_exact_small_strain(G):
    sc = named_scene("fig3", kinematics="small", gamma=G)
    sol = solve(sc, "fd", n=3200)
    ep, eu = rel_errors(sol, ExactSmallStrain(sc))
    assert ep < 1e-6 and eu < 1e-6, (ep, eu)
    assert sol.backward_error < 1e-11


@pytest.mark.convergence
@pytest.mark.parametrize("G", GAMMAS)
def test_fd_order_against_exact(G):
    sc = named_scene("fig3", kinematics="small", gamma=G)
    ex = ExactSmallStrain(sc)
    ns = [50, 100, 200, 400, 800]
    errs = np.array([rel_errors(solve(sc, "fd", n=n), ex) for n in ns])
    for j, name in enumerate(("p", "u")):
        order = -fit_order(ns, errs[:, j])
        assert abs(order - 2.0) <= 0.15, f"fd observed order {order:.3f} for {name}, Γ={G}"


@pytest.mark.convergence
@pytest.mark.parametrize("G", [0.01, 0.1, 1.0, 10.0, 100.0])
def test_fd_finite_strain_self_convergence(G):
    sc = named_scene("fig3", gamma=G)
    sols = [solve(sc, "fd", n=25, level=l) for l in range(6)]
    probe = np.linspace(0, 1, 201)
    d = np.array([[np.max(np.abs(a.eval(probe)[k] - b.eval(probe)[k])) for k in ("p", "u")]
                  for a, b in zip(sols, sols[1:])])
    for j in range(2):
        rates = np.log2(d[:-1, j] / d[1:, j])
        assert np.all(np.abs(rates[-3:] - 2.0) <= 0.15), f"Γ={G}: pairwise self-convergence rates {rates}"


def _true(sol, ref, P):
    return relative_differences(steady_quantities(sol, P), steady_quantities(ref, P))


@pytest.mark.parametrize("G", [0.0, 1.0, 1e8, math.inf])
@pytest.mark.parametrize("Lp", [1e4, 1e6])
def test_fd_tol_estimate_is_honest_on_stiff_small_strain(Lp, G):
    """Every reported quantity within its certified estimate (effectivity ≥ 1) of the exact answer."""
    sc = named_scene("fig3", kinematics="small", Lp_damaged=Lp, gamma=G)
    sol = solve(sc, "fd", tol=1e-6)
    true = _true(sol, exact_solution(sc), np.unique(np.concatenate([probe(sol), np.linspace(0, 1, 4001)])))
    est = sol.error_estimate
    for k, v in true.items():
        assert v <= est[k] + 1e-13, (k, v, est[k])
    assert est["relative"] <= 1e-6


@pytest.mark.parametrize("Lp", [1e4, 1e6])
def test_fd_stiff_finite_strain_solves(Lp):
    sc = named_scene("fig3", Lp_damaged=Lp, Y=3.0)
    sol = solve(sc, "fd", tol=1e-5)
    assert np.all(sol.fields(sol.R)["J"] > 0)
    ref = solve(sc, "spectral", tol=1e-9)
    true = _true(sol, ref, probe(sol))
    for k, v in true.items():
        assert v <= sol.error_estimate[k] + ref.error_estimate[k], (k, v, sol.error_estimate[k])


def test_unreachable_tolerance_fails_loudly():
    with pytest.raises(ConvergenceError, match="tolerance"):
        solve(named_scene("fig3"), "fd", tol=1e-15)


def test_large_load_uses_continuation_and_stays_admissible():
    sol = solve(named_scene("fig3", Y=100.0), "fd", n=100)
    assert sol.diagnostics["continuation"] and sol.diagnostics["continuation"][-1] == 1.0
    J = sol.fields(sol.R)["J"]
    assert np.all(J > 0)


def test_an_lu_that_runs_out_of_memory_is_a_convergence_error(monkeypatch):
    """SuperLU's MemoryError (fill beyond memory: a fine finite-strain axisym level) is a loud
    ConvergenceError naming the size, not a traceback from inside the solver."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla
    from edema_verify import newton
    from edema_verify.errors import ConvergenceError

    def full(*a, **k):
        raise MemoryError
    monkeypatch.setattr(spla, "splu", full)
    with pytest.raises(ConvergenceError, match="LU factors of the 3-unknown Jacobian do not fit in memory"):
        newton.newton(lambda x: x - 1.0, lambda x: sp.identity(3, format="csc"), np.zeros(3))
    calls = []                              # and no retry: no warm start, twin or continuation repeats it
    monkeypatch.setattr(spla, "splu", lambda *a, **k: calls.append(1) or full())

    class System:
        N = 3
        residual = staticmethod(lambda x: x - 1.0)
        jacobian = staticmethod(lambda x: sp.identity(3, format="csc"))
        admissible = staticmethod(lambda x: True)
    with pytest.raises(newton.OutOfMemory):
        newton.solve_nonlinear(named_scene("fig3"), lambda sc: System(), lambda st: np.zeros(3), warm=np.ones(3))
    assert len(calls) == 1
