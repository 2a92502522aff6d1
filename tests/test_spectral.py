"""Spectral backend: exponential convergence to the exact small-strain solution,
machine-precision self-consistency on fig3, stiff cases, loud failures."""
import math

import numpy as np
import pytest

from edema_verify.api import solve
from edema_verify.backends.base import Unsupported
from edema_verify.backends.spectral import SpectralSystem, cheb, cheb_coefficients, pieces
from edema_verify.exact import ExactSmallStrain
from edema_verify.newton import ConvergenceError
from edema_verify.norms import relative_fields
from edema_verify.scene import named_scene

PROBE = np.sort(np.concatenate([np.linspace(0, 1, 4001), 0.2 + np.linspace(-2e-3, 2e-3, 401)]))


def rel(a, b):
    return max(relative_fields(a, b).values())


def test_chebyshev_pieces():
    x, D = cheb(8)
    assert np.allclose(D @ x ** 3, 3 * x ** 2, atol=1e-13)
    c = cheb_coefficients(np.cos(3 * np.arccos(x)))        # T_3
    assert np.allclose(c, np.eye(9)[3], atol=1e-14)
    sc = named_scene("fig3", Lp_damaged=1e6)
    pc = pieces(sc)
    assert pc[0][0] == 0.0 and pc[-1][1] == 1.0 and any(b == 0.2 for _, b, _ in pc)
    core = [(a, b) for a, b, Lp in pc if b <= 0.2]
    assert len(core) >= 3 and (0.2 - core[-1][0]) * 1e3 == pytest.approx(4.0)     # 4 decay lengths
    assert all(b - a <= 3 * (0.2 - b) + 1e-12 for a, b in core[:-1])               # geometric grading


@pytest.mark.parametrize("kin", ["small", "finite"])
def test_jacobian_taylor(kin):
    sc = named_scene("fig3", kinematics=kin, gamma=2.0)
    sy = SpectralSystem(sc, pieces(sc), [10, 10])
    rng = np.random.default_rng(1)
    x, dx = 0.05 * rng.standard_normal(sy.N), rng.standard_normal(sy.N)
    F0, A = sy.residual(x), sy.jacobian(x)
    r = [np.max(np.abs(sy.residual(x + h * dx) - F0 - h * (A @ dx))) for h in (1e-3, 1e-4)]
    if kin == "small":
        assert max(r) < 1e-9 * np.max(np.abs(A @ dx))
    else:
        assert math.log10(r[0] / r[1]) > 1.9, r


@pytest.mark.parametrize("gamma", [0.01, 1.0, 100.0, math.inf])
def test_exact_small_strain_to_1e12(gamma):
    sc = named_scene("fig3", kinematics="small", gamma=gamma)
    ex = ExactSmallStrain(sc).eval(PROBE)
    errs = [rel(solve(sc, "spectral", n=N).eval(PROBE), ex) for N in (8, 16, 24, 32, 48, 64)]
    assert min(errs) <= 1e-12, errs
    assert errs[-1] <= 1e-11, errs                 # rounding plateau grows like N² but stays small
    assert all(b < 1e-2 * a for a, b in zip(errs[:3], errs[1:4])), errs     # geometric, ≥ 2 decades per 8 points


def test_fig3_finite_self_consistent_and_agrees():
    sc = named_scene("fig3")
    s = solve(sc, "spectral", tol=1e-12)
    assert s.error_estimate["relative"] <= 1e-12 and s.resolution["points_per_piece"] <= 64
    fine = solve(sc, "spectral", n=2 * s.resolution["points_per_piece"]).eval(PROBE)
    assert rel(s.eval(PROBE), fine) <= 1e-12
    assert rel(solve(sc, "collocation", tol=1e-10).eval(PROBE), fine) <= 1e-10
    assert rel(solve(sc, "fem", tol=1e-9).eval(PROBE), fine) <= 1e-8


@pytest.mark.parametrize("Lp,gamma", [(1e4, 1.0), (1e6, 1.0), (1e6, math.inf), (10.0, 1e8), (1e6, 1e8)])
def test_stiff_small_strain_against_exact(Lp, gamma):
    """Every reported quantity within its certified estimate of the exact answer (at 1e-9:
    the strains' rounding, ∝ N² for N up to ~150 on these boundary layers, sits near 1e-10)."""
    from edema_verify.exact import exact_solution
    from edema_verify.quantities import relative_differences, steady_quantities
    sc = named_scene("fig3", kinematics="small", Lp_damaged=Lp, gamma=gamma, Y=3.0)
    s = solve(sc, "spectral", tol=1e-9)
    assert rel(s.eval(PROBE), ExactSmallStrain(sc).eval(PROBE)) <= 1e-9
    true = relative_differences(steady_quantities(s, PROBE), steady_quantities(exact_solution(sc), PROBE))
    for k, v in true.items():               # (1e-11: the reference's own rounding, e.g. of a flat maximum)
        assert v <= s.error_estimate[k] + 1e-11, (k, v, s.error_estimate[k])


@pytest.mark.parametrize("Lp", [1e4, 1e6])
def test_stiff_finite_strain_against_fd(Lp):
    sc = named_scene("fig3", Lp_damaged=Lp, gamma=1e8)
    s = solve(sc, "spectral", tol=1e-9)
    f = solve(sc, "fd", tol=1e-7)
    assert rel(f.eval(PROBE), s.eval(PROBE)) <= 3 * f.error_estimate["relative"]
    fine = solve(sc, "spectral", n=int(1.5 * s.resolution["points_per_piece"]))
    assert rel(s.eval(PROBE), fine.eval(PROBE)) <= 1e-9


def test_refuses_dynamic_and_fails_loudly():
    with pytest.raises(Unsupported):
        solve("fig5", "spectral")
    with pytest.raises(ConvergenceError, match="rounding plateau|not reached"):
        solve("fig3", "spectral", tol=1e-17)
