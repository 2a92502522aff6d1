"""Higher-order axisymmetric backends (P3, P4; backends/axisym.py with AxisymBackend(3 | 4)): the P_k
isoparametric geometry (edema_verify/meshing.high_order_geometry), the shape functions, the recovery of
degree k + 1, the multigrid hierarchy, and (marker ``slow``) the orders against the exact off-centre
reference and the certified 1e-6 with its effectivities."""
import math

import numpy as np
import pytest

from edema_verify.lesions import LesionScene
from edema_verify.norms import fit_order

pytest.importorskip("gmsh")
pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")

from edema_verify import meshing  # noqa: E402
from edema_verify.backends import axisym  # noqa: E402
from edema_verify.backends.axisym import AxisymBackend  # noqa: E402

P3, P4 = AxisymBackend(3), AxisymBackend(4)


def scene(a=0.2, d=0.3, L1=10.0, L2=0.1, **kw):
    kw.setdefault("kinematics", "small")
    return LesionScene.off_centre(a=a, d=d, Lp_lesion=L1, Lp_tissue=L2, **kw)


def test_names_and_configuration():
    assert (P3.name, P4.name) == ("axisym-p3", "axisym-p4")
    assert P4.orders == {"L2": 5.0, "H1": 4.0} and P4.certify_order == 4.5 and P3.certify_order == 3.5
    # P1 and P2 are what they were
    assert AxisymBackend(2).certify_order == 2.0 and AxisymBackend(2).lesion_cells == 3
    assert AxisymBackend(1).tol_n == 4 and AxisymBackend(2).max_level == 5


@pytest.mark.parametrize("k", [3, 4])
def test_lagrange_shapes_are_scikit_fems(k):
    rng = np.random.default_rng(k)
    x, y = rng.uniform(0, 0.5, 40), rng.uniform(0, 0.5, 40)
    N, d = meshing.lagrange_shape(k, x, y)
    E = meshing._lagrange_element(k)
    for i in range(N.shape[0]):
        phi, dphi = E.lbasis(np.stack([x, y]), i)
        np.testing.assert_allclose(N[i], phi, atol=1e-12)
        np.testing.assert_allclose(d[:, i], dphi, atol=1e-11)


@pytest.mark.parametrize("k, rate", [(3, 14.0), (4, 50.0)])
def test_high_order_geometry_is_exact_on_the_circles_and_converges(k, rate):
    """Curve nodes on their circles; the half-disc's area and ∫ρ and the outer arc length converge at
    2k (measured 16 per halving for P3, 64 for P4), levels nested at the vertices away from the curves."""
    from skfem import Basis, FacetBasis, Functional
    sc = scene(a=0.25)
    errs = []
    for lev in range(3):
        m = axisym.mesh_for(sc, 2, lev, 4)
        doflocs, Xe = meshing.high_order_geometry(m, k)
        for c in np.unique(m.facet_curve[m.facet_curve >= 0]):
            f = m.facets_on(c)
            sk = meshing.skfem_high_order(m, k)
            ids = np.unique(np.concatenate([m.facets[:, f].ravel(), sk.dofs.facet_dofs[:, f].ravel()]))
            assert np.max(m.curves[c].distance(doflocs[:, ids])) <= 1e-13
        b = Basis(sk, meshing._lagrange_element(k), intorder=2 * k + 2)
        fb = FacetBasis(sk, meshing._lagrange_element(k), facets=m.facets_on(meshing.OUTER), intorder=2 * k + 2)
        errs.append([abs(Functional(lambda w: 1.0 + 0 * w.x[0]).assemble(b) - math.pi / 2),
                     abs(Functional(lambda w: w.x[0]).assemble(b) - 2 / 3),
                     abs(Functional(lambda w: 1.0 + 0 * w.x[0]).assemble(fb) - math.pi)])
    errs = np.array(errs)
    assert np.all(errs[1] / errs[2] > rate), errs


def test_recovery_of_degree_k_plus_1_reproduces_piecewise_polynomials():
    """P4: the patch fits are of degree 5 (with the two-sided χψ̃²m term of degree 3 at the lesion circle),
    so the recovered gradient of a degree-5 field (and of a piecewise one across the circle) is exact."""
    from edema_verify.backends.recovery import PatchRecovery
    sc = scene(a=0.2, d=0.3)
    sy = axisym.MeridianSystem(sc, axisym.mesh_for(sc, 2, 0, 4), 4, True)
    R = PatchRecovery(sy.mesh, sy.bp, 4)
    rho, z = sy.bp.doflocs
    X = sy.bp.doflocs[:, R.node_dof]
    g = R.nodal(z ** 5 + rho ** 2 * z ** 3 - 0.5 * z ** 2, +1)
    np.testing.assert_allclose(g, np.stack([2 * X[0] * X[1] ** 3, 5 * X[1] ** 4 + 3 * X[0] ** 2 * X[1] ** 2 - X[1]]),
                               atol=1e-10)
    psi = lambda r, zz: r ** 2 + (zz - 0.3) ** 2 - 0.04
    f = z ** 5 + (psi(rho, z) < 0) * psi(rho, z) ** 2 * (1 + z ** 3)
    g = R.nodal(f, +1)
    on = np.abs(psi(X[0], X[1])) < 1e-12
    assert on.sum() > 20
    np.testing.assert_allclose(g[:, on], np.stack([0 * X[0], 5 * X[1] ** 4])[:, on], atol=1e-10)


def test_p4_multigrid_agrees_with_superlu_and_the_exact_solution_is_close():
    """P4 → P2 → P1 (→ coarser levels): the multigrid CG gives SuperLU's answer; at n = 2, level 0 the
    L² errors against the exact off-centre solution are already 2.2e-7 (p) and 5.7e-8 (u)."""
    from edema_verify.exact_offcentre import ExactOffCentre
    sc = scene(a=0.25, d=0.35, gamma=1.0)
    assert len(axisym.MeridianSystem(sc, axisym.mesh_for(sc, 2, 1, 4), 4, True).prolongations(np.arange(10), 1)) == 3
    sy = axisym.MeridianSystem(sc, axisym.mesh_for(sc, 2, 0, 4), 4, True)
    assert [P.shape[0] > P.shape[1] for P in sy.prolongations(sy.Iu, 2)] == [True] * 2
    a, b = sy.solve_small("mg"), sy.solve_small("direct")
    for x, y in zip(a[:2], b[:2]):
        assert np.max(np.abs(x - y)) <= 1e-10 * np.max(np.abs(y))
    s = P4.solve(sc, n=2, level=0)
    e = s.error_norms(ExactOffCentre.from_scene(sc).eval)
    assert e["p"] < 5e-7 and e["u"] < 1e-7, e
    assert s.fields_rz(np.array([0.1]), np.array([0.3]))["J"].shape == (1,)


def test_p3_solves_and_refuses_straight_geometry():
    sc = scene()
    s = P3.solve(sc, n=2)
    assert s.resolution["degree"] == 3 and s.backward_error < 1e-10
    with pytest.raises(Exception, match="curved"):
        P3.solve(sc, n=2, curved=False)


# ---- slow -----------------------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("be", [P3, P4])
def test_orders_against_the_exact_offcentre_solution(be):
    """L² orders of p and u ≈ k + 1 (measured P3 3.86–4.00, P4 4.77–4.98 pairwise) and of the element
    gradients ≈ k over 4 levels (a = 0.25, d = 0.35, Γ̄ = 1)."""
    from edema_verify.exact_offcentre import ExactOffCentre
    sc = scene(a=0.25, d=0.35, gamma=1.0)
    ex = ExactOffCentre.from_scene(sc)
    errs, hs = [], []
    for lev in range(4):
        s = be.solve(sc, n=2, level=lev)
        errs.append(s.error_norms(ex.eval))
        hs.append(s.resolution["h"])
    k = be.degree
    for f in ("p", "u"):
        assert abs(fit_order(hs, [e[f] for e in errs]) - (k + 1)) <= 0.25, (f, errs)
    for f in ("grad_p", "grad_u"):
        assert abs(fit_order(hs, [e[f] for e in errs]) - k) <= 0.25, (f, errs)


@pytest.mark.slow
@pytest.mark.parametrize("d", [0.0, 0.3, 0.6])
def test_p4_certifies_1e6_with_effectivities_between_1_and_10(d):
    """Small strain, a = 0.2, Γ̄ = 1, --tol 1e-6: certified at d = 0 (level 3, then a predicted pair at
    n = 10, 3e5 unknowns), 0.3 (the pair from level 2) and 0.6 (level 3), and every estimate is at least
    its true error against the exact reference; the fields, values and outflow at most 10 × it (measured
    1.7–7.3; the outflow's rounding floor EST_ROUND allowed for). The periphery maxima of a pair are
    floored at MAX_FLOOR_HO × the pair's difference (a pair has no ratio of its own, and at d = 0 a ridge
    maximum converges irregularly: without the floor its estimate was 0.35 × its true error), measured
    up to 29 × their true errors, which are then at most 2.3 % of tol: for them only est ≤ tol."""
    import sys
    from edema_verify import physics3d
    from edema_verify.backends.axisym import AxisymSolution
    from edema_verify.exact_offcentre import ExactOffCentre
    from edema_verify.quantities import Quantities, _scales, probe, relative_differences, steady_quantities
    sys.path.insert(0, __file__.rsplit("/", 1)[0])
    from test_axisym import _exact_periphery
    sc = scene(a=0.2, d=d, gamma=1.0)
    ex = ExactOffCentre.from_scene(sc)

    def F(rho, z):
        X = np.stack([rho, 0 * rho, z], -1)
        e = ex.eval_cartesian(X)
        return physics3d.derived(X, e["u"], e["grad_u"], e["p"], sc.lam, sc.mu, "small")
    tol = 1e-6
    s = P4.solve(sc, tol=tol)
    est = s.error_estimate
    assert est["relative"] <= tol
    X = probe(s)
    q = steady_quantities(s, X)
    FX = F(np.hypot(X[:, 0], X[:, 1]), X[:, 2])
    fields = {k: np.asarray(FX[k]) for k in q.fields}
    scalars = dict(_exact_periphery(ex, sc, F), outflow=float(ex.outflow()))
    dd = relative_differences(q, Quantities(fields, scalars, _scales(fields, scalars)))
    for k, v in dd.items():
        top = tol if k in AxisymSolution.PERIPHERY else 10 * v + 1e-12
        assert v <= est[k] <= top, (k, v, est[k])
