"""Tests written to kill surviving mutants of ``backends/axisym.py`` (issue #25, item 3; ``tools/mutation.py
--modules axisym``), in the style of tests/test_mutants.py: each test checks a property that follows from
the discretisation or the driver's documented rule, computed independently of the code under test
(polynomials reproduced exactly, evaluation at the same points, the free residual at the answer, a
norm of known constant errors), and its docstring names the mutants it kills (mutmut 3.10 names,
``edema_verify.backends.axisym.<mangled function>__mutmut_N``). Tiny meshes (n = 1 or 2, levels 0–2):
the whole file runs in seconds. The fixtures are function-scoped on purpose: mutmut 3 attributes the calls
made while a module-scoped fixture is built to one test only, and runs only that test against a mutant
of those functions.
"""
import math

import numpy as np
import pytest

from edema_verify.errors import ConvergenceError, Unsupported
from edema_verify.lesions import LesionScene

pytest.importorskip("gmsh")
pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")

from edema_verify.backends import axisym  # noqa: E402
from edema_verify.backends.axisym import AxisymBackend, AxisymSolution  # noqa: E402
from edema_verify.meshing import _lagrange_element  # noqa: E402
from edema_verify.quantities import estimated, probe, relative_differences, steady_quantities  # noqa: E402

# the half-disc's ½∫ρ dρ dz: the weight of a constant error in the per-unit-solid-angle L² norms
HALF_DISC = 1.0 / 3.0


def scene(kinematics="small", gamma=2.0, **kw):
    kw.setdefault("Y", 1.0)
    return LesionScene.off_centre(a=0.25, d=0.3, Lp_lesion=10.0, Lp_tissue=0.1, gamma=gamma, kinematics=kinematics,
                                  **kw)


def copy_unrecovered(s):
    """The same answer evaluated with the element gradients (``recovered=False``)."""
    return AxisymSolution(s.scene, s.backend, s.system, s.xu, s.xp, resolution=s.resolution, setup_time=0.0,
                          solve_time=0.0, backward_error=s.backward_error, diagnostics=s.diagnostics, recovered=False)


@pytest.fixture
def sol():
    """P2, one off-centre lesion, Robin, n = 2, level 1 (1e3 dofs per field)."""
    return AxisymBackend(2).solve(scene(), n=2, level=1)


@pytest.fixture
def sol_p1():
    return AxisymBackend(1).solve(scene(), n=2, level=1)


def _rng_points(k, seed=0, rmax=0.97):
    rng = np.random.default_rng(seed)
    r = rmax * np.sqrt(rng.uniform(0, 1, k))
    t = rng.uniform(0.02, math.pi - 0.02, k)
    return r * np.sin(t), r * np.cos(t)


# ---- evaluation helpers ------------------------------------------------------------------------
def test_nodal_values_at_are_the_element_polynomials_there(sol):
    """Kills xǁAxisymSolutionǁnodal_values_at__mutmut_32 (u_ρ values dropped) and _48 (u_z read from the
    interleaved slot 2i − 1, i.e. the previous dof's u_ρ): the warm start of a finite-strain level is the
    coarser answer's interpolant, so its nodal vectors must be the answer's values at those points."""
    rho, z = _rng_points(60, seed=1)
    P = np.vstack([rho, z])
    xu, xp = sol.nodal_values_at(P)
    e = sol.eval_rz(rho, z)
    np.testing.assert_allclose(xp, e["p"], rtol=0, atol=1e-12 * np.max(np.abs(e["p"])))
    for c, k in ((0, "u_rho"), (1, "u_z")):
        np.testing.assert_allclose(xu[c::2], e[k], rtol=0, atol=1e-12 * np.max(np.abs(e[k])))
    assert np.max(np.abs(xu[1::2])) > 0.1 * np.max(np.abs(xu[0::2]))        # off-centre: u_z is not small


@pytest.mark.parametrize("degree", [2, 1])
def test_deformed_mesh_moves_every_geometry_node_by_u(degree, sol, sol_p1):
    """Kills xǁAxisymSolutionǁdeformed_mesh__mutmut_8 (the vertex count lost: u sliced wrongly) and _19
    (vertices moved by −u): the deformed mesh's vertices are X + u_h(X) (and for P2 the edge nodes too; for
    P1, straight, the edge nodes are the midpoints of the moved vertices); same connectivity and regions."""
    s = sol if degree == 2 else sol_p1
    m, dm = s.mesh, s.deformed_mesh()
    ev = s.eval_rz(m.p[0], m.p[1])
    np.testing.assert_allclose(dm.p - m.p, np.vstack([ev["u_rho"], ev["u_z"]]), rtol=0, atol=1e-13)
    if degree == 2:
        em = s.eval_rz(np.clip(m.mid[0], 0, None), m.mid[1])
        np.testing.assert_allclose(dm.mid - m.mid, np.vstack([em["u_rho"], em["u_z"]]), rtol=0, atol=1e-13)
    else:
        np.testing.assert_allclose(dm.mid, 0.5 * (dm.p[:, m.facets[0]] + dm.p[:, m.facets[1]]), rtol=0, atol=1e-15)
    assert np.array_equal(dm.t, m.t) and np.array_equal(dm.region, m.region)
    assert np.max(np.abs(dm.p - m.p)) > 1e-3                                    # it did move


def test_deformed_mesh_refuses_high_order_geometry():
    s = AxisymBackend(3).solve(scene(), n=1, level=0)
    with pytest.raises(Unsupported, match="P1/P2"):
        s.deformed_mesh()


def test_fields_rz_are_fields_on_the_meridian_half_plane(sol):
    """Kills xǁAxisymSolutionǁfields_rz__mutmut_19 (the y coordinate 0/ρ: NaN on the axis): fields_rz(ρ, z)
    is fields at (ρ, 0, z), the axis included, in the shape of the input."""
    rho, z = np.meshgrid([0.0, 0.1, 0.45, 0.8], [-0.5, 0.0, 0.3, 0.55])
    a = sol.fields_rz(rho, z)
    b = sol.fields(np.stack([rho.ravel(), 0 * rho.ravel(), z.ravel()], -1))
    assert set(a) == set(b)
    for k in b:
        assert a[k].shape == rho.shape
        np.testing.assert_array_equal(a[k].ravel(), b[k])


def test_cartesian_evaluation_reports_the_cylindrical_components(sol):
    """Kills xǁAxisymSolutionǁ_cartesian__mutmut_68 (the key "u_z" misspelt): eval's u_ρ, u_z are the meridian
    values, and u = (u_ρ cos φ, u_ρ sin φ, u_z) at azimuth φ."""
    rho, z = _rng_points(20, seed=2)
    phi = np.linspace(0.1, 5.0, rho.size)
    X = np.stack([rho * np.cos(phi), rho * np.sin(phi), z], -1)
    e, m = sol.eval(X), sol.eval_rz(rho, z)
    np.testing.assert_allclose(e["u_rho"], m["u_rho"], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(e["u_z"], m["u_z"], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(e["u"], np.stack([m["u_rho"] * np.cos(phi), m["u_rho"] * np.sin(phi), m["u_z"]], -1),
                               rtol=1e-12, atol=1e-15)


def test_probe_points_are_evaluated_in_the_element_that_made_them(sol):
    """Kills xǁAxisymSolutionǁ_where__mutmut_13 (the probe memo's key None: every probe point located
    afresh): a probe point is evaluated in the element it was made from. With the element gradients
    (``recovered=False``) the fields jump between elements, so at a shared node each element's copy has its
    own value, and point location picks one element for all copies. (The recovered fields are continuous:
    there the memo saves only the location.)"""
    s = copy_unrecovered(sol)
    X = s.probe_points()
    nel, k = s.mesh.nel, axisym._PROBE_REF.shape[1]
    elem, ref = np.repeat(np.arange(nel), k), np.tile(axisym._PROBE_REF, nel)
    own, _ = s._fields_ref(elem, ref)
    F = s.fields(X)
    for key in ("p", "stretch_r", "compressive_stress_t", "J"):
        np.testing.assert_array_equal(F[key], own[key])
    # the precondition that makes the memo matter: at shared nodes the located element's value differs
    loc = s._fields(X, *s._locate(np.hypot(X[:, 0], X[:, 1]), X[:, 2]))
    assert np.max(np.abs(loc["stretch_r"] - own["stretch_r"])) > 1e-4 * np.max(np.abs(own["stretch_r"] - 1))
    rec = sol.fields(X)
    np.testing.assert_allclose(rec["stretch_r"], sol._fields_ref(elem, ref)[0]["stretch_r"], rtol=1e-12)


def test_near_axis_hoop_is_the_radial_derivative_at_half_rho(sol):
    """Kills xǁAxisymSolutionǁ_half_rho_derivative__mutmut_29 (Newton update dropped) and _48 (r[2]): without
    recovery the hoop strain below ρ = CENTRE is ∂ρu_ρ at (ρ/2, z) in the same element, which is u_ρ/ρ to
    O(ρ) (u_ρ vanishes on the axis)."""
    s = copy_unrecovered(sol)
    z = np.linspace(-0.9, 0.9, 13)
    rho = np.full(z.size, 0.3 * 1e-4)
    assert rho[0] < axisym.physics.CENTRE
    e, half = s.eval_rz(rho, z), s.eval_rz(rho / 2, z)
    np.testing.assert_allclose(e["hoop"], half["du_rho_drho"], rtol=1e-9, atol=1e-14)
    scale = np.max(np.abs(e["hoop"]))
    assert scale > 1e-4
    np.testing.assert_allclose(e["hoop"], e["u_rho"] / rho, rtol=0, atol=1e-3 * scale)


def test_error_norms_weigh_each_component_of_a_known_error(sol):
    """Kills xǁAxisymSolutionǁ_recovered_norms__mutmut_45 (∂ρp dropped from grad_p_rec) and _69 (∂z u_z
    dropped from grad_u_rec), and the like in error_norms: against an "exact" solution equal to the answer's
    own fields plus constant offsets c_k, each norm is (½∫ρ dρ dz · Σ c_k²)^½ = (Σ c_k² / 3)^½."""
    sy = sol.system
    c = {"p": 0.5, "u_rho": 0.25, "u_z": 0.75, "dp_drho": 1.0, "dp_dz": 2.0, "du_rho_drho": 3.0, "du_rho_dz": 4.0,
         "du_z_drho": 5.0, "du_z_dz": 6.0, "hoop": 7.0}
    want = {"p": 0.25, "u": 0.25 ** 2 + 0.75 ** 2, "grad_p": 1 + 4, "grad_u": 9 + 16 + 25 + 36 + 49}
    want = {k: math.sqrt(HALF_DISC * v) for k, v in want.items()}
    want["grad_p_rec"], want["grad_u_rec"] = want["grad_p"], want["grad_u"]

    def offset(s):
        def exact_rz(rho, z):
            e = s.eval_rz(rho, z)
            if not s.recovered:                     # error_norms' element hoop is u_ρ/ρ at every quadrature point
                e["hoop"] = e["u_rho"] / rho
            return {k: v + c[k] for k, v in e.items()}
        return exact_rz
    rec, elem = sol.error_norms(offset(sol)), copy_unrecovered(sol).error_norms(offset(copy_unrecovered(sol)))
    for k in ("grad_p_rec", "grad_u_rec"):
        assert rec[k] == pytest.approx(want[k], rel=1e-4), k
    for k in ("p", "u", "grad_p", "grad_u"):
        assert elem[k] == pytest.approx(want[k], rel=1e-4), k
    assert sy.rho.min() > axisym.physics.CENTRE


# ---- finite strain ----------------------------------------------------------------------------
def test_admissible_rejects_exactly_the_inverted_states():
    """Kills xǁMeridianSystemǁadmissible__mutmut_15 (J − 1 > +1 required: every state with J < 2 refused, so
    no finite-strain answer would be returned) and the like: J > 0 and a positive hoop stretch are admissible,
    u = c x with c = −1.5 (J < 0) and a hoop stretch −0.5 (J > 0) are not; small strain is always admissible."""
    sc = scene("finite")
    sy = axisym.MeridianSystem(sc, axisym.mesh_for(sc, 1, 0), 2, True)
    rho, z = sy.bp.doflocs
    xp = np.zeros(sy.nd)

    def u(cr, cz):
        xu = np.zeros(2 * sy.nd)
        xu[0::2], xu[1::2] = cr * rho, cz * z
        return xu
    assert sy.admissible(u(0.0, 0.0), xp) and sy.admissible(u(-0.5, -0.5), xp) and sy.admissible(u(0.8, 0.6), xp)
    assert not sy.admissible(u(-1.5, -1.5), xp)                  # J = (−0.5)³
    assert not sy.admissible(u(-1.5, 2.5), xp)                   # J = (−0.5)(3.5)(−0.5) > 0, hoop stretch −0.5
    small = axisym.MeridianSystem(scene(), axisym.mesh_for(sc, 1, 0), 2, True)
    assert small.admissible(u(-1.5, -1.5), xp)


class _FakeCertify:
    """certify_steady's contract for _solve_tol: solves the given levels of n through ``solve_level``
    (passing no guess: the driver decides the warm start) and returns the finest with a zero estimate for
    every quantity, so that every periphery estimate is the driver's floor. Records the targets asked for."""

    def __init__(self, n, levels):
        self.n, self.levels, self.targets, self.sols = n, levels, [], []

    def __call__(self, backend, scene, tol, solve_level, *, n0, order, max_level, **kw):
        from edema_verify.quantities import estimate_record
        self.targets.append(tol)
        self.kw = kw
        self.sols = [solve_level(self.n, lev, None) for lev in self.levels]
        top = self.sols[-1]
        keys = relative_differences(steady_quantities(top, probe(top)), steady_quantities(top, probe(top)))
        top.error_estimate = estimate_record({k: 0.0 for k in keys}, "richardson (fake)")
        return top


def _driver(monkeypatch, be, fake):
    """``be`` with certify_steady replaced by ``fake`` and _solve recording the guesses it is handed."""
    import edema_verify.certify
    guesses = []
    real = be._solve

    def recording(scene, n, level=0, guess=None, **kw):
        guesses.append((level, guess))
        return real(scene, n, level=level, guess=guess, **kw)
    monkeypatch.setattr(edema_verify.certify, "certify_steady", fake)
    monkeypatch.setattr(be, "_solve", recording)
    return guesses


def test_tol_driver_on_finite_strain(monkeypatch):
    """P2 finite strain through the --tol driver on levels 0, 1 of n = 2 (certify_steady faked).

    Warm start: kills xǁAxisymBackendǁ_solve_tol__mutmut_4 (no guess ever), _12 ("FINITE") and
    xǁAxisymBackendǁ_solve__mutmut_70 (the guess ignored): each finite-strain level is solved from the
    answer one level below (README: the --tol levels are warm-started), and Newton reports the warm start.
    The answers: kills xǁAxisymBackendǁ_solve__mutmut_130 (message None): the residual on the free dofs
    vanishes to Newton's tolerance, J > 0, and the record says Newton converged.
    The periphery floor of P1/P2 (MAX_FLOOR = 1): each maximum's estimate is at least its last difference
    |Q_ℓ − Q_ℓ−1|, the other quantities keep certify_steady's; the estimate is their worst and the method
    says so (kills _solve_tol mutants dropping or misapplying the floor)."""
    be, fake = AxisymBackend(2), _FakeCertify(2, (0, 1))
    guesses = _driver(monkeypatch, be, fake)
    sol = be._solve_tol(scene("finite", Y=2.0), tol=1.0)
    assert guesses[0] == (0, None)
    assert guesses[1][0] == 1 and guesses[1][1] is fake.sols[0]
    assert sol is fake.sols[1] and sol.diagnostics["warm_start"] is True
    assert fake.sols[0].diagnostics["warm_start"] is False
    for s in fake.sols:
        sy = s.system
        Ru, Rp = sy.residual(s.xu, s.xp)
        Ru0, _ = sy.residual(sy.lift()[0], s.xp)              # the load: the pressure at u = 0
        _, Rp0 = sy.residual(*sy.lift())
        assert np.linalg.norm(Ru[sy.Iu]) <= 1e-9 * np.linalg.norm(Ru0[sy.Iu])
        assert np.linalg.norm(Rp[sy.Ip]) <= 1e-9 * np.linalg.norm(Rp0[sy.Ip])
        assert sy.admissible(s.xu, s.xp) and s.message == "Newton converged" and s.iterations >= 1
        assert s.backward_error <= 1e-8
    small = AxisymBackend(2)._solve(scene(), 1)
    assert small.message == "linear solves verified by residual" and small.iterations == 1
    prev = fake.sols[0]
    P = probe(prev)
    d = relative_differences(steady_quantities(prev, P), steady_quantities(sol, P))
    est = sol.error_estimate
    # two levels: no last ratio, so P2's floor applies to every maximum (MAX_FLOOR; in the working tree's
    # ratio rule "unknown" also floors, there at MAX_FLOOR_P2)
    f = getattr(be, "_crossing_floor", axisym.MAX_FLOOR)
    for k in estimated(est):
        assert est[k] == max(f * d[k] if k in AxisymSolution.PERIPHERY else 0.0, axisym.EST_ROUND), k
    assert all(d[k] > 0 for k in AxisymSolution.PERIPHERY)
    assert est["relative"] == max(f * d[k] for k in AxisymSolution.PERIPHERY)
    assert f"periphery maxima at least {f:g} x their last difference" in est["method"]
    assert est["details"]["target"] == 1.0


def test_tol_driver_floor_only_past_the_crossing_ratio_for_p3(monkeypatch):
    """Kills xǁAxisymBackendǁ_solve_tol__mutmut_51 (the level before last looked up at ℓ + 2) and _74 (the
    ratio computed only when that level is missing): for P3/P4 the floor (½ × the last difference) applies
    only where the last ratio d_{ℓ−1}/d_ℓ exceeds 2^(q+½) = 16, elsewhere certify_steady's estimate stays."""
    be, fake = AxisymBackend(3), _FakeCertify(2, (0, 1, 2))
    guesses = _driver(monkeypatch, be, fake)
    sol = be._solve_tol(scene(), tol=1.0)
    assert [g for _, g in guesses] == [None, None, None]                 # small strain: no warm start
    s0, s1, s2 = fake.sols
    P1_, P0_ = probe(s1), probe(s0)
    d = relative_differences(steady_quantities(s1, P1_), steady_quantities(s2, P1_))
    d0 = relative_differences(steady_quantities(s0, P0_), steady_quantities(s1, P0_))
    ratio = {k: d0[k] / d[k] for k in AxisymSolution.PERIPHERY}
    crossing = 2.0 ** (be.certify_order + 0.5)
    assert any(r > crossing for r in ratio.values()) and any(r <= crossing for r in ratio.values()), ratio
    for k, r in ratio.items():
        assert sol.error_estimate[k] == max(0.5 * d[k] if r > crossing else 0.0, axisym.EST_ROUND), (k, r)
    assert "where its ratio exceeds 2^(q+1/2)" in sol.error_estimate["method"]


def test_tol_driver_tightens_the_target_and_gives_up_after_six(monkeypatch):
    """When the floored estimate exceeds tol the certification reruns at a tighter target (by at most 4 per
    round: a coarse floor must not force a far grid), six rounds, then ConvergenceError."""
    be, fake = AxisymBackend(1), _FakeCertify(1, (0, 1))
    _driver(monkeypatch, be, fake)
    with pytest.raises(ConvergenceError, match="periphery maxima do not certify to 1e-12"):
        be._solve_tol(scene(), tol=1e-12)
    t = fake.targets
    assert len(t) == 6 and t[0] == 1e-12
    assert all(0.25 * a == pytest.approx(b, rel=1e-12) for a, b in zip(t, t[1:]))


# ---- multigrid ----------------------------------------------------------------------------------
def _straight_nodes(elem_dofs, t, p, degree, nd):
    """Positions of the Lagrange P_degree dofs on the straight (affine) triangles (vertices ``p``, ``t``)."""
    ref = np.asarray(_lagrange_element(degree).doflocs, dtype=float)              # (nl, 2)
    lam = np.stack([1.0 - ref[:, 0] - ref[:, 1], ref[:, 0], ref[:, 1]])           # (3, nl)
    X = np.einsum("dve,vl->dle", p[:, t], lam)                                     # (2, nl, nel)
    out = np.full((2, nd), np.nan)
    out[:, elem_dofs] = X
    return out


@pytest.fixture
def p3_system():
    """P3 on n = 2, level 1 of its own meshes (a/4 at the lesion circle: not the scene's default mesh)."""
    sc = scene(gamma=math.inf)
    return axisym.MeridianSystem(sc, axisym.mesh_for(sc, 2, 1, lesion_cells=4), 3, True)


def test_degree_prolongations_reproduce_polynomials_exactly(p3_system):
    """Kills xǁMeridianSystemǁprolongations__mutmut_30 (the coarse P2 shape functions evaluated at (η, η)) and
    _91 (a P3 dof map for the P2 level): the prolongations P3 ← P2 ← P1 are exact embeddings, so the coarse
    nodal values of a quadratic (linear) function on the straight triangles prolong to its fine nodal values;
    the vector block is the same per component."""
    from skfem import MeshTri1
    from skfem.assembly import Dofs
    sy = p3_system
    m = sy.mesh
    Ps = sy.prolongations(np.arange(sy.nd), 1)
    assert len(Ps) == 3
    ed2 = Dofs(MeshTri1(m.p, m.t), _lagrange_element(2)).element_dofs
    nd2 = int(ed2.max()) + 1
    X3 = _straight_nodes(sy.bp.element_dofs, m.t, m.p, 3, sy.nd)
    X2 = _straight_nodes(ed2, m.t, m.p, 2, nd2)
    q = lambda X: 0.3 + X[0] - 2 * X[1] + 1.5 * X[0] ** 2 - X[0] * X[1] + 0.7 * X[1] ** 2
    lin = lambda X: 0.3 + X[0] - 2 * X[1]
    np.testing.assert_allclose(Ps[0] @ q(X2), q(X3), rtol=0, atol=1e-13)
    np.testing.assert_allclose(Ps[1] @ lin(m.p), lin(X2), rtol=0, atol=1e-13)
    Pu = sy.prolongations(np.arange(2 * sy.nd), 2)
    c = np.random.default_rng(4).normal(size=Pu[0].shape[1])
    for comp in (0, 1):
        np.testing.assert_allclose((Pu[0] @ c)[comp::2], Ps[0] @ c[comp::2], rtol=0, atol=1e-13)


def test_level_prolongation_of_a_refinement_keeps_its_parents(p3_system):
    """Kills x__parents__mutmut_5 (the mesh's own refinement parents ignored: the scene's default mesh looked
    up instead, which for lesion_cells = 4 is another triangulation, so the multigrid lost its level): the
    hierarchy of a level-1 mesh ends with the P1 step to level 0, the parent vertices kept, a new vertex the
    mean of its parent edge's ends (rows ½, ½), and restricted to the free dofs (Γ̄ = ∞: p fixed on r = 1) no
    coarse function is nonzero at a fixed fine dof."""
    sy = p3_system
    par = sy.mesh._cache["parent"]
    npv = par.p.shape[1]
    P = sy.prolongations(np.arange(sy.nd), 1)[-1].toarray()
    assert P.shape == (sy.mesh.p.shape[1], npv)
    np.testing.assert_array_equal(P[:npv], np.eye(npv))
    np.testing.assert_array_equal(P[npv:].sum(1), 1.0)
    assert set(np.unique(P[npv:])) == {0.0, 0.5}
    Pr = sy.prolongations(sy.Ip, 1)
    assert len(Pr) == 3 and Pr[0].shape[0] == sy.Ip.size
    assert all(a.shape[1] == b.shape[0] for a, b in zip(Pr, Pr[1:]))
    full = sy.prolongations(np.arange(sy.nd), 1)[0]
    fixed = np.ones(sy.nd, bool)
    fixed[sy.Ip] = False
    keep = np.diff(full[fixed].tocsc().indptr) == 0
    assert keep.sum() == Pr[0].shape[1] < full.shape[1]
    assert abs(Pr[0] - full[~fixed][:, keep]).max() == 0.0


def test_auto_solver_rule(p3_system, monkeypatch):
    """Kills x_solve_spd__mutmut_28 ("MG": auto above the size limit fell back to pyamg) and
    xǁMeridianSystemǁ_step__mutmut_34 (the per-degree limit applied to the pressure block instead of the
    elasticity block): "auto" is SuperLU up to the limit, geometric multigrid CG above it (pyamg without a
    hierarchy), the limit of the u block per degree (P3: 1e5), of the p block AUTO_DIRECT; each answer solves
    the system."""
    sy = p3_system
    o = sy.small_operators()
    A = o["Kpp"][sy.Ip][:, sy.Ip]
    b = np.random.default_rng(6).normal(size=A.shape[0])
    hier = lambda: sy.prolongations(sy.Ip, 1)
    for kw, name in (({"direct_max": 10, "hierarchy": hier}, "mg-cg"), ({"direct_max": 10}, "pyamg-cg"),
                     ({"hierarchy": hier}, "superlu")):
        x, used = axisym.solve_spd(A, b, "auto", **kw)
        assert used == name and np.linalg.norm(A @ x - b) <= 1e-11 * np.linalg.norm(b), name
    xu0, xp0, info0 = sy.solve_small()                         # the default is "auto" (solve_small__mutmut_2)
    assert info0["solver_p"] == "superlu"
    nu, np_ = sy.Iu.size, sy.Ip.size
    assert np_ < nu
    monkeypatch.setattr(axisym, "AUTO_DIRECT", np_ - 1)           # p above its limit, u below P3's
    monkeypatch.setitem(axisym.AUTO_DIRECT_BY_DEGREE, 3, nu + 1)
    info = sy.solve_small("auto")[2]
    assert (info["solver_p"], info["solver_u"]) == ("mg-cg", "superlu")
    monkeypatch.setattr(axisym, "AUTO_DIRECT", np_ + 1)
    monkeypatch.setitem(axisym.AUTO_DIRECT_BY_DEGREE, 3, nu - 1)
    info = sy.solve_small("auto")[2]
    assert (info["solver_p"], info["solver_u"]) == ("superlu", "mg-cg")


def test_unconverged_cg_names_its_iterations(p3_system, monkeypatch):
    """Kills x_solve_spd__mutmut_112 (the iteration counter overwritten): a CG that stops unconverged raises
    ConvergenceError with scipy's info and the number of iterations it made (counted by the callback)."""
    sy = p3_system
    A = axisym.sp.csr_matrix(sy.small_operators()["Kpp"])[sy.Ip][:, sy.Ip]

    def stalled(A, b, callback=None, **kw):
        for _ in range(7):
            callback(np.zeros_like(b))
        return np.zeros_like(b), 7
    monkeypatch.setattr(axisym.spla, "cg", stalled)
    with pytest.raises(ConvergenceError, match=r"mg-cg did not converge \(info 7 after 7 iterations\)"):
        axisym.solve_spd(A, np.ones(A.shape[0]), "mg", hierarchy=lambda: sy.prolongations(sy.Ip, 1))


# ---- the answer's record and contract (paths no other fast test takes) ---------------------------
def test_answer_record(sol):
    """The resolution record (h = 1/(n 2^level), elements, unknowns = 3 × scalar dofs), the timings and the
    verified backward error of a small-strain answer."""
    r = sol.resolution
    assert (r["n"], r["level"], r["degree"], r["curved"]) == (2, 1, 2, True)
    assert r["h"] == 1.0 / (2 * 2) and r["elements"] == sol.mesh.nel
    assert r["unknowns"] == 3 * sol.system.nd == sol.diagnostics["unknowns"]
    assert sol.setup_time >= 0 and sol.solve_time >= 0 and sol.wall_time == sol.setup_time + sol.solve_time
    assert 0 <= sol.backward_error <= axisym.FTOL
    assert sol.backward_error == max(sol.diagnostics["backward_error"].values())
    assert sol.diagnostics["solver"] == {"p": "superlu", "u": "superlu"}
    assert sol.backend == "axisym" and sol.iterations == 1
    assert copy_unrecovered(sol).iterations == 1          # kills xǁAxisymSolutionǁ__init____mutmut_10: one linear step


def test_backend_degrees():
    """Names per degree, the a-priori orders (L² k + 1, H¹ k), and only degrees 1–4."""
    for k, name in ((1, "axisym-p1"), (2, "axisym"), (3, "axisym-p3"), (4, "axisym-p4")):
        be = AxisymBackend(k)
        assert be.name == name and be.orders == {"L2": k + 1.0, "H1": float(k)}
        assert be.certify_order <= k + 0.5 and be.tolerances == sorted(be.tolerances, reverse=True)
    with pytest.raises(axisym.ValidationError, match="degree must be 1, 2, 3 or 4"):
        AxisymBackend(5)
    with pytest.raises(axisym.ValidationError, match="curved geometry is for P2; P1 uses straight"):   # _solve__mutmut_20
        AxisymBackend(1).solve(scene(), n=1, curved=True)


def test_p1_element_gradients_are_the_derivatives_of_its_values(sol_p1):
    """Kills x__shape__mutmut_18 (∂η of the first P1 shape function +1): with ``recovered=False`` the
    gradients are the element polynomials' own; P1 is linear per element, so they equal central differences
    of its values inside the element."""
    s = copy_unrecovered(sol_p1)
    m = s.mesh
    c = m.p[:, m.t].mean(axis=1)                                        # centroids (2, nel)
    h = 1e-3 * np.sqrt(np.min(s.mesh.areas()))
    e = s.eval_rz(c[0], c[1])
    for key, dk in (("p", "dp"), ("u_rho", "du_rho"), ("u_z", "du_z")):
        for a, name in ((0, "drho"), (1, "dz")):
            off = np.zeros((2, 1))
            off[a] = h
            fd = (s.eval_rz(*(c + off))[key] - s.eval_rz(*(c - off))[key]) / (2 * h)
            got = e[f"{dk}_{name}"]
            np.testing.assert_allclose(got, fd, rtol=1e-6, atol=1e-7 * np.max(np.abs(fd)) + 1e-12)


def test_p3_carries_its_own_high_order_geometry():
    """Kills xǁMeridianSystemǁ__init____mutmut_11 (P3 on the P2 isoparametric geometry): P3/P4 integrate on
    their own P_k geometry, whose area of the half-disc (π/2) and ∫ρ (2/3) converge at 2k, not 4: on the
    same mesh the P3 errors are several times smaller than P2's."""
    sc = scene()
    m = axisym.mesh_for(sc, 2, 0, lesion_cells=4)
    err = {}
    for k in (2, 3):
        sy = axisym.MeridianSystem(sc, m, k, True)
        err[k] = (abs(np.sum(sy.bp.dx) - math.pi / 2), abs(np.sum(sy.w) - 2.0 / 3.0))
    assert err[3][0] < err[2][0] / 4 and err[3][1] < err[2][1] / 4, err


def test_solve_pressure_is_the_small_strain_pressure(sol):
    """solve_pressure (the pressure alone) is the p of the coupled small-strain solve, verified."""
    xp, berr = sol.system.solve_pressure("direct")
    np.testing.assert_allclose(xp, sol.xp, rtol=0, atol=1e-13 * np.max(np.abs(sol.xp)))
    assert 0 <= berr <= axisym.FTOL


def test_points_outside_the_half_disc_are_refused(sol):
    """Kills xǁAxisymSolutionǁ_locate__mutmut_8 (the message of non-finite points lost) and the like."""
    for rho, z in ((np.nan, 0.0), (0.2, np.inf)):
        with pytest.raises(axisym.ValidationError, match="finite numbers"):
            sol.eval_rz(rho, z)
    for rho, z in ((-1e-3, 0.0), (0.8, 0.8)):
        with pytest.raises(axisym.ValidationError, match="half-disc"):
            sol.eval_rz(rho, z)
    with pytest.raises(axisym.ValidationError, match="shape"):
        sol.fields(np.zeros((3, 2)))
    e = sol.eval_rz(np.array([[0.0, 0.3], [0.5, 0.6]]), 0.1)                     # broadcast, shape kept
    assert e["p"].shape == (2, 2) and set(e) >= {"p", "dp_drho", "du_z_dz", "hoop"}


def test_probe_points_append_meridian_or_cartesian_extras(sol):
    base = sol.probe_points()
    assert base.shape == (10 * sol.mesh.nel, 3) and np.all(base[:, 1] == 0)
    X = sol.probe_points(extra=[[0.1, 0.2], [0.3, -0.4]])
    np.testing.assert_array_equal(X[-2:], [[0.1, 0.0, 0.2], [0.3, 0.0, -0.4]])
    X = sol.probe_points(extra=[[0.1, 0.2, 0.3]])
    np.testing.assert_array_equal(X[-1], [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(X[:-1], base)


def test_sealed_boundary_has_no_outflow_and_p_is_Y():
    """Γ̄ = 0: no flux through r = 1, so the steady p is Ȳ everywhere (no sink) and u = 0 (no gradient)."""
    s = AxisymBackend(2).solve(scene(gamma=0.0, Y=0.7), n=1)
    assert s.outflow() == 0.0 and s.total_outflow() == 0.0
    f = s.fields(probe(s))
    np.testing.assert_allclose(f["p"], 0.7, rtol=1e-10)
    assert np.max(np.abs(s.eval(probe(s))["u"])) <= 1e-10
    assert s.balance()["mismatch"] <= 1e-10


# ---- second round (fresh 200-mutant sample of 2026-12-25) ------------------------------------------
def test_auto_solver_limit_is_inclusive():
    """Kills x_solve_spd__mutmut_21 (``<`` for ``<=``): "auto" keeps SuperLU for a system of exactly
    ``direct_max`` unknowns and goes iterative one unknown above it."""
    import scipy.sparse as sp
    n = 40
    A = sp.diags([-1.0, 2.5, -1.0], [-1, 0, 1], shape=(n, n), format="csr")
    b = np.ones(n)
    assert axisym.solve_spd(A, b, "auto", direct_max=n)[1] == "superlu"
    x, used = axisym.solve_spd(A, b, "auto", direct_max=n - 1)
    assert used == "pyamg-cg" and np.linalg.norm(A @ x - b) <= 1e-11 * np.linalg.norm(b)


def test_per_degree_settings():
    """Kills xǁAxisymBackendǁ__init____mutmut_53 (the outflow's order 5) and _97 (P3 with P2's settings):
    P2 states the theoretical orders of its values (k + 1 = 3) and outflow (2k = 4) for Richardson, the
    other degrees none; P3/P4 certify from n = 2 up to level 4, P1/P2 from n = 4 up to level 5."""
    assert AxisymBackend(2).quantity_orders == {"p": 3.0, "u": 3.0, "f": 3.0, "outflow": 4.0}
    for k in (1, 3, 4):
        assert AxisymBackend(k).quantity_orders == {}
    for k, (n0, top) in ((1, (4, 5)), (2, (4, 5)), (3, (2, 4)), (4, (2, 4))):
        be = AxisymBackend(k)
        assert (be.tol_n, be.max_level) == (n0, top), k


def test_tol_driver_records_its_times(monkeypatch):
    """Kills xǁAxisymBackendǁ_solve_tol__mutmut_144 (solve_time None): the certified answer carries the
    setup time of every level it solved and the rest of the driver's wall time as its solve time."""
    be, fake = AxisymBackend(2), _FakeCertify(1, (0, 1))
    _driver(monkeypatch, be, fake)
    import time
    t0 = time.perf_counter()
    sol = be._solve_tol(scene(), tol=1.0)
    wall = time.perf_counter() - t0
    assert sol is fake.sols[-1] and sol.setup_time > fake.sols[0].setup_time > 0.0     # every level's setup
    assert isinstance(sol.solve_time, float) and 0.0 <= sol.solve_time <= wall
    assert sol.setup_time + sol.solve_time <= wall


def test_a_copy_of_an_answer_says_its_linear_solves_were_verified(sol):
    """Kills xǁAxisymSolutionǁ__init____mutmut_1 and _2 (the default message spelled otherwise): an answer
    built from verified vectors without a message (as the kit's plug-ins and the unrecovered copies are)
    says the linear solves were verified by residual."""
    assert copy_unrecovered(sol).message == "linear solves verified by residual"


def test_the_prefetched_recovery_is_the_one_used():
    """Kills xǁMeridianSystemǁpatch_recovery__mutmut_5 (the background job never collected): the recovery
    started in a background thread is the one the answer uses (built once), and equals one built anew."""
    sc = scene()
    m = axisym.mesh_for(sc, 2, 1)
    sy = axisym.MeridianSystem(sc, m, 2, True)
    sy.prefetch_recovery()
    job = sy._recovery_job
    R = sy.patch_recovery()
    assert R is job.result() and "_recovery_job" not in sy.__dict__
    fresh = axisym.MeridianSystem(sc, m, 2, True).patch_recovery()
    v = np.sin(3 * sy.bp.doflocs[0]) * np.cos(2 * sy.bp.doflocs[1])
    np.testing.assert_array_equal(R.nodal(v, +1), fresh.nodal(v, +1))


def test_balance_mismatch_is_relative_to_the_largest_possible_inflow(sol):
    """Kills xǁAxisymSolutionǁbalance__mutmut_41 and _44 (the scale's product turned into quotients): the
    mismatch is |inflow − outflow| over (1/4π)∫ Lp Ȳ dV + |inflow| (small strain, J = 1), which for the
    unit ball with one lesion of radius a is (Ȳ/3)(Lp_t (1 − a³) + Lp_l a³) + |inflow|; checked on a
    perturbed state, where the two sides differ."""
    s = sol
    wrong = AxisymSolution(s.scene, s.backend, s.system, s.xu, s.xp + 0.05, resolution=s.resolution,
                           setup_time=0.0, solve_time=0.0, backward_error=s.backward_error, diagnostics=s.diagnostics)
    b = wrong.balance()
    sc = s.scene
    a = sc.lesions[0].radius
    scale = sc.Y / 3.0 * (sc.Lp_tissue * (1 - a ** 3) + sc.lesions[0].Lp * a ** 3) + abs(b["inflow"])
    assert abs(b["inflow"] - b["outflow"]) > 1e-3 * scale
    assert b["mismatch"] == pytest.approx(abs(b["inflow"] - b["outflow"]) / scale, rel=1e-4)
    assert s.balance()["mismatch"] <= 1e-12                      # the answer itself balances


def test_boundary_flux_is_evaluated_at_the_facet_quadrature_points(monkeypatch):
    """Kills xǁAxisymSolutionǁ_boundary_flux__mutmut_12 (the points located in the P2 geometry of a P3
    mesh): the recovered flux through r = 1 is evaluated exactly at the outer facets' quadrature points."""
    s = AxisymBackend(3).solve(scene(), n=1, level=0)
    seen = []
    real = s._at

    def spy(elem, ref):
        e = real(elem, ref)
        seen.append((e["rho"], e["z"]))
        return e
    monkeypatch.setattr(s, "_at", spy)
    s._boundary_flux()
    rho, z = seen[-1]
    sy = s.system
    np.testing.assert_allclose(rho, sy.rho_f.ravel(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(z, sy.z_f.ravel(), rtol=0, atol=1e-12)


def test_near_axis_hoop_in_curved_elements(sol):
    """Kills xǁAxisymSolutionǁ_half_rho_derivative__mutmut_56 (the map's Jacobian at (η, η)): in the curved
    elements at the poles of the outer and the lesion circles, the unrecovered hoop strain below ρ = CENTRE
    is ∂ρu_ρ at (ρ/2, z) in the same element."""
    s = copy_unrecovered(sol)
    lz = s.scene.lesions[0].centre[2]
    a = s.scene.lesions[0].radius
    z = np.array([0.985, -0.985, lz + a + 0.01, lz + a - 0.01, lz - a + 0.01, lz - a - 0.01])
    rho = np.full(z.size, 0.3 * axisym.physics.CENTRE)
    elem, _ = s._locate(rho, z)
    affine = s.mesh._cache[("tree", True)][2]
    assert not np.all(affine[elem])                                # some of these elements are curved
    e, half = s.eval_rz(rho, z), s.eval_rz(rho / 2, z)
    np.testing.assert_allclose(e["hoop"], half["du_rho_drho"], rtol=1e-9, atol=1e-14)


def test_a_moved_copy_of_a_refined_mesh_keeps_its_multigrid_levels(sol):
    """Kills xǁMeridianSystemǁprolongations__mutmut_142 (the scene not handed to _parents): a mesh with the
    same triangles as the scene's level-1 mesh but no refinement record (the deformed mesh) still finds its
    coarser level, so its hierarchy has the same prolongations (P2 → P1, level 1 → 0)."""
    sy = sol.system
    moved = axisym.MeridianSystem(sol.scene, sol.deformed_mesh(), 2, True)
    assert "parent" not in moved.mesh._cache
    P, Q = sy.prolongations(sy.Ip, 1), moved.prolongations(moved.Ip, 1)
    assert len(P) == len(Q) == 2
    assert [p.shape for p in P] == [q.shape for q in Q]


def test_amg_near_nullspace_is_each_components_constant(monkeypatch):
    """Kills xǁMeridianSystemǁsolve_small__mutmut_55 (comp != 0 for == 0): the smoothed-aggregation solver
    of the u block is given the constants of u_ρ and of u_z as its near-nullspace, one column each."""
    sc = scene()
    sy = axisym.MeridianSystem(sc, axisym.mesh_for(sc, 1, 0), 2, True)
    seen = []
    real = axisym.solve_spd

    def spy(A, b, solver="auto", near_null=None, **kw):
        seen.append(near_null)
        return real(A, b, solver, near_null, **kw)
    monkeypatch.setattr(axisym, "solve_spd", spy)
    sy.solve_small("amg")
    B = seen[-1]
    comp = sy.Iu % 2
    np.testing.assert_array_equal(B, np.stack([comp == 0, comp == 1], axis=1).astype(float))


def test_finite_strain_jacobian_does_not_depend_on_the_chunking(monkeypatch):
    """Kills xǁMeridianSystemǁjacobian__mutmut_111 (the up tangent taken over every element instead of the
    chunk's): assembled over chunks of 16 elements, the finite-strain Jacobian equals the one-chunk one."""
    from edema_verify.backends import assembly
    sc = scene("finite", Y=2.0)
    s = AxisymBackend(2).solve(sc, n=1, level=0)
    sy = s.system
    one = sy.jacobian(s.xu, s.xp)
    assert sy.mesh.nel > 16
    real = assembly._chunks
    monkeypatch.setattr(assembly, "_chunks", lambda nel, size=16: real(nel, 16))
    many = sy.jacobian(s.xu, s.xp)
    for k in one:
        d = (one[k] - many[k]).tocoo()
        assert (np.max(np.abs(d.data)) if d.nnz else 0.0) <= 1e-13 * np.max(np.abs(one[k].data)), k


def test_continuation_builds_the_system_of_each_loaded_scene():
    """Kills xǁMeridianSystemǁsolve_finite__mutmut_35 (the full-load system handed to every continuation
    step): Ȳ = 8 needs load continuation, and each step's system is built for its own, smaller load."""
    sc = LesionScene.off_centre(a=0.2, d=0.3, Lp_lesion=1000.0, Lp_tissue=0.1, gamma=100.0, Y=8.0,
                                kinematics="finite")
    mesh = axisym.mesh_for(sc, 3, 0)
    sy = axisym.MeridianSystem(sc, mesh, 2, True)
    built = []

    def make(s):
        built.append(s.Y)
        return axisym.MeridianSystem(s, mesh, 2, True)
    xu, xp, info = sy.solve_finite(make)
    assert info["continuation"] and info["continuation"][-1] == 1.0
    assert all(0.0 < y <= 8.0 for y in built) and any(y < 8.0 for y in built)
    assert sy.admissible(xu, xp)


def test_a_failed_solve_leaves_no_recovery_thread(monkeypatch):
    """A solve that raises waits for the gradient recovery it started in the background and drops it:
    no thread is left working for an answer that does not exist."""
    import threading
    monkeypatch.setattr(axisym, "PREFETCH_MIN", 0)
    started = []
    real = axisym.MeridianSystem.prefetch_recovery

    def spy(self):
        real(self)
        started.append(self._recovery_job)
    monkeypatch.setattr(axisym.MeridianSystem, "prefetch_recovery", spy)

    def fail(self, solver="auto"):
        raise ConvergenceError("axisym: a solve that fails (test)")
    monkeypatch.setattr(axisym.MeridianSystem, "solve_small", fail)
    with pytest.raises(ConvergenceError, match="a solve that fails"):
        AxisymBackend(2).solve(scene(), n=2, level=1)
    assert len(started) == 1 and not started[0]._thread.is_alive()
    assert not [t for t in threading.enumerate() if t is started[0]._thread]


def test_tol_driver_states_the_grid_dimension_and_the_asymptotic_order(monkeypatch):
    """Kills xǁAxisymBackendǁ__init____mutmut_39 (no asymptotic order for P3/P4): the --tol driver hands
    certify_steady the meridian's dimension (2: the work of doubling against a pair) and, for P3/P4, the
    theoretical gradient order k for the asymptotic test; P1/P2 test at their certify_order."""
    for degree, want in ((2, None), (4, 4.0)):
        be, fake = AxisymBackend(degree), _FakeCertify(2, (0, 1))
        _driver(monkeypatch, be, fake)
        be._solve_tol(scene(), tol=1.0)
        assert fake.kw["dim"] == 2 and fake.kw["asymptotic_order"] == want, (degree, fake.kw)


def test_fixed_resolution_solve_is_the_base_mesh():
    """Kills xǁAxisymBackendǁ_solve__mutmut_1 (default level 1): solve(n=...) without a level is level 0."""
    s = AxisymBackend(2).solve(scene(), n=2)
    assert s.resolution["level"] == 0 and s.resolution["n"] == 2


def test_small_operators_and_the_small_solve_name_what_fails(monkeypatch):
    """Kills xǁMeridianSystemǁsmall_operators__mutmut_6 and solve_small__mutmut_98 (messages dropped): the
    small-strain operators refuse a finite-strain system by name, and a linear step that fails its
    verification names its block and solver."""
    fin = scene(kinematics="finite")
    with pytest.raises(Unsupported, match="small-strain systems"):
        axisym.MeridianSystem(fin, axisym.mesh_for(fin, 2, 0), 2, True).small_operators()
    sc = scene()
    monkeypatch.setattr(axisym, "FTOL", -1.0)
    with pytest.raises(ConvergenceError, match=r"axisym: the p solve \(superlu\) is not verified"):
        axisym.MeridianSystem(sc, axisym.mesh_for(sc, 2, 0), 2, True).solve_small()


def test_cartesian_gradient_is_du_i_dx_j_against_the_exact_reference():
    """Kills xǁAxisymSolutionǁ_cartesian__mutmut_30 (the meridian gradient stacked along the wrong axis:
    ∇u transposed): off-centre, eval's Cartesian ∇u[:, i, j] = ∂u_i/∂x_j agrees with the exact reference
    to 1e-2 of its scale (measured 1.1e-3 at P2, n = 4, level 1) at points off the meridian plane, where
    the exact gradient's antisymmetric part is 28 % of that scale, so a transposed one misses by that."""
    from edema_verify.exact_offcentre import ExactOffCentre
    sc = LesionScene.off_centre(0.25, 0.3, 10.0, 0.1, kinematics="small", gamma=1.0)
    ex = ExactOffCentre.from_scene(sc)
    s = AxisymBackend(2).solve(sc, n=4, level=1)
    X = np.random.default_rng(1).uniform(-0.6, 0.6, size=(40, 3))
    X = X[np.linalg.norm(X, axis=1) < 0.9]
    G, E = s.eval(X)["grad_u"], ex.eval_cartesian(X)["grad_u"]
    scale = np.abs(E).max()
    assert np.abs(E - np.swapaxes(E, 1, 2)).max() > 0.2 * scale
    assert np.abs(G - E).max() <= 1e-2 * scale
