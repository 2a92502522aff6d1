"""The axisymmetric lesion backend: meshes, weak forms, agreement with the radial suite at d = 0,
properties, and (marker ``convergence``) observed orders on manufactured and exact solutions."""
import math

import numpy as np
import pytest

from edema_verify.errors import ConvergenceError, Unsupported, ValidationError
from edema_verify.lesions import Lesion, LesionScene
from edema_verify.norms import fit_order
from edema_verify.quantities import AT_KEYS, steady_quantities, probe

pytest.importorskip("gmsh")
pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")

from edema_verify import meshing  # noqa: E402
from edema_verify.backends import axisym  # noqa: E402
from edema_verify.backends.axisym import AxisymBackend  # noqa: E402

P2, P1 = AxisymBackend(2), AxisymBackend(1)


def scene(a=0.2, d=0.0, L1=10.0, L2=0.1, **kw):
    kw.setdefault("kinematics", "small")
    return LesionScene.off_centre(a=a, d=d, Lp_lesion=L1, Lp_tissue=L2, **kw)


def rays(thetas=(0.0, 0.7, math.pi / 2, 2.2, math.pi), n=101):
    R = np.linspace(0.0, 1.0, n)
    return R, [np.stack([R * np.sin(t), 0 * R, R * np.cos(t)], -1) for t in thetas]


# ---- meshes -----------------------------------------------------------------------------
@pytest.mark.parametrize("les, sym", [(((0.3, 0.25),), False), (((0.0, 0.2),), True), (((0.1, 0.3),), False),
                                      ((), False), (((0.5, 0.2), (-0.4, 0.3)), False)])
def test_meshes_are_checked_nested_and_on_their_curves(les, sym):
    m0 = meshing.meridian_mesh(les, 4, 0, sym)
    m1 = meshing.meridian_mesh(les, 4, 1, sym)
    m2 = meshing.meridian_mesh(les, 4, 2, sym)
    for m in (m0, m1, m2):
        st = m.check()
        assert st["curve_offset"] <= 1e-12 and st["min_angle_deg"] > 20
    nv = m1.p.shape[1]
    assert np.array_equal(m2.p[:, :nv], m1.p)                 # nested: old vertices kept
    assert np.array_equal(m2.region[:m1.nel], m1.region)      # children inherit the region
    exact = np.array([math.pi / 2 - sum(math.pi * a * a / 2 for _, a in les)] + [math.pi * a * a / 2 for _, a in les])
    e1, e2 = (np.max(np.abs(m.areas() - exact)) for m in (m1, m2))
    assert e2 < e1 / 10 or e2 < 1e-12                         # quadratic geometry: area error O(h⁴)
    if sym:
        P = m0.p
        mirror = {tuple(np.round(x, 12)) for x in (P * np.array([[1.0], [-1.0]])).T}
        assert mirror == {tuple(np.round(x, 12)) for x in P.T}


def test_mesh_check_rejects_inverted_and_untagged_elements():
    m = meshing.meridian_mesh(((0.3, 0.25),), 4, 0, False)
    p = m.p.copy()
    e = int(np.flatnonzero(m.region == 0)[0])
    i, j, k = m.t[:, e]
    if m.p[0, i] > 0:                                       # move a vertex through the opposite edge
        p[:, i] = p[:, j] + p[:, k] - p[:, i]
        with pytest.raises(meshing.MeshError, match="inverted|degenerate|off their curve"):
            meshing.MeridianMesh(p=p, t=m.t, mid=m.mid, region=m.region, facet_curve=m.facet_curve,
                                 curves=m.curves, region_names=m.region_names).check()
    region = m.region.copy()
    region[3] = 7
    with pytest.raises(meshing.MeshError, match="untagged"):
        meshing.MeridianMesh(p=m.p, t=m.t, mid=m.mid, region=region, facet_curve=m.facet_curve, curves=m.curves,
                             region_names=m.region_names).check()


def test_missing_gmsh_names_the_extra(monkeypatch):
    import builtins
    real = builtins.__import__

    def fake(name, *a, **k):
        if name == "gmsh":
            raise ImportError("no gmsh")
        return real(name, *a, **k)
    monkeypatch.setattr(builtins, "__import__", fake)
    with pytest.raises(Unsupported, match=r"pip install edema-verify\[mesh\]"):
        meshing.coarse_mesh(((0.3, 0.2),), 3)


def test_point_location_on_curved_elements():
    m = meshing.meridian_mesh(((0.3, 0.25),), 4, 1, False)
    rng = np.random.default_rng(0)
    e = rng.integers(0, m.nel, 500)
    r = rng.dirichlet([1, 1, 1], 500).T[1:]
    N, _ = meshing.p2_shape(r[0], r[1])
    P = np.einsum("dke,ke->de", m.nodes()[:, :, e], N)
    e2, r2 = meshing.locate(m, P)
    N2, _ = meshing.p2_shape(r2[0], r2[1])
    np.testing.assert_allclose(np.einsum("dke,ke->de", m.nodes()[:, :, e2], N2), P, atol=1e-13)


@pytest.mark.parametrize("d", [0.0, 0.3])
def test_recovery_reproduces_piecewise_polynomials(d):
    """The patch fits reproduce polynomials of degree k + 1 (P2: cubics) at every node, and across the
    lesion circle ψ = 0 the piecewise ones P + χψ²m the interface patches are built for (m linear),
    with the parity imposed on the axis."""
    from edema_verify.backends.recovery import PatchRecovery
    sc = scene(a=0.2, d=d)
    sy = axisym.MeridianSystem(sc, axisym.mesh_for(sc, 4, 1), 2, True)
    R = PatchRecovery(sy.mesh, sy.bp, 2)
    rho, z = sy.bp.doflocs
    X = sy.bp.doflocs[:, R.node_dof]
    g = R.nodal(z ** 3 + rho ** 2 * z - 0.5 * z ** 2, +1)
    np.testing.assert_allclose(g, np.stack([2 * X[0] * X[1], 3 * X[1] ** 2 + X[0] ** 2 - X[1]]), atol=1e-12)
    g = R.nodal(rho * (1 + z) ** 2, -1)
    exact = np.stack([(1 + X[1]) ** 2, 2 * X[0] * (1 + X[1])])
    exact[1, X[0] == 0] = 0.0
    np.testing.assert_allclose(g, exact, atol=1e-12)
    psi = lambda r, zz: r ** 2 + (zz - d) ** 2 - 0.04
    f = z ** 3 + (psi(rho, z) < 0) * psi(rho, z) ** 2 * (1 + z)
    g = R.nodal(f, +1)
    on = np.abs(psi(X[0], X[1])) < 1e-12                              # the circle's nodes: both sides
    assert on.sum() > 20
    np.testing.assert_allclose(g[:, on], np.stack([0 * X[0], 3 * X[1] ** 2])[:, on], atol=1e-12)


# ---- the weak forms ---------------------------------------------------------------------
@pytest.mark.parametrize("kin", ["small", "finite"])
def test_forms_reduce_to_the_radial_convention(kin):
    """In spherical symmetry forms.py (meridian frame, cylindrical divergences) gives scene.py's
    radial forcing: q(R), b(R) e_r and the outer pressure of the Robin condition."""
    import sympy as sp
    from edema_verify.manufactured import axisym as mx, symbolic
    g = lambda r2: sp.Rational(3, 20) - r2 / 4 + r2 ** 2 / 20
    r2 = mx.RHO ** 2 + mx.Z ** 2
    pr = lambda r2: sp.Rational(1, 2) - r2 / 10 + r2 ** 2 / 20
    q3, br, bz = mx.forcing_expressions(mx.RHO * g(r2), mx.Z * g(r2), pr(r2), kin, 0.5, 0.25, 1.0)
    R = symbolic.R
    q1, b1, _ = symbolic.forcing_expressions(R * g(R ** 2), pr(R ** 2), kin, 0.5, 0.25, 1.0)
    f3 = sp.lambdify((mx.RHO, mx.Z, mx.LP), (q3, br, bz))
    f1 = sp.lambdify((R, symbolic.LP), (q1, b1))
    for rho, z in ((0.3, 0.4), (0.7, -0.2), (0.1, 0.9)):
        r = math.hypot(rho, z)
        a, b, c = f3(rho, z, 3.0)
        qq, bb = f1(r, 3.0)
        assert a == pytest.approx(qq, rel=1e-12)
        assert (b, c) == pytest.approx((bb * rho / r, bb * z / r), rel=1e-12, abs=1e-14)
    u1, p1 = symbolic.boundary_data(R * g(R ** 2), pr(R ** 2), kin, 2.0)
    po = sp.lambdify((mx.RHO, mx.Z), mx.boundary_pressure(mx.RHO * g(r2), mx.Z * g(r2), pr(r2), kin, 2.0))
    for t in (0.2, 1.0, 2.5):
        assert po(math.sin(t), math.cos(t)) == pytest.approx(p1, rel=1e-12)


@pytest.mark.parametrize("kin", ["small", "finite"])
def test_assembled_jacobian_is_the_residual_derivative(kin):
    """Taylor test of every block (Robin included) at a state with J well away from 1: the
    finite-strain Newton of the next issue runs on exactly these pieces."""
    sc = scene(a=0.25, d=0.3, gamma=2.0, kinematics=kin, Y=3.0)
    sy = axisym.MeridianSystem(sc, axisym.mesh_for(sc, 3, 0), 2, True)
    X = sy.bp.doflocs
    rng = np.random.default_rng(5)
    xu = np.zeros(2 * sy.nd)
    xu[0::2] = 0.2 * X[0] * (1 - X[0] ** 2 - X[1] ** 2) * (1 + 0.5 * np.sin(3 * X[1]))
    xu[1::2] = 0.1 * np.cos(2 * X[0]) * X[1]
    xp = 1.0 + 0.5 * np.cos(3 * X[1]) * (1 - X[0] ** 2)
    du, dp = rng.normal(size=xu.size), rng.normal(size=xp.size)
    K = sy.jacobian(xu, xp)
    Ru, Rp = sy.residual(xu, xp)
    lin = np.concatenate([K["uu"] @ du + K["up"] @ dp, K["pu"] @ du + K["pp"] @ dp])
    errs = []
    for eps in (1e-3, 5e-4, 2.5e-4):
        Ru2, Rp2 = sy.residual(xu + eps * du, xp + eps * dp)
        errs.append(np.linalg.norm(np.concatenate([Ru2 - Ru, Rp2 - Rp]) - eps * lin))
    if kin == "small":
        assert max(errs) < 1e-9 * np.linalg.norm(lin)
    else:
        assert np.all(np.log2(np.array(errs[:-1]) / np.array(errs[1:])) > 1.9), errs


@pytest.mark.parametrize("kin", ["small", "finite"])
@pytest.mark.parametrize("degree, G", [(2, 2.0), (2, math.inf), (4, 1.0)])
def test_coupled_jacobian_is_the_blockwise_one(kin, degree, G):
    """MeridianSystem.coupled_jacobian (one interleaved matrix from the scalar maps and the pointwise
    tangent, what the finite-strain Newton factorises) equals :meth:`jacobian`'s four blocks, which
    the Taylor test above checks against the residual, Robin blocks included."""
    sc = scene(a=0.25, d=0.3, gamma=G, kinematics=kin, Y=3.0)
    sy = axisym.MeridianSystem(sc, axisym.mesh_for(sc, 3, 0), degree, True)
    X = sy.bp.doflocs
    xu = np.zeros(2 * sy.nd)
    xu[0::2] = 0.2 * X[0] * (1 - X[0] ** 2 - X[1] ** 2) * (1 + 0.5 * np.sin(3 * X[1]))
    xu[1::2] = 0.1 * np.cos(2 * X[0]) * X[1]
    xp = 1.0 + 0.5 * np.cos(3 * X[1]) * (1 - X[0] ** 2)
    K, C = sy.jacobian(xu, xp), sy.coupled_jacobian(xu, xp)
    i = np.arange(2 * sy.nd)
    iu, ip = 3 * (i // 2) + i % 2, 3 * np.arange(sy.nd) + 2
    for b, (r, c) in {"uu": (iu, iu), "up": (iu, ip), "pu": (ip, iu), "pp": (ip, ip)}.items():
        assert abs(C[r][:, c] - K[b]).max() <= 1e-13 * abs(K[b]).max(), b


def test_scaled_grids_refine_the_whole_mesh_by_one_factor():
    """--tol's grids n > tol_n (``base_n``) are base_n/n times grid base_n's size field, at the lesion
    circle too, so a grid certify predicts is finer where the error sits; a plain n only refines the
    ball away from the lesion (its level-0 cells at the circle stay a/lesion_cells)."""
    sc = scene(a=0.2, d=0.3)

    def sizes(m):
        c = m.p[:, m.t].mean(axis=1)
        L = np.max([np.hypot(*(m.p[:, m.t[i]] - m.p[:, m.t[(i + 1) % 3]])) for i in range(3)], axis=0)
        dist = np.abs(np.hypot(c[0], c[1] - 0.3) - 0.2)
        return L[dist < 0.05].max(), L[dist > 0.4].max()
    near2, far2 = sizes(axisym.mesh_for(sc, 2, 0, 4))
    near8, far8 = sizes(axisym.mesh_for(sc, 8, 0, 4, base_n=2))
    plain8 = sizes(axisym.mesh_for(sc, 8, 0, 4))
    assert 0.2 <= near8 / near2 <= 0.4 and 0.2 <= far8 / far2 <= 0.4, (near8 / near2, far8 / far2)
    assert plain8[0] == pytest.approx(near2, rel=0.05) and plain8[1] <= 0.4 * far2


@pytest.mark.parametrize("which", ["off-centre", "axisym-robin", "axisym-dirichlet"])
def test_direct_small_strain_systems_are_the_forms_jacobian(which):
    """MeridianSystem.small_operators (element matrices from Gram blocks, assembled once) equal the
    pointwise-tangent Jacobian blocks of the forms and reproduce their residual, forcing (q, b, p_outer,
    u_outer) and Robin / Dirichlet pressure included."""
    if which == "off-centre":
        sc = scene(a=0.25, d=0.3, gamma=2.0)
    else:
        from edema_verify.manufactured import axisym as mx
        sc = mx.case(which).scene
    sy = axisym.MeridianSystem(sc, axisym.mesh_for(sc, 3, 1), 2, True)
    o = sy.small_operators()
    rng = np.random.default_rng(3)
    xu, xp = rng.normal(size=2 * sy.nd), rng.normal(size=sy.nd)
    K = sy.jacobian(xu, xp, blocks=("uu", "up", "pp"))
    for a, b in (("uu", "Kuu"), ("up", "Kup"), ("pp", "Kpp")):
        assert abs(K[a] - o[b]).max() <= 1e-13 * abs(K[a]).max(), a
    for R, S in zip(sy.residual(xu, xp), sy.small_residual(xu, xp)):
        assert np.max(np.abs(R - S)) <= 1e-13 * np.max(np.abs(R))


@pytest.mark.parametrize("degree, G", [(2, 1.0), (2, math.inf), (1, 1.0)])
def test_multigrid_cg_agrees_with_superlu(degree, G):
    """The geometric-multigrid CG (P_k → P1 → nested coarser levels) gives SuperLU's answer to the
    solver tolerance, in a bounded number of iterations, both blocks verified."""
    sc = scene(a=0.25, d=0.35, gamma=G)
    sy = axisym.MeridianSystem(sc, axisym.mesh_for(sc, 4, 2), degree, degree == 2)
    assert len(sy.prolongations(sy.Ip, 1)) == 2 + (degree > 1)
    a = sy.solve_small("mg")
    b = sy.solve_small("direct")
    assert a[2]["solver_p"] == a[2]["solver_u"] == "mg-cg" and b[2]["solver_u"] == "superlu"
    for x, y in zip(a[:2], b[:2]):
        assert np.max(np.abs(x - y)) <= 1e-10 * np.max(np.abs(y))


# ---- agreement with the radial suite at d = 0 ----------------------------------------------
RADIAL = {"max_compressive_stress_r": "compressive_stress_r", "max_compressive_stress_t": "compressive_stress_t",
          "max_stretch_r": "stretch_r", "max_stretch_t": "stretch_t"}


@pytest.mark.parametrize("G", [1.0, pytest.param(math.inf, marks=pytest.mark.slow)])   # Γ̄ = ∞: 55 s
def test_d0_agrees_with_spectral_within_the_estimate(G):
    from edema_verify.api import solve
    sc = scene(gamma=G)
    ref = solve(sc.radial(), "spectral", tol=1e-10)
    s = P2.solve(sc, tol=5e-3)
    est = s.error_estimate
    assert est["relative"] <= 5e-3 and est["method"].startswith("richardson")
    for k in list(AT_KEYS) + list(axisym.AxisymSolution.PERIPHERY) + ["outflow"]:
        assert 0 <= est[k] <= 5e-3, k
    R, Xs = rays()
    g = ref.fields(R)
    for X in Xs:
        f = s.fields(X)
        for k in AT_KEYS:
            scale = max(np.max(np.abs(g[k])), 1e-4 * np.max(np.abs(g["p"])))
            err = np.max(np.abs(f[k] - g[k])) / scale
            assert err <= est[k] + ref.error_estimate[k], (k, err, est[k])
    per, rp = s.periphery(), ref.periphery()
    for k, fld in RADIAL.items():
        err = abs(per[k] - rp[k]) / max(np.max(np.abs(g[fld])), 1e-4)
        assert err <= est[k] + ref.error_estimate[k], (k, err, est[k])
    for k, a, b in (("max_stretch", "stretch_r", "stretch_t"),
                    ("max_compressive_stress", "compressive_stress_r", "compressive_stress_t")):
        err = abs(per[k] - max(rp["max_" + a], rp["max_" + b])) / max(np.max(np.abs(g[a])), np.max(np.abs(g[b])))
        assert err <= est[k] + ref.error_estimate["max_" + a] + ref.error_estimate["max_" + b], (k, err, est[k])
    assert abs(s.outflow() - ref.outflow()) / abs(ref.outflow()) <= est["outflow"] + ref.error_estimate["outflow"]


def test_p1_agrees_with_the_exact_radial_solution_at_d0():
    from edema_verify.exact import ExactSmallStrain
    sc = scene(gamma=1.0)
    ex = ExactSmallStrain(sc.radial())
    R, Xs = rays(n=41)
    e = ex.eval(R)
    errs = []
    for lev in (1, 2):
        s = P1.solve(sc, n=6, level=lev)
        errs.append(max(np.max(np.abs(s.fields(X)["p"] - e["p"])) for X in Xs))
    assert errs[1] < errs[0] / 3 and errs[1] < 2e-3


# ---- properties --------------------------------------------------------------------------
def test_mirror_symmetry_about_z0_at_d0():
    s = P2.solve(scene(gamma=0.5, L1=30.0), n=6, level=1)
    rng = np.random.default_rng(1)
    r = np.sqrt(rng.uniform(0, 1, 300))
    t = rng.uniform(0, math.pi / 2, 300)
    rho, z = r * np.sin(t), r * np.cos(t)
    a, b = s.eval_rz(rho, z), s.eval_rz(rho, -z)
    scale = {k: np.max(np.abs(a[k])) for k in a}
    for k, sign in (("p", 1), ("u_rho", 1), ("u_z", -1), ("dp_drho", 1), ("du_rho_drho", 1), ("du_z_dz", 1)):
        assert np.max(np.abs(a[k] - sign * b[k])) <= 1e-10 * scale[k], k


def test_p_between_zero_and_Y():
    """p ≤ Ȳ (and ≥ 0) everywhere, up to the certified error (P2 has no discrete maximum principle)."""
    s = P2.solve(scene(a=0.3, d=0.4, L1=30.0, L2=1.0, gamma=0.01, Y=1.0), tol=2e-2)
    p = s.fields(probe(s))["p"]
    tol = s.error_estimate["p"] * np.max(np.abs(p))
    assert np.max(p) <= 1.0 + tol and np.min(p) >= -tol
    assert np.max(p) > 0.9                                  # a leaky lesion at Γ̄ = 0.01: p near Ȳ


@pytest.mark.parametrize("G", [0.3, 1.0])
def test_global_balance_from_the_values(G):
    """Γ̄ ≤ 1: the outflow is Γ̄∮(p − p_outer): inflow and outflow are the two sides of the discrete balance."""
    assert P2.solve(scene(a=0.25, d=0.35, gamma=G), n=6).balance()["mismatch"] <= 1e-12


@pytest.mark.parametrize("G", [10.0, math.inf])
def test_outflow_is_the_balance_and_the_recovered_flux_converges_to_it(G):
    """Γ̄ = 10: Γ̄∮(p − p_outer); Γ̄ = ∞: the reaction flux at the Dirichlet dofs: both equal the inflow
    ∫ Lp (Y − p) to rounding (the discrete balance); the flux of the recovered gradients converges to
    it at ~3 (measured 2.9–3.0 at d = 0)."""
    sc = scene(a=0.25, d=0.35, gamma=G)
    gaps = []
    for lev in (1, 2):
        s = P2.solve(sc, n=4, level=lev)
        assert s.balance()["mismatch"] <= 1e-12
        gaps.append(abs(s.gradient_outflow() - s.outflow()) / abs(s.outflow()))
    assert s.total_outflow() == pytest.approx(4 * math.pi * s.outflow())
    assert gaps[1] < gaps[0] / 6.0 and gaps[1] < 1e-3, gaps


def test_large_gamma_gives_p_zero_on_the_boundary():
    sc = scene(a=0.25, d=0.35, gamma=1e8)
    s, d = P2.solve(sc, n=6), P2.solve(sc.replace(gamma=math.inf), n=6)
    t = np.linspace(0, math.pi, 50)
    pb = s.eval_rz(np.sin(t), np.cos(t))["p"]
    scale = np.max(np.abs(s.fields(probe(s))["p"]))
    assert np.max(np.abs(pb)) <= 1e-6 * scale
    X = probe(s)
    assert np.max(np.abs(s.fields(X)["p"] - d.fields(X)["p"])) <= 1e-6 * scale


def test_periphery_maxima_are_attained_in_the_tissue():
    sc = scene(a=0.25, d=0.35, gamma=1.0)
    s = P2.solve(sc, n=6, level=1)
    per, loc = s.periphery(), s.periphery_locations()
    assert set(per) == set(axisym.AxisymSolution.PERIPHERY)
    L = sc.lesions[0]
    X = probe(s)
    tissue = (L.level(X) >= 1.0) & (np.linalg.norm(X, axis=1) <= 1.0)
    F = s.fields(X[tissue])
    for k, fld in axisym.AxisymSolution.PERIPHERY.items():
        x = loc[k]
        # a maximum on the interface lies on its isoparametric (P2) image, within O(h³) of the circle
        assert L.level(x) >= 1.0 - 1e-5 and np.linalg.norm(x) <= 1.0 + 1e-9, k
        assert per[k] >= np.max(F[fld]) - 1e-12, k                   # no sampled tissue point is higher
        # at the maximiser the value of the element that holds it (located from either side: the
        # recovered gradients are continuous within a region) is at most the maximum
        assert s.fields(x[None])[fld][0] <= per[k] + 1e-12, k


# ---- contract ----------------------------------------------------------------------------
def test_refuses_what_it_does_not_serve():
    from edema_verify.scene import Scene
    with pytest.raises(Unsupported, match="radial|serves"):
        P2.solve(Scene(kinematics="small"), n=4)
    with pytest.raises(Unsupported, match="dynamic"):
        P2.solve(scene(regime="dynamic", t_end=1.0), n=4)
    with pytest.raises(Unsupported, match="3d"):
        P2.solve(LesionScene(kinematics="small", lesions=(Lesion(centre=(0.3, 0, 0), radius=0.2, Lp=5.0),)), n=4)
    with pytest.raises(Unsupported, match="spheroids"):
        P2.solve(LesionScene(kinematics="small", lesions=(Lesion(centre=(0, 0, 0.2), radii=(0.1, 0.1, 0.3), Lp=5.0),)),
                 n=4)
    with pytest.raises(ValidationError, match="solver must be"):
        P2.solve(scene(), n=4, solver="magic")
    with pytest.raises(ValidationError, match="does not take option"):
        P2.solve(scene(), n=4, nope=1)
    with pytest.raises(ValidationError, match="curved"):
        P1.solve(scene(), n=4, curved=True)
    with pytest.raises(ValidationError, match="half-disc"):
        P2.solve(scene(), n=4).eval_rz(-0.1, 0.0)


def test_unverified_linear_solve_raises(monkeypatch):
    real = axisym.solve_spd
    monkeypatch.setattr(axisym, "solve_spd", lambda A, b, *a, **k: (real(A, b, *a, **k)[0] * (1 + 1e-6), "broken"))
    with pytest.raises(ConvergenceError, match="not verified"):
        P2.solve(scene(), n=4)


def test_amg_and_direct_agree():
    sc = scene(a=0.25, d=0.35, gamma=2.0)
    a, b = P2.solve(sc, n=6, solver="amg"), P2.solve(sc, n=6, solver="direct")
    X = probe(b)
    fa, fb = a.eval(X), b.eval(X)
    assert a.diagnostics["solver"] == {"p": "pyamg-cg", "u": "pyamg-cg"}
    for k in ("p", "u"):
        assert np.max(np.abs(fa[k] - fb[k])) <= 1e-10 * np.max(np.abs(fb[k]))


# ---- convergence (marker) -------------------------------------------------------------------
def _orders(make, exact_rz, levels, keys=("p", "u")):
    errs, hs = [], []
    for lev in levels:
        s = make(lev)
        errs.append(s.error_norms(exact_rz))
        hs.append(s.resolution["h"])
    return {k: fit_order(hs, [e[k] for e in errs]) for k in keys}, errs


@pytest.mark.convergence
@pytest.mark.parametrize("be, case, n0", [(P2, "axisym-robin", 2), (P2, "axisym-dirichlet", 2),
                                          (P1, "axisym-robin", 4)])
def test_manufactured_orders(be, case, n0):
    """Fields that depend on ρ and z separately, an off-centre Lp jump the forcing absorbs: L² orders
    P1 2, P2 3 (±0.15) over 4 refinements; element gradients one lower; recovered gradients
    (backends/recovery.py) measured P2 2.94/2.82 (pairwise falling to 2.65: no supercloseness at
    the coarse mesh's vertices), P1 1.84/1.80 (pairwise rising to 1.9)."""
    from edema_verify.manufactured import axisym as mx
    c = mx.case(case)
    k = be.degree
    o, errs = _orders(lambda lev: be.solve(c.scene, n=n0, level=lev), c.exact_rz, range(5),
                      keys=("p", "u", "grad_p", "grad_u", "grad_p_rec", "grad_u_rec"))
    for f in ("p", "u"):
        assert abs(o[f] - (k + 1)) <= 0.15, (f, o[f], errs)
    for f in ("grad_p", "grad_u"):
        assert abs(o[f] - k) <= 0.15, (f, o[f], errs)
    for f in ("grad_p_rec", "grad_u_rec"):
        assert o[f] >= k + (0.6 if k == 2 else 0.7), (f, o[f], errs)


@pytest.mark.slow
def test_manufactured_forcing_checks_against_the_paper():
    from edema_verify.manufactured import axisym as mx
    for kin, pts in (("small", 4), ("finite", 2)):
        q, b, c = mx.forcing_expressions(mx.U_RHO, mx.U_Z, mx.P, kin, 0.5, 0.25, 1.0)
        assert mx.check(mx.U_RHO, mx.U_Z, mx.P, q, b, c, kin, 0.5, 0.25, 1.0, points=pts) < 1e-14
    assert mx.check(mx.U_RHO, mx.U_Z, mx.P, q, 1.001 * b, c, kin, 0.5, 0.25, 1.0, points=1) > 1e-5
    assert mx.check(mx.U_RHO, mx.U_Z, mx.P, 1.001 * q, b, c, kin, 0.5, 0.25, 1.0, points=1) > 1e-5


@pytest.mark.slow          # not `convergence`: keeps `pytest -m convergence` within its 2 minutes
def test_curved_elements_keep_p2_third_order_a_polygonal_interface_does_not():
    """The exact radial solution at d = 0 (p″ jumps at the lesion): isoparametric P2 converges at 3 in L²;
    the same meshes with the lesion circle's edges straight converge at 2."""
    from edema_verify.exact import ExactSmallStrain
    from edema_verify.manufactured.axisym import radial_exact_rz
    sc = scene(a=0.3, L1=10.0, L2=0.1, gamma=math.inf)
    ex = radial_exact_rz(ExactSmallStrain(sc.radial()).eval)

    def make(lev, straight):
        m = axisym.mesh_for(sc, 2, lev)
        sy = axisym.MeridianSystem(sc, m.straightened((2,)) if straight else m, 2, True)
        xu, xp, _ = sy.solve_small()
        return axisym.AxisymSolution(sc, "axisym", sy, xu, xp, resolution={"h": 1 / (2 * 2 ** lev)}, setup_time=0.0,
                                     solve_time=0.0, backward_error=0.0, diagnostics={})
    curved, _ = _orders(lambda lev: make(lev, False), ex, range(5))
    flat, _ = _orders(lambda lev: make(lev, True), ex, range(4))         # the loss shows without the finest
    for f in ("p", "u"):
        assert abs(curved[f] - 3.0) <= 0.15, (f, curved)
        assert abs(flat[f] - 2.0) <= 0.15, (f, flat)


# ---- the exact off-centre reference (edema_verify/exact_offcentre.py, written concurrently) ----------
def _exact_offcentre():
    return pytest.importorskip("edema_verify.exact_offcentre", reason="edema_verify/exact_offcentre.py not there yet")


def _reference_error(ex):
    e = ex.error_estimate
    return float(e.get("relative", max(v for v in e.values() if isinstance(v, float)))) if isinstance(e, dict) \
        else float(e)


OFF = dict(a=0.25, d=0.35, L1=10.0, L2=0.1, gamma=1.0)


@pytest.mark.convergence
@pytest.mark.parametrize("be, n0", [(P2, 2), (P1, 4)])
def test_converges_to_the_exact_offcentre_solution(be, n0):
    mod = _exact_offcentre()
    sc = scene(**OFF)
    ex = mod.ExactOffCentre.from_scene(sc)
    o, errs = _orders(lambda lev: be.solve(sc, n=n0, level=lev), ex.eval, range(5))
    for f in ("p", "u"):
        assert abs(o[f] - (be.degree + 1)) <= 0.15, (f, o[f], errs)


def _exact_periphery(ex, sc, F):
    """Maxima over the tissue of the exact fields F(ρ, z): dense samples of both circles and the
    interior, polished along the circles (bounded Brent) and inside (Nelder–Mead)."""
    from scipy.optimize import minimize, minimize_scalar
    L = sc.lesions[0]
    a, d = L.radius, L.centre[2]
    th = np.linspace(0.0, math.pi, 2001)
    r, t = np.meshgrid(np.linspace(0, 1, 201), np.linspace(0, math.pi, 201))
    rho, z = (r * np.sin(t)).ravel(), (r * np.cos(t)).ravel()
    keep = rho ** 2 + (z - d) ** 2 > a * a
    out = {}
    for k, fld in axisym.AxisymSolution.PERIPHERY.items():
        best = -np.inf
        for R0, zc in ((1.0, 0.0), (a, d)):
            v = F(R0 * np.sin(th), zc + R0 * np.cos(th))[fld]
            j = int(np.argmax(v))
            f = lambda s: -F(np.array([R0 * math.sin(s)]), np.array([zc + R0 * math.cos(s)]))[fld][0]
            res = minimize_scalar(f, bounds=(th[max(j - 1, 0)], th[min(j + 1, th.size - 1)]), method="bounded",
                                  options={"xatol": 1e-12})
            best = max(best, v[j], -res.fun)
        v = F(rho[keep], z[keep])[fld]
        j = int(np.argmax(v))
        inside = lambda x: x[0] >= 0 and x[0] ** 2 + x[1] ** 2 <= 1 and x[0] ** 2 + (x[1] - d) ** 2 >= a * a
        f = lambda x: -F(np.array([x[0]]), np.array([x[1]]))[fld][0] if inside(x) else 0.0
        res = minimize(f, [rho[keep][j], z[keep][j]], method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-15})
        out[k] = max(best, v[j], -res.fun)
    return out


@pytest.mark.convergence
@pytest.mark.parametrize("G", [1.0, math.inf])
def test_tol_estimates_hold_against_the_exact_offcentre_solution(G):
    """Effectivity (true error / estimate) ≤ 1 off-centre for every reported quantity: the fields over
    the probe, the six periphery maxima and the outflow (measured: ≤ 0.76 at Γ̄ = 1, ≤ 0.65 at Γ̄ = ∞)."""
    mod = _exact_offcentre()
    from edema_verify import physics3d
    from edema_verify.quantities import Quantities, relative_differences, _scales
    sc = scene(**dict(OFF, gamma=G))
    ex = mod.ExactOffCentre.from_scene(sc)

    def F(rho, z):
        X = np.stack([rho, 0 * rho, z], -1)
        e = ex.eval_cartesian(X)
        return physics3d.derived(X, e["u"], e["grad_u"], e["p"], sc.lam, sc.mu, "small")
    s = P2.solve(sc, tol=1e-2)
    X = probe(s)
    q = steady_quantities(s, X)
    FX = F(np.hypot(X[:, 0], X[:, 1]), X[:, 2])
    fields = {k: np.asarray(FX[k]) for k in q.fields}
    scalars = dict(_exact_periphery(ex, sc, F), outflow=float(ex.outflow()))
    d = relative_differences(q, Quantities(fields, scalars, _scales(fields, scalars)))
    assert set(d) == set(s.error_estimate) - {"relative", "method", "details"}
    for k, v in d.items():
        assert v <= s.error_estimate[k] + _reference_error(ex), (k, v, s.error_estimate[k])


def test_refinement_past_46341_vertices():
    """Regression: edge keys min·(nv + 1) + max overflowed int32 once the refined mesh had more than
    46341 vertices (a level-5 mesh raised IndexError)."""
    m4 = meshing.meridian_mesh(((0.35, 0.25),), 4, 4, False)
    m5 = m4.refined()
    assert m5.p.shape[1] > 46341
    st = m5.check()
    assert st["curve_offset"] <= 1e-12 and np.array_equal(m5.p[:, :m4.p.shape[1]], m4.p)


def test_cartesian_evaluation_is_axisymmetric():
    """eval at (x, y, z) is the rotation about z of eval at (ρ, 0, z); fields are invariant."""
    s = P2.solve(scene(a=0.25, d=0.35), n=4)
    rng = np.random.default_rng(2)
    X = rng.normal(size=(50, 3))
    X *= rng.uniform(0, 0.99, (50, 1)) / np.linalg.norm(X, axis=1)[:, None]
    phi = np.arctan2(X[:, 1], X[:, 0])
    X0 = np.stack([np.hypot(X[:, 0], X[:, 1]), 0 * phi, X[:, 2]], -1)
    c, s_ = np.cos(phi), np.sin(phi)
    Q = np.zeros((50, 3, 3))
    Q[:, 0, 0], Q[:, 0, 1], Q[:, 1, 0], Q[:, 1, 1], Q[:, 2, 2] = c, -s_, s_, c, 1.0
    a, b = s.eval(X), s.eval(X0)
    np.testing.assert_allclose(a["u"], np.einsum("eij,ej->ei", Q, b["u"]), atol=1e-14)
    np.testing.assert_allclose(a["grad_u"], np.einsum("eij,ejk,elk->eil", Q, b["grad_u"], Q), atol=1e-12)
    np.testing.assert_allclose(a["grad_p"], np.einsum("eij,ej->ei", Q, b["grad_p"]), atol=1e-12)
    fa, fb = s.fields(X), s.fields(X0)
    for k in AT_KEYS + ("principal_stretch", "principal_compressive_stress"):
        np.testing.assert_allclose(fa[k], fb[k], atol=1e-12, err_msg=k)
