"""The exact small-strain reference for one off-centre spherical lesion (edema_verify.exact_offcentre):
the radial closed form at d = 0, analytic derivatives against differences, the interface and boundary
conditions off-centre, the global balance, and loud refusals."""
import math

import numpy as np
import pytest

from edema_verify.errors import ConvergenceError, ValidationError
from edema_verify.exact import ExactSmallStrain
from edema_verify.exact_offcentre import ExactOffCentre
from edema_verify.scene import Scene

CASES = [(0.2, 10.0, 0.1, 1.0), (0.3, 100.0, 1.0, math.inf), (0.25, 1.0, 0.5, 0.01), (0.15, 1e4, 0.1, 10.0)]


@pytest.mark.parametrize("a, Lin, Lout, gamma", CASES)
def test_centred_lesion_is_the_radial_closed_form(a, Lin, Lout, gamma):
    ex = ExactOffCentre(a, 0.0, Lin, Lout, Y=1.3, gamma=gamma, lam=0.4, mu=0.3, tol=1e-12)
    rad = ExactSmallStrain(Scene(kinematics="small", edges=(a,), Lp=(Lin, Lout), Y=1.3, gamma=gamma, lam=0.4, mu=0.3))
    r = np.linspace(0.0, 1.0, 301)
    q = rad.eval(r)
    for th in (0.0, 0.7, 1.9, math.pi):
        e = ex.eval(r * math.sin(th), r * math.cos(th))
        ur = e["u_rho"] * math.sin(th) + e["u_z"] * math.cos(th)
        assert np.max(np.abs(e["p"] - q["p"])) <= 1e-12 * np.max(np.abs(q["p"]))
        assert np.max(np.abs(ur - q["u"])) <= 1e-12 * max(np.max(np.abs(q["u"])), 1e-300)


@pytest.mark.parametrize("a, d, gamma", [(0.2, 0.4, 1.0), (0.3, 0.5, math.inf), (0.1, 0.3, 0.01)])
def test_derivatives_are_those_of_the_values(a, d, gamma):
    """Every analytic first derivative against central differences of the evaluated values
    (h = 1e-5: agreement to the difference formula's rounding, ~1e-9)."""
    ex = ExactOffCentre(a, d, 10.0, 0.1, gamma=gamma, tol=1e-12)
    rng = np.random.default_rng(1)
    rho, z = rng.uniform(0.05, 0.7, 80), rng.uniform(-0.7, 0.7, 80)
    ok = (rho ** 2 + z ** 2 < 0.95) & (np.abs(np.hypot(rho, z - d) - a) > 1e-3)
    rho, z, h = rho[ok], z[ok], 1e-5
    e = ex.eval(rho, z)
    for f, dr, dz in (("u_rho", "du_rho_drho", "du_rho_dz"), ("u_z", "du_z_drho", "du_z_dz"), ("p", "dp_drho", "dp_dz")):
        fr = (ex.eval(rho + h, z)[f] - ex.eval(rho - h, z)[f]) / (2 * h)
        fz = (ex.eval(rho, z + h)[f] - ex.eval(rho, z - h)[f]) / (2 * h)
        scale = max(np.max(np.abs(e[dr])), np.max(np.abs(e[dz])))
        assert np.max(np.abs(fr - e[dr])) <= 1e-7 * scale, (f, "rho")
        assert np.max(np.abs(fz - e[dz])) <= 1e-7 * scale, (f, "z")


@pytest.mark.parametrize("a, d, gamma", [(0.2, 0.4, 1.0), (0.3, 0.5, math.inf), (0.2, 0.6, 0.01)])
def test_interface_and_boundary_conditions_hold(a, d, gamma):
    """p, ∂p/∂n and u continuous across the lesion surface; u = 0 and −∂p/∂r = Γ p on r = 1."""
    ex = ExactOffCentre(a, d, 10.0, 0.1, gamma=gamma, tol=1e-12)
    th = np.linspace(0.0, math.pi, 121)
    eps = 1e-9
    n = np.stack([np.sin(th), np.cos(th)])
    inner = ex.eval((a - eps) * n[0], d + (a - eps) * n[1])
    outer = ex.eval((a + eps) * n[0], d + (a + eps) * n[1])
    # both sides carried to the surface by their own first derivatives (the offset is ±eps)
    dn = lambda e, f, g: e[f] * n[0] + e[g] * n[1]
    surf = lambda e, sign: {"p": e["p"] + sign * eps * dn(e, "dp_drho", "dp_dz"),
                            "u_rho": e["u_rho"] + sign * eps * dn(e, "du_rho_drho", "du_rho_dz"),
                            "u_z": e["u_z"] + sign * eps * dn(e, "du_z_drho", "du_z_dz")}
    si, so = surf(inner, 1.0), surf(outer, -1.0)
    ps, us = max(np.max(np.abs(inner["p"])), 1e-300), max(np.max(np.abs(inner["u_rho"])), np.max(np.abs(inner["u_z"])))
    assert np.max(np.abs(si["p"] - so["p"])) <= 1e-12 * ps
    flux_i, flux_o = dn(inner, "dp_drho", "dp_dz"), dn(outer, "dp_drho", "dp_dz")
    assert np.max(np.abs(flux_i - flux_o)) <= 1e-7 * max(np.max(np.abs(flux_i)), ps)   # (p″ jumps: O(eps) offset)
    for k in ("u_rho", "u_z"):
        assert np.max(np.abs(si[k] - so[k])) <= 1e-12 * us
    b = ex.eval(np.sin(th), np.cos(th))
    assert max(np.max(np.abs(b["u_rho"])), np.max(np.abs(b["u_z"]))) <= 1e-12 * us
    dpr = b["dp_drho"] * np.sin(th) + b["dp_dz"] * np.cos(th)
    if math.isinf(gamma):
        assert np.max(np.abs(b["p"])) <= 1e-12 * ps
    else:
        assert np.max(np.abs(-dpr - gamma * b["p"])) <= 1e-10 * max(np.max(np.abs(dpr)), ps)


def test_global_balance():
    """∫ Lp (Ȳ − p) dV over the ball equals the outflow through r = 1."""
    a, d = 0.2, 0.4
    ex = ExactOffCentre(a, d, 10.0, 0.1, Y=1.0, gamma=1.0, tol=1e-12)
    xr, wr = np.polynomial.legendre.leggauss(120)
    xt, wt = np.polynomial.legendre.leggauss(120)
    r, t = 0.5 * (xr + 1), 0.5 * math.pi * (xt + 1)
    R, T = np.meshgrid(r, t, indexing="ij")
    W = np.outer(0.5 * wr, 0.5 * math.pi * wt) * 2 * math.pi * R ** 2 * np.sin(T)
    rho, z = R * np.sin(T), R * np.cos(T)
    Lp = np.where(np.hypot(rho, z - d) < a, 10.0, 0.1)
    inflow = float(np.sum(W * Lp * (1.0 - ex.eval(rho, z)["p"])))
    # a tensor Gauss rule in (r, θ) does not follow the lesion surface (Lp jumps there): 5e-3 is its error
    assert inflow == pytest.approx(ex.total_outflow(), rel=5e-3)
    assert ex.outflow() == pytest.approx(ex.total_outflow() / (4 * math.pi), rel=1e-15)


def test_bad_input_and_impossible_tolerances_are_refused():
    with pytest.raises(ValidationError):
        ExactOffCentre(0.5, 0.6, 10.0, 0.1)                 # d + a ≥ 1
    with pytest.raises(ValidationError):
        ExactOffCentre(0.2, 0.3, -1.0, 0.1)
    with pytest.raises(ConvergenceError):
        ExactOffCentre(0.2, 0.5, 10.0, 0.1, tol=1e-17)
