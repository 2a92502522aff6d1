"""The 3-D gradient recovery (backends/recovery3d.py) and fem3d's certified ``--tol``.

Fast: the patch fits reproduce polynomials of degree k + 1 (P1: quadratics, P2: cubics) to rounding
at every recovery node, per region; at a lesion surface a field whose gradient jumps is recovered
one value per side (a user mesh without analytic surfaces: one-sided per-region fits), and a C¹ field
whose Hessian jumps (the two-sided fit P + χψ̃²m) is reproduced on both sides. Slow: the certified
solve against the exact off-centre reference."""
import math

import numpy as np
import pytest

from edema_verify.errors import ConvergenceError
from edema_verify.lesions import LesionScene

pytest.importorskip("gmsh")
pytest.importorskip("meshio")
pytest.importorskip("pyamg")
pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")

from edema_verify.backends.fem3d import Fem3DBackend, Tet3DSolution, TetSystem  # noqa: E402
from edema_verify.backends.recovery3d import TetRecovery  # noqa: E402
from edema_verify.meshing3d import mesh_for  # noqa: E402

A, D = 0.2, 0.3
SCENE = LesionScene.off_centre(A, D, 10.0, 0.1, kinematics="small", gamma=1.0)
C = np.array([0.0, 0.0, D])


def _poly(k, X):
    """A polynomial of degree k + 1 with every variable, and its gradient, at X (n, 3)."""
    x, y, z = X.T
    if k == 1:
        return x * x - x * y + 2 * y * z + 0.3 * z, np.stack([2 * x - y, 2 * z - x, 2 * y + 0.3], -1)
    return (x ** 3 + 2 * y * y * z - x * y + 0.3 * z,
            np.stack([3 * x * x - y, 4 * y * z - x, 2 * y * y + 0.3], -1))


def _answer(sy, xp, xu=None):
    xu = np.zeros(3 * sy.nd) if xu is None else xu
    return Tet3DSolution(SCENE, "test", sy, xu, xp, resolution={}, setup_time=0.0, solve_time=0.0,
                         backward_error=0.0)


@pytest.mark.parametrize("degree", [1, 2])
def test_recovery_reproduces_degree_k_plus_1_per_region(degree):
    """A polynomial of degree k + 1 comes back exactly at every recovery node of either region, with
    one-sided per-region fits and with the two-sided fit at the lesion surface; the recovered field
    inside an element (P_k interpolation of the nodal gradients, straight elements) is exact too."""
    m = mesh_for(SCENE, 2, 0)
    sy = TetSystem(SCENE, m, degree, False)
    X = sy.doflocs.T
    bnd = np.unique(m.topo.facets[:, m.topo.f2t[1] < 0])
    R = TetRecovery(sy.dofs, sy.doflocs, m.region, degree, bnd)            # no surfaces: one-sided per region
    surfs = {s: (np.unique(m.topo.facets[:, m.facets_tagged(s)]), e.centre, e.axes)
             for s, e in m.surfaces.items() if s > 0}
    f2, g2 = _poly(degree, X)
    for R in (TetRecovery(sy.dofs, sy.doflocs, m.region, degree, bnd),            # one-sided per region
              TetRecovery(sy.dofs, sy.doflocs, m.region, degree, bnd, surfs)):    # two-sided at the surface
        G2 = R.nodal(f2)
        for r in (0, 1):
            on = R.node_region == r
            assert np.max(np.abs(G2[on] - g2[R.node_dof[on]])) < 1e-11, r
    s = _answer(sy, f2)
    el = np.arange(m.nel)
    ref = np.tile(np.array([[0.2], [0.3], [0.1]]), m.nel)
    e = s._at(el, ref)
    assert np.max(np.abs(e["grad_p"] - _poly(degree, e["x"])[1])) < 1e-11


@pytest.mark.parametrize("degree", [1, 2])
def test_recovered_gradient_is_two_valued_across_the_lesion_surface(degree):
    """Recovery nodes are (dof, region) pairs: a dof on the lesion surface has a tissue and a lesion
    value. One-sided fits (no analytic surface) recover a kink, f + χ·ψ·(degree k − 1), exactly on each
    side at the surface; the two-sided fit of the ball mesh reproduces a C¹ field with a Hessian jump,
    f + χψ̃²m, exactly at the surface (same gradient from both sides there)."""
    m = mesh_for(SCENE, 2, 0)
    sy = TetSystem(SCENE, m, degree, degree == 2)
    X = sy.doflocs.T
    bnd = np.unique(m.topo.facets[:, m.topo.f2t[1] < 0])
    psi = (np.sum((X - C) ** 2, 1) - A * A) / (2 * A)
    f, g = _poly(degree, X)
    on = np.abs(psi) < 1e-9
    # one-sided: a kink (degree k + 1 on each side: ψ·l with l of degree k − 1)
    l = 1.0 + X[:, 0] - 2 * X[:, 1] if degree == 2 else np.ones(len(X))
    dl = np.array([1.0, -2.0, 0.0]) if degree == 2 else np.zeros(3)
    R1 = TetRecovery(sy.dofs, sy.doflocs, m.region, degree, bnd)
    G = R1.nodal(f + np.where(psi < 0, psi * l, 0.0))
    P = X[R1.node_dof]
    ps = (np.sum((P - C) ** 2, 1) - A * A) / (2 * A)
    ln = 1.0 + P[:, 0] - 2 * P[:, 1] if degree == 2 else np.ones(len(P))
    want = g[R1.node_dof] + (R1.node_region == 1)[:, None] * (ln[:, None] * (P - C) / A + ps[:, None] * dl)
    surf = on[R1.node_dof]
    assert np.count_nonzero(surf & (R1.node_region == 0)) == np.count_nonzero(surf & (R1.node_region == 1)) > 0
    assert np.max(np.abs(G[surf] - want[surf])) < 1e-10
    jump = np.abs(G[surf & (R1.node_region == 1)] - G[surf & (R1.node_region == 0)])
    assert np.min(np.max(jump, axis=1)) > 1e-3                                # two values per side
    # two-sided (the ball mesh's analytic lesion surface): C¹ with a Hessian jump
    surfs = {s: (np.unique(m.topo.facets[:, m.facets_tagged(s)]), e.centre, e.axes)
             for s, e in m.surfaces.items() if s > 0}
    R2 = TetRecovery(sy.dofs, sy.doflocs, m.region, degree, bnd, surfs)
    G = R2.nodal(f + np.where(psi < 0, psi * psi * l, 0.0))
    assert np.max(np.abs(G[surf] - g[R2.node_dof][surf])) < 1e-10


def test_the_answer_evaluates_recovered_gradients_lazily():
    """fields/eval use the recovered gradients, built once on first evaluation; the element gradients
    stay available (``recovered=False``) and differ from them."""
    s = Fem3DBackend(1).solve(SCENE, n=2, level=0)
    assert s._rec is None
    X = s.probe_points()[::7]
    a = s.eval(X)
    rec = s._rec
    assert rec is not None and s.eval(X) is not None and s._rec is rec
    s.recovered = False
    b = s.eval(X)
    assert np.array_equal(a["p"], b["p"]) and np.max(np.abs(a["grad_u"] - b["grad_u"])) > 1e-6


@pytest.mark.slow
@pytest.mark.xfail(strict=True, raises=ConvergenceError,
                   reason="measured: the periphery maxima are not asymptotic at P2 level 2 (max_level; level 3 is 2.5e6 unknowns) and the recovery at lesion-surface vertices converges at ~1.2, so --tol 1e-2 raises ConvergenceError (fem3d module docstring)")
def test_fem3d_certifies_1e2_with_effectivities_between_1_and_10():
    """fem3d (P2) at tol 1e-2 on the off-centre scene (a = 0.2, d = 0.3, Γ̄ = 1, small strain): the
    estimate holds and is at most 10 × the true error in every quantity against the exact reference."""
    import sys
    from edema_verify import physics3d
    from edema_verify.exact_offcentre import ExactOffCentre
    from edema_verify.quantities import Quantities, _scales, probe, relative_differences, steady_quantities
    sys.path.insert(0, __file__.rsplit("/", 1)[0])
    from test_axisym import _exact_periphery
    ex = ExactOffCentre.from_scene(SCENE)

    def F(rho, z):
        X = np.stack([rho, 0 * rho, z], -1)
        e = ex.eval_cartesian(X)
        return physics3d.derived(X, e["u"], e["grad_u"], e["p"], SCENE.lam, SCENE.mu, "small")
    s = Fem3DBackend(2).solve(SCENE, tol=1e-2)
    est = s.error_estimate
    assert est["relative"] <= 1e-2
    X = probe(s)
    q = steady_quantities(s, X)
    Xc = X / np.maximum(1.0, np.linalg.norm(X, axis=1))[:, None]
    FX = F(np.hypot(Xc[:, 0], Xc[:, 1]), Xc[:, 2])
    fields = {k: np.asarray(FX[k]) for k in q.fields}
    scalars = dict(_exact_periphery(ex, SCENE, F), outflow=float(ex.outflow()))
    d = relative_differences(q, Quantities(fields, scalars, _scales(fields, scalars)))
    for k, v in d.items():
        assert v <= est[k] <= 10 * v + 1e-13, (k, v, est[k])
