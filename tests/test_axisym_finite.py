"""The axisymmetric backend in finite strain: agreement with the radial spectral backend at d = 0,
the finite-strain pressure identity on the deformed mesh, properties (p ≤ Ȳ, balance, small loads),
failures that raise, and (marker ``convergence``) manufactured orders in (ρ, z)."""
import math

import numpy as np
import pytest

from edema_verify.errors import ConvergenceError
from edema_verify.lesions import LesionScene
from edema_verify.norms import fit_order
from edema_verify.quantities import AT_KEYS, probe

pytest.importorskip("gmsh")
pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")

from edema_verify.backends import axisym  # noqa: E402
from edema_verify.backends.axisym import AxisymBackend, AxisymSolution, MeridianSystem  # noqa: E402

P2, P1 = AxisymBackend(2), AxisymBackend(1)


def scene(a=0.25, d=0.35, L1=10.0, L2=0.1, **kw):
    kw.setdefault("kinematics", "finite")
    return LesionScene.off_centre(a=a, d=d, Lp_lesion=L1, Lp_tissue=L2, **kw)


def test_serves_finite_strain():
    assert ("finite", "steady", "axisymmetric") in P2.serves and ("finite", "steady", "axisymmetric") in P1.serves


def test_d0_agrees_with_spectral_within_the_estimate():
    """At d = 0 the lesion scene is the radial one: every quantity on five rays, the four radial
    periphery maxima (and the principal ones as the larger of the two) and the outflow agree with
    spectral (tol 1e-10) within the certified estimate (measured at tol 2e-2: est/error 2.8–7.4)."""
    from edema_verify.api import solve
    sc = scene(a=0.2, d=0.0)
    ref = solve(sc.radial(), "spectral", tol=1e-10)
    s = P2.solve(sc, tol=2e-2)
    est = s.error_estimate
    assert est["relative"] <= 2e-2
    R = np.linspace(0.0, 1.0, 101)
    g = ref.fields(R)
    for t in (0.0, 0.7, math.pi / 2, 2.2, math.pi):
        f = s.fields(np.stack([R * math.sin(t), 0 * R, R * math.cos(t)], -1))
        for k in AT_KEYS:
            scale = max(np.max(np.abs(g[k])), 1e-4 * np.max(np.abs(g["p"])))
            assert np.max(np.abs(f[k] - g[k])) / scale <= est[k] + ref.error_estimate[k], k
    per, rp = s.periphery(), ref.periphery()
    for k, fld in (("max_compressive_stress_r", "compressive_stress_r"), ("max_compressive_stress_t", "compressive_stress_t"),
                   ("max_stretch_r", "stretch_r"), ("max_stretch_t", "stretch_t")):
        assert abs(per[k] - rp[k]) / max(np.max(np.abs(g[fld])), 1e-4) <= est[k] + ref.error_estimate[k], k
    for k, a, b in (("max_stretch", "stretch_r", "stretch_t"),
                    ("max_compressive_stress", "compressive_stress_r", "compressive_stress_t")):
        err = abs(per[k] - max(rp["max_" + a], rp["max_" + b])) / max(np.max(np.abs(g[a])), np.max(np.abs(g[b])))
        assert err <= est[k] + ref.error_estimate["max_" + a] + ref.error_estimate["max_" + b], k
    assert abs(s.outflow() - ref.outflow()) / abs(ref.outflow()) <= est["outflow"] + ref.error_estimate["outflow"]


@pytest.mark.parametrize("G, degree", [(1.0, 2), (math.inf, 2), (1.0, 1)])
def test_finite_pressure_is_the_linear_problem_on_the_deformed_mesh(G, degree):
    """The outer surface does not move, so the current domain is the ball again and the Eulerian
    pressure problem −∇ₓ²p = Lp (Y − p), −∂p/∂n = Γ p is linear. Its Galerkin form on the deformed
    mesh (nodes moved by u_h, same connectivity, Lp per element, Robin on the fixed circle) is the
    finite-strain mass equation pulled back point by point: J F⁻¹F⁻ᵀ∇p·∇q ρ_X dX = ∇ₓp·∇ₓq ρ_x dx at the
    same reference quadrature points (the isoparametric image of a P_k function is a P_k function
    of the deformed mesh, and J|F⁻ᵀN| = 1 on a boundary that does not move). So the two pressures
    agree to rounding, not just to the discretisation error (measured 2e-15 … 7e-15) while the
    nodes moved by up to 0.02 and J − 1 reaches 0.22."""
    sc = scene(gamma=G, Y=1.0)
    s = AxisymBackend(degree).solve(sc, n=4, level=1)
    moved = s.deformed_mesh()
    assert np.max(np.abs(moved.p - s.mesh.p)) > 1e-2
    eul = MeridianSystem(sc.replace(kinematics="small"), moved, degree, degree == 2)
    xp = eul.solve_pressure()[0]
    assert np.max(np.abs(xp - s.xp)) <= 1e-12 * np.max(np.abs(s.xp))
    assert np.max(np.abs(s.fields(probe(s))["J"] - 1.0)) > 0.2


def test_p_at_most_Y_and_the_balance_in_finite_strain():
    """p ≤ Ȳ up to the certified error (a leaky lesion at Γ̄ = 0.01 brings p near Ȳ); ∫ J Lp (Ȳ − p) dV
    equals the outflow to rounding at Γ̄ = 1 (Robin) and Γ̄ = ∞ (reaction flux)."""
    s = P2.solve(scene(a=0.3, d=0.4, L1=30.0, L2=1.0, gamma=0.01), tol=2e-2)
    p = s.fields(probe(s))["p"]
    assert np.max(p) <= 1.0 + s.error_estimate["p"] * np.max(np.abs(p)) and np.max(p) > 0.9
    for G in (1.0, math.inf):
        b = P2.solve(scene(gamma=G), n=4, level=1).balance()
        assert b["mismatch"] <= 1e-12 and b["outflow"] > 0


def test_small_loads_agree_with_small_strain_to_second_order():
    """Finite − small strain on one mesh is O(Ȳ²): slope 2.00 in u, p, strain and both maxima for
    Ȳ = 0.04, 0.02, 0.01 (measured 2.000–2.002)."""
    diffs = {k: [] for k in ("u", "p", "strain_r", "max_compressive_stress", "max_stretch")}
    for Y in (0.04, 0.02, 0.01):
        f, s = (P2.solve(scene(gamma=1.0, Y=Y, kinematics=k), n=3, level=1) for k in ("finite", "small"))
        X = probe(s)
        a, b = f.fields(X), s.fields(X)
        for k in ("u", "p", "strain_r"):
            diffs[k].append(np.max(np.abs(a[k] - b[k])))
        for k in ("max_compressive_stress", "max_stretch"):
            diffs[k].append(abs(f.periphery()[k] - s.periphery()[k]))
    for k, v in diffs.items():
        slopes = np.log2(np.array(v[:-1]) / np.array(v[1:]))
        assert np.all(np.abs(slopes - 2.0) <= 0.05), (k, slopes)


def test_continuation_and_failures():
    """Ȳ = 8 (J down to 0.3) needs load continuation and converges; a Newton that cannot converge
    (one iteration allowed) raises ConvergenceError instead of returning."""
    s = P2.solve(scene(a=0.2, d=0.3, L1=1000.0, gamma=100.0, Y=8.0), n=3)
    assert s.diagnostics["continuation"] and s.diagnostics["continuation"][-1] == 1.0
    assert s.backward_error <= 1e-10 and np.min(s.fields(probe(s))["J"]) > 0
    with pytest.raises(ConvergenceError, match="continuation|Newton"):
        P2.solve(scene(gamma=1.0, Y=3.0), n=3, maxiter=1)


def test_warm_start_from_the_coarser_level():
    a = P2.solve(scene(), n=3, level=0)
    b = P2.solve(scene(), n=3, level=1, guess=a)
    assert b.diagnostics["warm_start"] and b.iterations <= 3


# ---- convergence (marker) -------------------------------------------------------------------------
def _orders(be, case, n0, levels):
    from edema_verify.manufactured import axisym as mx
    c = mx.case(case)
    errs, hs, prev = [], [], None
    for lev in levels:
        prev = be.solve(c.scene, n=n0, level=lev, guess=prev)
        errs.append(prev.error_norms(c.exact_rz))
        hs.append(prev.resolution["h"])
    return {k: fit_order(hs, [e[k] for e in errs]) for k in errs[0]}, errs


@pytest.mark.slow          # not `convergence`: keeps `pytest -m convergence` within its 2 minutes
def test_manufactured_finite_strain_orders_p1():
    """Finite strain, fields in (ρ, z) with u_outer ≠ 0 (the Robin area factor ≠ 1): P1 L² order 2
    (±0.15) over 4 refinements (measured 1.95/1.95)."""
    o, errs = _orders(P1, "axisym-robin-finite", 1, range(5))
    for f in ("p", "u"):
        assert abs(o[f] - 2.0) <= 0.15, (f, o, errs)


@pytest.mark.convergence
def test_manufactured_finite_strain_orders_p2_quick():
    """P2 L² order 3 (±0.15) over 3 refinements (the 4-refinement check is marked slow)."""
    o, errs = _orders(P2, "axisym-robin-finite", 1, range(4))
    for f in ("p", "u"):
        assert abs(o[f] - 3.0) <= 0.15, (f, o, errs)


@pytest.mark.slow          # not `convergence`: keeps `pytest -m convergence` within its 2 minutes
def test_manufactured_finite_strain_orders_p2():
    """P2 L² order 3 (±0.15) over 4 refinements (measured 2.93/3.09; element gradients 1.93/2.00,
    recovered gradients 2.86/2.88)."""
    o, errs = _orders(P2, "axisym-robin-finite", 1, range(5))
    for f in ("p", "u"):
        assert abs(o[f] - 3.0) <= 0.15, (f, o, errs)
    assert o["grad_p_rec"] >= 2.6 and o["grad_u_rec"] >= 2.6, o
