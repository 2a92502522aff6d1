import math

import numpy as np
import pytest

from edema_verify.api import solve
from edema_verify.exact import ExactSmallStrain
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
    assert sol.converged and sol.residual < 1e-11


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


@pytest.mark.parametrize("G", [0.0, 1.0, 1e8, math.inf])
@pytest.mark.parametrize("Lp", [1e4, 1e6])
def test_fd_tol_estimate_is_honest_on_stiff_small_strain(Lp, G):
    sc = named_scene("fig3", kinematics="small", Lp_damaged=Lp, gamma=G)
    sol = solve(sc, "fd", tol=1e-6)
    e = ExactSmallStrain(sc).eval(np.linspace(0, 1, 4001))
    got = sol.eval(np.linspace(0, 1, 4001))
    est = sol.error_estimate
    for k in ("p", "u"):
        true = np.max(np.abs(got[k] - e[k]))
        assert true <= 3.0 * est[k] + 1e-13 * np.max(np.abs(e["p"])), (k, true, est[k])
    assert est["relative"] <= 1e-6


@pytest.mark.parametrize("Lp", [1e4, 1e6])
def test_fd_stiff_finite_strain_solves(Lp):
    sc = named_scene("fig3", Lp_damaged=Lp, Y=3.0)
    sol = solve(sc, "fd", tol=1e-5)
    assert sol.converged and np.all(sol.fields(sol.R)["J"] > 0)
    fine = solve(sc, "fd", n=sol.resolution["n"], level=sol.resolution["level"] + 2)
    probe = np.linspace(0, 1, 2001)
    for k in ("p", "u"):
        true = np.max(np.abs(sol.eval(probe)[k] - fine.eval(probe)[k])) * 16 / 15
        assert true <= 3.0 * sol.error_estimate[k] + 1e-14


def test_unreachable_tolerance_fails_loudly():
    with pytest.raises(ConvergenceError, match="tolerance"):
        solve(named_scene("fig3"), "fd", tol=1e-15)


def test_large_load_uses_continuation_and_stays_admissible():
    sol = solve(named_scene("fig3", Y=100.0), "fd", n=100)
    assert sol.diagnostics["continuation"] and sol.diagnostics["continuation"][-1] == 1.0
    J = sol.fields(sol.R)["J"]
    assert np.all(J > 0)
