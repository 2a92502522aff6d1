"""The 3-D tetrahedral backend: weak forms (Taylor test of the tangent), agreement with the radial
suite on rays, the exact off-centre reference, Cartesian manufactured solutions (marker
``convergence``), properties (p ≤ Ȳ, global balance, rotation invariance), user meshes, ParaView
output. Coarse meshes throughout; the large cases are marked ``slow``."""
import math

import numpy as np
import pytest

from edema_verify.errors import Unsupported, ValidationError
from edema_verify.lesions import Lesion, LesionScene
from edema_verify.quantities import AT_KEYS

pytest.importorskip("gmsh")
pytest.importorskip("meshio")
pytest.importorskip("pyamg")
pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")

from edema_verify import meshing3d as M  # noqa: E402
from edema_verify.backends import fem3d  # noqa: E402
from edema_verify.backends.fem3d import Fem3DBackend  # noqa: E402

P2, P1 = Fem3DBackend(2), Fem3DBackend(1)
DIRS = ((0.3, 0.5, 0.812403840463596), (0.0, 0.0, 1.0), (-0.6, 0.8, 0.0), (0.1, -0.2, -0.974679434480896))


def scene(a=0.3, d=0.0, L1=10.0, L2=0.1, **kw):
    kw.setdefault("kinematics", "small")
    return LesionScene.off_centre(a=a, d=d, Lp_lesion=L1, Lp_tissue=L2, **kw)


def rel_errors(sol, ref, keys=AT_KEYS, n=81):
    """max over four rays of |sol − ref| / scale per field (the scales of quantities.py)."""
    R = np.linspace(0.0, 1.0, n)
    g = ref.fields(R)
    out = {}
    for k in keys:
        scale = max(np.max(np.abs(g[k])), 1e-4 * np.max(np.abs(g["p"])))
        out[k] = max(np.max(np.abs(sol.fields(R[:, None] * np.asarray(d))[k] - g[k])) for d in DIRS) / scale
    return out


# ---- the weak forms -------------------------------------------------------------------------
@pytest.mark.parametrize("kin", ["small", "finite"])
def test_assembled_jacobian_is_the_residual_derivative(kin):
    """Taylor test of every block (Robin included) at a state with J well away from 1."""
    sc = LesionScene(kinematics=kin, Lp_tissue=0.5, gamma=2.0, Y=3.0,
                     lesions=(Lesion(centre=(0.1, -0.1, 0.2), radii=(0.35, 0.3, 0.4), Lp=10.0),))
    sy = fem3d.TetSystem(sc, M.mesh_for(sc, 1, 0), 2, True)
    X = sy.doflocs
    rng = np.random.default_rng(5)
    bump = 1 - np.sum(X ** 2, axis=0)
    xu = np.stack([0.2 * X[1] * bump, 0.1 * np.cos(2 * X[0]) * X[2], 0.15 * X[0] * X[1] + 0.1 * X[2] * bump],
                  -1).ravel()
    xp = 1.0 + 0.5 * np.cos(3 * X[2]) * (1 - X[0] ** 2) + 0.2 * X[1]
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


def test_options_and_scenes_refused_clearly():
    with pytest.raises(ValidationError, match="does not take option 'bogus'"):
        P2.solve(scene(), n=1, bogus=1)
    with pytest.raises(ValidationError, match="curved geometry is for P2"):
        P1.solve(scene(), n=1, curved=True)
    with pytest.raises(Unsupported):
        P2.solve(scene().replace(regime="dynamic", t_end=1.0), n=1)


def test_registered_as_3d_backends():
    from edema_verify.api import backend_names, get_backend
    assert {"fem3d", "fem3d-p1"} <= set(backend_names("3d"))
    assert "fem3d" not in backend_names("radial")
    assert get_backend("fem3d").degree == 2 and get_backend("fem3d-p1").degree == 1
    assert get_backend("fem3d-p1").name == "fem3d-p1"


def test_direct_and_amg_solvers_agree():
    sc = scene(a=0.25, d=0.35, gamma=1.0)
    a, b = P2.solve(sc, n=1, solver="direct"), P2.solve(sc, n=1, solver="amg")
    assert b.diagnostics["linear"]["u"]["solver"] == "pyamg-sa-cg"
    X = a.probe_points()[::5]
    assert np.max(np.abs(a.eval(X)["u"] - b.eval(X)["u"])) <= 1e-9 * np.max(np.abs(a.eval(X)["u"]))


# ---- the radial suite -----------------------------------------------------------------------
@pytest.mark.slow
def test_central_lesion_converges_to_spectral_on_rays():
    """One central lesion, small strain, P2 on two nested levels: every reported field approaches the
    radial spectral reference on four rays at about the gradients' second order, and the finer
    answer's error is within the two-level Richardson bound 1.5 |S₁ − S₀|/(2² − 1)."""
    from edema_verify.api import solve
    sc = scene(gamma=1.0)
    ref = solve(sc.radial(), "spectral", tol=1e-10)
    s0, s1 = P2.solve(sc, n=2, level=0), P2.solve(sc, n=2, level=1)
    e0, e1 = rel_errors(s0, ref), rel_errors(s1, ref)
    R = np.linspace(0.0, 1.0, 81)
    g = ref.fields(R)
    for k in AT_KEYS:
        assert e1[k] < e0[k] / 3.0, (k, e0[k], e1[k])
        scale = max(np.max(np.abs(g[k])), 1e-4 * np.max(np.abs(g["p"])))
        bound = max(np.max(np.abs(s1.fields(R[:, None] * np.asarray(d))[k] - s0.fields(R[:, None] * np.asarray(d))[k]))
                    for d in DIRS) / scale * 1.5 / 3.0
        assert e1[k] <= bound, (k, e1[k], bound)
    assert abs(s1.outflow() - ref.outflow()) < abs(s0.outflow() - ref.outflow())
    assert s1.backward_error < 1e-10


def test_central_lesion_finite_strain_converges_to_spectral():
    """Finite strain, one central lesion: P1 and P2 on the same coarse mesh (the same number of
    unknowns as P1 one level finer) against the radial finite-strain reference: P2 is at least three
    times closer in every field checked (Newton from the small-strain answer, a few iterations). The
    nested-level rate of finite strain is checked off-centre against axisym (below)."""
    from edema_verify.api import solve
    sc = scene(gamma=1.0, kinematics="finite")
    ref = solve(sc.radial(), "spectral", tol=1e-10)
    keys = ("p", "u", "J", "strain_r", "strain_t")
    s1, s2 = P1.solve(sc, n=2, level=0), P2.solve(sc, n=2, level=0)
    e1, e2 = rel_errors(s1, ref, keys), rel_errors(s2, ref, keys)
    for k in keys:      # measured: p, u 11-12 times closer; J, strains (gradients: order k) 2.4-2.7 times
        assert e2[k] < e1[k] / (5.0 if k in ("p", "u") else 2.0), (k, e1[k], e2[k])
    assert e2["p"] < 0.02 and e2["u"] < 0.05, e2
    assert s2.iterations <= 6 and s2.backward_error < 1e-10
    assert abs(s2.outflow() - ref.outflow()) < abs(s1.outflow() - ref.outflow())


# ---- one off-centre lesion ------------------------------------------------------------------
def _exact_errors(sol, ex):
    def exact(X):
        r = np.maximum(1.0, np.linalg.norm(X, axis=-1))[..., None]
        return ex.eval_cartesian(X / r)          # quadrature points of curved elements may sit 1e-4 outside
    return sol.error_norms(exact)


@pytest.fixture(scope="module")
def offcentre():
    """One off-centre lesion (a = 0.25, d = 0.35, Γ̄ = 1), small strain, its exact series, and the P1
    answers on levels 0 and 1 of n = 1 (shared by the tests below)."""
    from edema_verify.exact_offcentre import ExactOffCentre
    sc = scene(a=0.25, d=0.35, gamma=1.0)
    return sc, ExactOffCentre.from_scene(sc), [P1.solve(sc, n=1, level=lev) for lev in (0, 1)]


@pytest.mark.convergence
def test_offcentre_small_strain_orders_against_the_exact_series(offcentre):
    """L² errors against the exact off-centre series on levels 0 and 1 (the pair that fits the time
    limit). Measured: P1 p 1.85, u 1.76, ∇p 0.84, ∇u 0.89 (the next pair: 1.95, 1.92, 0.93, 0.97);
    P2 p 2.75, u 2.76, ∇p 1.72, ∇u 1.78 (first pair, pre-asymptotic)."""
    sc, ex, p1 = offcentre
    for B, sols, order, slack in ((P1, p1, 2.0, 0.3), (P2, [P2.solve(sc, n=1, level=lev) for lev in (0, 1)], 3.0, 0.4)):
        a, b = (_exact_errors(s, ex) for s in sols)
        for k in ("p", "u"):
            assert math.log2(a[k] / b[k]) >= order - slack, (B.name, k, a[k], b[k])
        for k in ("grad_p", "grad_u"):
            assert math.log2(a[k] / b[k]) >= order - 1.0 - slack, (B.name, k, a[k], b[k])


def test_offcentre_small_strain_p1_approaches_the_exact_series(offcentre):
    """P1 on two nested levels: L² errors in p and u fall by more than 3 (order 2: 4), and the finer
    answer's error is within the two-level Richardson bound 1.5 ‖S₁ − S₀‖/(2² − 1) of the fields."""
    sc, ex, (s0, s1) = offcentre
    e = [_exact_errors(s, ex) for s in (s0, s1)]
    assert e[1]["p"] < e[0]["p"] / 3 and e[1]["u"] < e[0]["u"] / 3, e
    X = s1.probe_points()[::3]
    ev, f0, f1 = ex.eval_cartesian(X / np.maximum(1.0, np.linalg.norm(X, axis=1))[:, None]), s0.eval(X), s1.eval(X)
    for k in ("p", "u"):
        err = np.max(np.abs(f1[k] - ev[k]))
        assert err <= 1.5 * np.max(np.abs(f1[k] - f0[k])) / 3.0, (k, err)


@pytest.fixture(scope="module")
def offcentre_finite():
    """The same lesion in finite strain: fem3d-p1 on levels 0 and 1 of n = 2, and axisym (P2, n = 4)
    on levels 0 and 1 as the reference."""
    from edema_verify.backends.axisym import AxisymBackend
    sc = scene(a=0.25, d=0.35, gamma=1.0, kinematics="finite")
    A = AxisymBackend(2)
    a0 = A.solve(sc, n=4, level=0)
    return sc, [P1.solve(sc, n=2, level=lev) for lev in (0, 1)], [a0, A.solve(sc, n=4, level=1, guess=a0)]


def test_offcentre_finite_strain_agrees_with_axisym(offcentre_finite):
    """Finite strain off the centre: fem3d-p1 on two nested levels against axisym (P2, its own
    error bounded by its two-level difference), in the max norm over a dense probe of the ball, for
    p, u (3-vector), J and the principal stretch: the error falls at about the element's order (values
    2, gradients 1; the first pair is pre-asymptotic: ratios 3.0 and 1.9 measured) and the finer answer
    is within its two-level Richardson estimate 1.5 |S₁ − S₀|/(2^k − 1) plus axisym's."""
    sc, (s0, s1), (a0, a1) = offcentre_finite
    X = s1.probe_points()[::4]
    X = X[np.linalg.norm(X, axis=1) < 0.999]
    g0, g1 = a0.fields(X), a1.fields(X)
    f0, f1 = s0.fields(X), s1.fields(X)
    v0, v1, va0, va1 = s0.eval(X), s1.eval(X), a0.eval(X), a1.eval(X)
    F = {"p": (f0["p"], f1["p"], g0["p"], g1["p"]), "u": (v0["u"], v1["u"], va0["u"], va1["u"]),
         "J": (f0["J"], f1["J"], g0["J"], g1["J"]),
         "principal_stretch": (f0["principal_stretch"], f1["principal_stretch"], g0["principal_stretch"],
                               g1["principal_stretch"])}
    for k, (b0, b1, r0, r1) in F.items():
        order = 2.0 if k in ("p", "u") else 1.0                       # P1: values order 2, gradients order 1
        scale = np.max(np.abs(r1 - 1.0 if k in ("J", "principal_stretch") else r1))
        ax = np.max(np.abs(r1 - r0)) / 3.0 / scale                    # axisym's own two-level estimate (order 2)
        e0, e1 = np.max(np.abs(b0 - r1)) / scale, np.max(np.abs(b1 - r1)) / scale
        est = 1.5 * np.max(np.abs(b1 - b0)) / (2.0 ** order - 1.0) / scale
        print(f"finite off-centre {k}: fem3d-p1 errors {e0:.3g} -> {e1:.3g}, estimate {est:.3g}, axisym {ax:.2g}")
        assert ax < 0.1 * e1, (k, ax, e1)                             # the reference is far more accurate
        assert e1 < e0 / (2.5 if order == 2.0 else 1.6), (k, e0, e1)  # measured ratios 3.0 (p, u), 1.9 (J)
        assert e1 <= est + ax, (k, e1, est, ax)
    assert s1.iterations <= 8 and s1.backward_error < 1e-10


# ---- manufactured solutions in (x, y, z) ----------------------------------------------------
def _mms(name, B, levels):
    from edema_verify.manufactured import cartesian as mc
    c = mc.case(name)
    hs, errs = [], []
    for lev in levels:
        s = B.solve(c.scene, n=1, level=lev)
        errs.append(s.error_norms(c.exact))
        hs.append(s.resolution["h"])
    fit = {k: np.polyfit(np.log(hs), np.log([e[k] for e in errs]), 1)[0] for k in errs[0]}
    last = {k: math.log(errs[-2][k] / errs[-1][k]) / math.log(hs[-2] / hs[-1]) for k in errs[0]}
    print(f"{name} {B.name} levels {levels}: L2 errors {errs}, last rates {last}")      # shown with -s
    return fit, last


@pytest.mark.parametrize("name", ["cartesian-small", pytest.param("cartesian-finite", marks=pytest.mark.slow)])
def test_cartesian_forcing_is_the_model_written_out(name):
    """The sympy forcing (built from forms.py) satisfies the model's equations written out independently."""
    from edema_verify.manufactured import cartesian as mc
    assert mc.check(mc.case(name), points=2) < 1e-13


@pytest.mark.slow          # not `convergence`: keeps `pytest -m convergence` within its 2 minutes
def test_mms_small_strain_p1_order_2():
    """Non-symmetric manufactured fields, an ellipsoidal lesion with an Lp jump, Robin Γ̄ = 2: P1 on
    levels 0-2, the last pair's rates (measured p 1.93, u 1.88, ∇u 0.99)."""
    _, last = _mms("cartesian-small", P1, (0, 1, 2))
    for k in ("p", "u"):
        assert abs(last[k] - 2.0) <= 0.15, last
    assert abs(last["grad_u"] - 1.0) <= 0.15, last


@pytest.mark.slow                   # (not `convergence`: `-m convergence` stays within its time limit)
def test_mms_small_strain_p2_order_3():
    """P2 on levels 0-2 (level 2: 3.2e5 unknowns). The first pair alone is pre-asymptotic (measured
    p 2.46, u 2.84)."""
    _, last = _mms("cartesian-small", P2, (0, 1, 2))
    for k in ("p", "u"):
        assert abs(last[k] - 3.0) <= 0.2, last


@pytest.mark.slow                   # (not `convergence`: `-m convergence` stays within its time limit)
def test_mms_finite_strain_orders():
    _, last = _mms("cartesian-finite", P1, (0, 1, 2))
    for k in ("p", "u"):
        assert abs(last[k] - 2.0) <= 0.15, last
    _, last = _mms("cartesian-finite", P2, (0, 1))
    for k in ("p", "u"):
        assert last[k] >= 2.4, last


# ---- properties ------------------------------------------------------------------------------
def test_p_at_most_Y_and_nonnegative():
    s = P1.solve(scene(a=0.3, d=0.4, L1=30.0, L2=1.0, gamma=0.01, Y=1.0), n=2, level=1)
    p = s.fields(s.probe_points())["p"]
    assert np.max(p) <= 1.0 + 1e-12 and np.min(p) >= -1e-12
    assert np.max(p) > 0.9                              # a leaky lesion at Γ̄ = 0.01: p near Ȳ


def test_global_balance_is_exact_for_every_gamma(offcentre, offcentre_finite):
    """The capillary inflow ∫ (J Lp (Y − p) + q) dV equals the outflow (Robin form for finite Γ̄, the
    reaction flux at Γ̄ = ∞) to rounding: both are sides of the discrete mass balance."""
    assert offcentre[2][1].balance()["mismatch"] <= 1e-12                      # small strain, Γ̄ = 1, P1
    assert offcentre_finite[1][1].balance()["mismatch"] <= 1e-10               # finite strain, Γ̄ = 1, P1
    s = P2.solve(scene(a=0.25, d=0.35, gamma=0.3), n=1)
    assert s.balance()["mismatch"] <= 1e-12
    s = P1.solve(scene(a=0.25, d=0.35, gamma=math.inf), n=1)
    assert s.balance()["mismatch"] <= 1e-12


def test_gradient_outflow_converges_to_the_consistent_outflow(offcentre):
    """The flux from the element gradients (P1: first order) approaches the consistent outflow."""
    sc, ex, (s0, s1) = offcentre
    d = [abs(s.gradient_outflow() - ex.outflow()) for s in (s0, s1)]
    assert d[1] < d[0] / 1.6, d
    assert abs(s1.outflow() - ex.outflow()) < d[1] / 3, (s1.outflow(), ex.outflow(), d)


def _rotated(mesh, Q, perm=None):
    """The mesh rotated by Q (surfaces moved along; ellipsoid axes permuted by ``perm``)."""
    surf = {k: M.Ellipsoid(tuple(Q @ np.asarray(e.centre)), e.axes if perm is None else tuple(e.axes[i] for i in perm))
            for k, e in mesh.surfaces.items()}
    return M.TetMesh(p=Q @ mesh.p, t=mesh.t, mid=Q @ mesh.mid, region=mesh.region, region_names=mesh.region_names,
                     surfaces=surf, curved=mesh.curved, n=mesh.n, level=mesh.level)


@pytest.mark.parametrize("kin", ["small", pytest.param("finite", marks=pytest.mark.slow)])
def test_rotating_the_scene_rotates_the_answer(kin):
    """Rotate the whole scene (its mesh, lesion centres and semi-axes): p(QX) = p(X), u(QX) = Q u(X),
    the healthy-tissue maxima and the outflow unchanged. The rotation maps axes to axes
    (x → y → z → x), so an axis-aligned ellipsoid stays axis-aligned."""
    les = (Lesion(centre=(0.0, 0.0, 0.4), radius=0.2, Lp=10.0),
           Lesion(centre=(0.1, 0.0, -0.35), radii=(0.25, 0.15, 0.3), Lp=5.0))
    sc = LesionScene(kinematics=kin, Lp_tissue=0.1, lesions=les, gamma=1.0)
    Q = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])        # (x, y, z) -> (z, x, y)
    perm = (2, 0, 1)
    rl = tuple(Lesion(centre=tuple(Q @ np.asarray(L.centre)), radius=L.radius, Lp=L.Lp) if L.is_sphere else
               Lesion(centre=tuple(Q @ np.asarray(L.centre)), radii=tuple(L.radii[i] for i in perm), Lp=L.Lp)
               for L in les)
    mesh = M.mesh_for(sc, 2, 0)
    a = P1.solve_on(sc, mesh)
    b = P1.solve_on(sc.replace(lesions=rl), _rotated(mesh, Q, perm))
    X = a.probe_points()[::5]
    ea, eb = a.eval(X), b.eval(X @ Q.T)
    assert np.max(np.abs(ea["p"] - eb["p"])) <= 1e-10 * np.max(np.abs(ea["p"]))
    assert np.max(np.abs(ea["u"] @ Q.T - eb["u"])) <= 1e-10 * np.max(np.abs(ea["u"]))
    pa, pb = a.periphery(), b.periphery()
    for k in ("max_stretch", "max_compressive_stress"):
        assert pa[k] == pytest.approx(pb[k], rel=1e-9)
    assert a.outflow() == pytest.approx(b.outflow(), rel=1e-10)


@pytest.fixture(scope="module")
def two_lesions_p2():
    les = (Lesion(centre=(0.0, 0.0, 0.4), radius=0.2, Lp=10.0), Lesion(centre=(0.0, 0.0, -0.4), radius=0.2, Lp=10.0))
    return les, P2.solve(LesionScene(kinematics="small", Lp_tissue=0.1, lesions=les, gamma=1.0), n=1)


def test_periphery_maxima_are_in_the_tissue_and_dominate_a_sample(two_lesions_p2):
    les, s = two_lesions_p2
    per, loc = s.periphery(), s.periphery_locations()
    X = s.probe_points()
    healthy = np.all([L.level(X) > 1.0 + 1e-9 for L in les], axis=0) & (np.linalg.norm(X, axis=1) <= 1.0)
    F = s.fields(X[healthy])
    for k, fld in s.PERIPHERY.items():
        assert per[k] >= np.max(F[fld]) - 1e-12, k
        # recovered gradients put the maxima on the lesion surface, whose curved P2 faces at n = 1 lie
        # up to ~1e-4 (in the level function) inside the analytic sphere (measured 7.4e-5)
        assert all(L.level(loc[k]) >= 1.0 - 5e-4 for L in les), k
        assert np.linalg.norm(loc[k]) <= 1.0 + 1e-9


# ---- user meshes and output -----------------------------------------------------------------
def test_user_mesh_gives_the_ball_scene_answer(tmp_path):
    les = (Lesion(centre=(0.0, 0.0, 0.4), radius=0.2, Lp=10.0, name="lesion"),)
    path = str(tmp_path / "ball.msh")
    M.write_ball_msh(path, les, n=2)
    a = P1.solve(LesionScene(kinematics="small", mesh=path, regions=(("tissue", 0.1), ("lesion", 10.0))), n=1)
    b = P1.solve(LesionScene(kinematics="small", Lp_tissue=0.1, lesions=les), n=2)
    X = a.probe_points()[::9]
    assert a.resolution["unknowns"] == b.resolution["unknowns"]
    assert np.max(np.abs(a.eval(X)["p"] - b.eval(X)["p"])) <= 1e-10
    assert a.outflow() == pytest.approx(b.outflow(), rel=1e-10)
    with pytest.raises(ValidationError, match="lies outside the mesh"):
        a.eval(np.array([[0.0, 0.0, 1.2]]))


def test_vtu_round_trip_and_slice_png(tmp_path, two_lesions_p2):
    from edema_verify import vtkout
    les, s = two_lesions_p2
    m = vtkout.read_vtu(vtkout.write_vtu(s, str(tmp_path / "sol.vtu")))
    assert m.cells[0].type == "tetra10" and m.points.shape[0] == s.system.nd
    np.testing.assert_allclose(m.point_data["p"], s.xp)
    np.testing.assert_allclose(m.point_data["u"], s.xu.reshape(-1, 3))
    for k in ("J", "strain_r", "stretch_t", "compressive_stress_r", "principal_stretch",
              "principal_compressive_stress"):
        assert m.point_data[k].shape == (s.system.nd,)
    f = s.fields(m.points[:50])                        # nodal averages agree with the element values there
    np.testing.assert_allclose(m.point_data["J"][:50], f["J"], rtol=0, atol=0.1 * np.max(np.abs(f["J"] - 1)))
    assert set(np.unique(m.cell_data["region"][0])) == {0, 1, 2}
    try:
        import h5py  # noqa: F401
    except ImportError:
        with pytest.raises(Unsupported, match="XDMF output needs h5py"):
            vtkout.write_vtu(s, str(tmp_path / "sol.xdmf"))
    else:
        x = vtkout.read_vtu(vtkout.write_vtu(s, str(tmp_path / "sol.xdmf")))
        assert (tmp_path / "sol.h5").exists() and x.cells[0].type == "tetra10"
        assert set(x.point_data) == set(m.point_data)
        np.testing.assert_allclose(x.point_data["p"], s.xp)
        np.testing.assert_allclose(x.point_data["u"], s.xu.reshape(-1, 3))
        np.testing.assert_array_equal(x.cell_data["region"][0], m.cell_data["region"][0])
    png = vtkout.slice_png(s, str(tmp_path / "slice.png"), fields=("p", "principal_stretch"), n=61)
    with open(png, "rb") as fh:
        assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".edema-")]    # nothing half-written


# ---- the CLI --------------------------------------------------------------------------------------
TWO_LESIONS_TOML = """kinematics = "small"
[dimensionless]
Lp = 0.1
gamma = 1.0
[[lesion]]
centre = [0.0, 0.0, 0.4]
radius = 0.2
Lp = 10
[[lesion]]
centre = [0.3, 0.0, -0.35]
radii = [0.25, 0.15, 0.2]
Lp = 5
"""


def test_cli_solve_on_a_two_lesion_scene_file(tmp_path, capsys):
    """``solve --scene-file`` with two [[lesion]] tables (one an ellipsoid off the axis) through
    fem3d-p1: the JSON record holds the points x, y, z, u as three components, the periphery maxima
    with their locations in the healthy tissue, and the outflow; and the same answer as the library."""
    import json
    from edema_verify.cli import main
    from edema_verify.scenefile import load_scene_file
    path = tmp_path / "two.toml"
    path.write_text(TWO_LESIONS_TOML)
    rc = main(["solve", "--scene-file", str(path), "--backend", "fem3d-p1", "--n", "2", "--at", "0,0,0.3;0.5,0,0",
               "--json"])
    assert rc == 0
    rec = json.loads(capsys.readouterr().out)
    a = rec["at"]
    assert a["x"] == [0.0, 0.5] and a["z"] == [0.3, 0.0] and len(a["u_x"]) == 2
    sc = load_scene_file(str(path)).scene
    assert sc.geometry == "3d" and len(sc.lesions) == 2
    s = P1.solve(sc, n=2)
    X = np.array([[0.0, 0.0, 0.3], [0.5, 0.0, 0.0]])
    np.testing.assert_allclose(a["p"], s.fields(X)["p"], rtol=1e-12)
    np.testing.assert_allclose(np.stack([a["u_x"], a["u_y"], a["u_z"]], -1), s.eval(X)["u"], rtol=1e-12, atol=1e-15)
    assert rec["outflow"] == pytest.approx(s.outflow(), rel=1e-12) and rec["outflow"] > 0
    for k, v in rec["periphery"].items():
        P = np.asarray(rec["periphery_at"][k])
        # P1 elements are straight: the discrete tissue reaches up to the chord sag (~h²/8a) into a lesion
        assert np.linalg.norm(P) <= 1.0 + 1e-9 and all(L.level(P) >= 0.9 for L in sc.lesions), (k, P)
        assert v == pytest.approx(s.periphery()[k], rel=1e-12)
