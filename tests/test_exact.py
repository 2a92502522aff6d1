import math

import numpy as np
import pytest

from edema_verify.exact import ExactSmallStrain
from edema_verify.scene import Scene, named_scene


def closed_form_constant(Lp, G, Y, r):
    k = math.sqrt(Lp)
    A = G / (k * math.cosh(k) - math.sinh(k) + G * math.sinh(k))
    return Y * (1 - A * np.where(r > 0, np.sinh(k * r) / np.where(r > 0, r, 1), k))


@pytest.mark.parametrize("Lp, G", [(4.0, 2.0), (0.01, 0.5), (100.0, 10.0), (2.0, 0.0)])
def test_constant_lp_closed_form(Lp, G):
    ex = ExactSmallStrain(Scene(kinematics="small", Lp=(Lp,), gamma=G, Y=1.3))
    r = np.linspace(0, 1, 41)
    np.testing.assert_allclose(ex.eval(r)["p"], closed_form_constant(Lp, G, 1.3, r), rtol=1e-12, atol=1e-14)


def residuals(ex, r0, h=1e-5):
    s = ex.scene
    rr = np.array([r0 - h, r0, r0 + h])
    e = ex.eval(rr)
    Lp = s.lp_at(r0)
    flux = rr ** 2 * e["dp"]
    mass = (flux[2] - flux[0]) / (2 * h) / r0 ** 2 + Lp * (s.Y - e["p"][1])
    ediv = e["du"] + 2 * e["u"] / rr
    mom = s.M * (ediv[2] - ediv[0]) / (2 * h) - e["dp"][1]
    return abs(mass) / (1 + Lp), abs(mom)


@pytest.mark.parametrize("Lp, edges", [((10, 0.1), (0.2,)), ((1e4, 0.1), (0.2,)), ((1e6, 1e-6), (0.2,)),
                                        ((0.0, 5.0), (0.2,)), ((3.0, 0.0, 7.0), (0.3, 0.6)),
                                        ((1e-6, 1e6), (0.5,))])
@pytest.mark.parametrize("G", [0.0, 1.0, math.inf])
def test_layered_solution_satisfies_equations_and_conditions(Lp, edges, G):
    ex = ExactSmallStrain(Scene(kinematics="small", Lp=Lp, edges=edges, gamma=G))
    for r0 in (0.05, 0.15, 0.27, 0.45, 0.7, 0.93):
        if min(abs(r0 - e) for e in edges) > 1e-3:
            m, u = residuals(ex, r0)
            assert m < 1e-6 and u < 1e-6
    e = ex.eval(np.array([0.0, 1.0]))
    assert e["u"][0] == 0.0 and abs(e["u"][1]) < 1e-15 and abs(e["dp"][0]) < 1e-12
    if math.isinf(G):
        assert abs(e["p"][1]) < 1e-14
    else:
        assert abs(-e["dp"][1] - G * e["p"][1]) < 1e-12
    left, right = ex.eval(np.array(edges) - 1e-13), ex.eval(np.array(edges) + 1e-13)
    for k in ("p", "u", "du"):
        assert np.max(np.abs(left[k] - right[k])) < 1e-9
    scale = max(1.0, math.sqrt(max(Lp)))
    assert np.max(np.abs(left["dp"] - right["dp"])) < 1e-9 * scale


def test_extremes_do_not_overflow_or_cancel():
    r = np.linspace(0, 1, 2001)
    big = ExactSmallStrain(Scene(kinematics="small", Lp=(1e6,), gamma=1.0)).eval(r)
    assert all(np.all(np.isfinite(v)) for v in big.values())
    assert np.all(big["p"] <= 1.0 + 1e-15) and np.all(big["p"] >= 0)
    # Lp → 0 with p(1) = 0: p = Lp Y (1 − r²)/6 + O(Lp²)
    Lp = 1e-6
    tiny = ExactSmallStrain(Scene(kinematics="small", Lp=(Lp,), gamma=math.inf)).eval(r)
    np.testing.assert_allclose(tiny["p"], Lp * (1 - r ** 2) / 6, rtol=1e-5, atol=1e-22)
    # Lp = 0 with drainage: undeformed, p = 0
    z = ExactSmallStrain(Scene(kinematics="small", Lp=(0.0,), gamma=1.0)).eval(r)
    assert np.max(np.abs(z["p"])) < 1e-15 and np.max(np.abs(z["u"])) < 1e-15


def test_no_flux_gives_uniform_pressure_and_no_deformation():
    ex = ExactSmallStrain(Scene(kinematics="small", Lp=(10.0, 0.1), edges=(0.2,), gamma=0.0, Y=2.0))
    e = ex.eval(np.linspace(0, 1, 101))
    np.testing.assert_allclose(e["p"], 2.0, rtol=1e-13)
    assert np.max(np.abs(e["u"])) < 1e-14


@pytest.mark.parametrize("Lp", [1e-8, 1e-6, 1e-3])
@pytest.mark.parametrize("G", [1.0, math.inf])
def test_small_lp_keeps_its_digits_and_states_its_rounding(Lp, G):
    """p = Y − w cancels where Lp̄ is small (p ~ Lp̄ Y): in float64 that costs eps/Lp̄. Against
    40-digit mpmath the closed form is within its stated uncertainty and 100× below eps/Lp̄."""
    import mpmath as mp
    from edema_verify.exact import exact_solution
    sc = Scene(kinematics="small", Lp=(Lp,), gamma=G, Y=1.0)
    r = np.linspace(0.0, 1.0, 101)
    with mp.workdps(40):
        k = mp.sqrt(mp.mpf(Lp))
        A = 1 / mp.sinh(k) if math.isinf(G) else G / (k * mp.cosh(k) - mp.sinh(k) + G * mp.sinh(k))
        ref = np.array([float(1 - A * (mp.sinh(k * mp.mpf(x)) / mp.mpf(x) if x > 0 else k)) for x in r])
    ex = ExactSmallStrain(sc)
    err = np.max(np.abs(ex.eval(r)["p"] - ref)) / np.max(np.abs(ref))
    unc = ex.uncertainty(r)
    eps = np.finfo(float).eps
    assert err <= unc["p"] and err < 0.01 * eps / Lp and unc["p"] < 0.05 * eps / Lp, (err, unc["p"])
    assert max(unc.values()) < eps / Lp                 # every quantity, derived ones too
    assert exact_solution(sc).eval(r)["p"][0] == pytest.approx(ref[0], rel=1e-12)


@pytest.mark.parametrize("gamma", [0.1, 1.0, math.inf])
def test_finite_strain_pressure_is_the_linear_problem_on_the_deformed_ball(gamma):
    """The outer boundary does not move, so the current domain is the unit ball again and the
    Eulerian pressure problem is linear: p_finite(R) is the closed form with the interface at
    its deformed radius f(R_d), evaluated at r = f(R) (docs/model-lesions.md)."""
    from edema_verify.api import solve
    sc = named_scene("fig3", gamma=gamma, Y=2.0)
    fin = solve(sc, "spectral", tol=1e-11)
    Rd = sc.edges[0]
    f_d = Rd + float(fin.eval(np.array([Rd]))["u"][0])
    assert f_d > Rd                                  # the swollen core pushes its boundary out
    lin = ExactSmallStrain(sc.replace(kinematics="small", edges=(f_d,)))
    R = np.linspace(0.0, 1.0, 801)
    e = fin.eval(R)
    p_lin = lin.eval(R + e["u"])["p"]
    assert np.max(np.abs(e["p"] - p_lin)) <= 1e-9 * np.max(np.abs(e["p"]))
