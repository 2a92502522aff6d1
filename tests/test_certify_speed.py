"""The faster certified paths (issue #21 item 4) compute the same answers as before: no timing
is asserted here, only that each shortcut changes the cost and not the result."""
import numpy as np
import pytest

from edema_verify.api import get_backend, solve
from edema_verify.scene import named_scene

SCENES = {"finite": lambda: named_scene("fig3"),
          "small": lambda: named_scene("fig3", kinematics="small", gamma="inf"),
          "robin": lambda: named_scene("fig3", gamma=0.3)}


@pytest.mark.parametrize("case", sorted(SCENES))
def test_fixed_mesh_newton_certificate_is_the_bisected_solve_bvp(case):
    """The certificate's Newton on the bisected mesh finds the fixed-mesh collocation solution
    that solve_bvp (no adaptation) finds from the same start."""
    from edema_verify.backends.collocation import CollocationBackend
    be = CollocationBackend()
    sc = SCENES[case]()
    clock = be._deadline(None)
    prob, r, _ = be._solve_robust(sc, be.initial_mesh(sc), 1e-6, be.max_nodes, False, clock)
    xb = np.sort(np.concatenate([r.x, 0.5 * (r.x[:-1] + r.x[1:])]))
    ours = be._fixed_newton(prob, xb, r.sol(xb), clock)
    _, ref, _ = be._solve_robust(sc, xb, 1e-12, xb.size, True, clock, y0=prob.unscale(r.sol(xb)))
    assert ours.step <= 1e-12 and ours.niter <= 3
    assert np.max(np.abs(ours.y - ref.y)) <= 1e-10 * (1.0 + np.max(np.abs(ref.y)))


def test_fixed_mesh_newton_refuses_a_start_it_cannot_converge_from():
    """A wild start is a loud failure (ConvergenceError), never a returned answer."""
    from edema_verify.backends.collocation import CollocationBackend
    from edema_verify.errors import ConvergenceError
    be = CollocationBackend()
    sc = named_scene("fig3")
    clock = be._deadline(None)
    prob, r, _ = be._solve_robust(sc, be.initial_mesh(sc), 1e-4, be.max_nodes, False, clock)
    with pytest.raises(ConvergenceError):
        be._fixed_newton(prob, r.x, 1e3 * np.ones_like(r.y), clock, maxiter=2)


def test_certify_reuses_a_solved_grid_near_the_predicted_base():
    """fd --tol 1e-6 on fig3: the predicted triple's base (386 cells) is within REUSE of the
    solved 400-cell grid, so the triple is 400/800/1600 (5 solves, not 6), and the estimate
    still bounds every quantity's true error; the returned answer's interpolant is the plain one."""
    from edema_verify.certify import _Memo
    from edema_verify.benchmarks import reference, true_errors
    from edema_verify.quantities import estimated
    sc = named_scene("fig3")
    be = get_backend("fd")
    calls = []
    orig = be._solve

    def counted(*a, **k):
        calls.append((a[1], k.get("level")))
        return orig(*a, **k)
    be._solve = counted
    try:
        sol = be.solve(sc, tol=1e-6)
    finally:
        del be._solve
    assert sol.error_estimate["details"]["grids"] == [400, 800, 1600]
    assert len(calls) == 5
    ref = reference(sc)[0]
    true = true_errors(sol, ref, sc)
    est = estimated(sol.error_estimate)
    assert all(true[k] <= est[k] for k in est if k in true)
    assert not isinstance(sol.interpolant, _Memo)
    inner = [c.cell_contents for c in (sol.interpolant.__closure__ or ()) if hasattr(c.cell_contents, "interpolant")]
    assert inner and not any(isinstance(s.interpolant, _Memo) for s in inner)     # the extrapolation's pair
    assert sol.eval(np.linspace(0, 1, 5))["u"].flags.writeable


@pytest.mark.parametrize("case", sorted(SCENES))
@pytest.mark.parametrize("degree", [1, 2])
def test_fem_banded_jacobian_is_the_sparse_one(case, degree):
    from edema_verify.backends.fem import FEMSystem
    from edema_verify.backends.fem_common import LagrangeMesh
    from edema_verify.grids import layer_grid
    from edema_verify.newton import _factor
    sc = SCENES[case]()
    mesh = LagrangeMesh(layer_grid(sc, 20), degree)
    a, b = FEMSystem(sc, mesh), FEMSystem(sc, mesh, banded=True)
    rng = np.random.default_rng(1)
    x = 0.05 * rng.random(a.N)
    A, B = a.jacobian(x), b.jacobian(x)
    np.testing.assert_array_equal(A.toarray(), B.toarray())
    rhs = rng.random(a.N)
    xa, xb = _factor(A, 0).solve(rhs), _factor(B, 0).solve(rhs)
    assert np.max(np.abs(A @ xb - rhs)) <= 1e-10 * np.max(np.abs(rhs)) * (1 + np.abs(A).sum(axis=1).max())
    assert np.max(np.abs(xa - xb)) <= 1e-8 * np.max(np.abs(xa))


@pytest.mark.parametrize("case", sorted(SCENES))
def test_fem_newton_answer_unchanged_by_the_banded_factorisation(case):
    """Newton on a fem mesh gives the same answer with the banded Jacobian (the backend's) as
    with the sparse one, to Newton's tolerance."""
    from edema_verify.backends.fem import FEMSystem
    from edema_verify.backends.fem_common import LagrangeMesh
    from edema_verify.grids import layer_grid
    from edema_verify.newton import solve_nonlinear
    sc = SCENES[case]()
    mesh = LagrangeMesh(layer_grid(sc, 40, 0, graded=True, origin=1.5), 2)
    out = []
    for banded in (False, True):
        first = FEMSystem(sc, mesh, banded=banded)
        make = lambda s, f=first, b=banded: f if s is sc else FEMSystem(s, mesh, banded=b)
        _, res, _ = solve_nonlinear(sc, make, lambda st: np.zeros(st.N))
        out.append(res.x)
    assert np.max(np.abs(out[0] - out[1])) <= 1e-9 * (1.0 + np.max(np.abs(out[0])))


def test_permuted_banded_products_and_solves_are_in_the_matrix_own_order():
    """newton.PermutedBanded: A v and the LU solve of A x = b agree with the dense A (whose symmetric
    permutation A[perm][:, perm] is the stored band), in O(N·band) for the product."""
    from edema_verify.newton import PermutedBanded, _BandedLU
    rng = np.random.default_rng(1)
    n, lo, up = 30, 2, 3
    ab = rng.standard_normal((lo + up + 1, n))
    ab[up] += 10.0                                          # diagonally dominant: pivoting stays in band
    perm = rng.permutation(n)
    A = PermutedBanded(ab, lo, up, perm)
    M = A.toarray()
    B = M[np.ix_(perm, perm)]
    assert np.count_nonzero(np.triu(B, up + 1)) == 0 and np.count_nonzero(np.tril(B, -lo - 1)) == 0
    v = rng.standard_normal(n)
    np.testing.assert_allclose(A @ v, M @ v, rtol=0, atol=1e-12)
    np.testing.assert_allclose(_BandedLU(A).solve(v), np.linalg.solve(M, v), rtol=0, atol=1e-10)
    rows = rng.permutation(n)                                 # separate row and column orders (collocation's)
    A2 = PermutedBanded(ab, lo, up, perm, rows=rows)
    M2 = A2.toarray()
    assert np.count_nonzero(np.triu(M2[np.ix_(rows, perm)], up + 1)) == 0
    np.testing.assert_allclose(A2 @ v, M2 @ v, rtol=0, atol=1e-12)
    np.testing.assert_allclose(_BandedLU(A2).solve(v), np.linalg.solve(M2, v), rtol=0, atol=1e-10)


def test_fixed_mesh_newton_without_scipys_internals_falls_back_to_solve_bvp(monkeypatch):
    """The certificate's Newton uses private solve_bvp internals; where they differ (simulated: the banded
    system cannot be built from them) it is a ConvergenceError naming why, and the certified path
    re-solves on the bisected mesh with solve_bvp: the same answer and estimate."""
    from edema_verify.backends import collocation
    from edema_verify.errors import ConvergenceError
    be = collocation.CollocationBackend()
    sc = named_scene("fig3")
    ref = be.solve(sc, tol=1e-5)
    clock = be._deadline(None)
    prob, r, _ = be._solve_robust(sc, be.initial_mesh(sc), 1e-4, be.max_nodes, False, clock)

    def missing(*args, **kw):
        raise AttributeError("module 'scipy.integrate._bvp' has no attribute 'compute_jac_indices'")
    monkeypatch.setattr(collocation, "_system", missing)
    with pytest.raises(ConvergenceError, match="solve_bvp internals differ"):
        be._fixed_newton(prob, r.x, r.y, clock)
    again = be.solve(sc, tol=1e-5)
    R = np.linspace(0, 1, 41)
    np.testing.assert_allclose(again.eval(R)["p"], ref.eval(R)["p"], rtol=0, atol=1e-9)
    assert again.error_estimate["relative"] == pytest.approx(ref.error_estimate["relative"], rel=1e-3)
    assert again.error_estimate["relative"] <= 1e-5
