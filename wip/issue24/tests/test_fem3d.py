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


def test_direct_and_amg_solvers_agree():
    sc = scene(a=0.25, d=0.35, gamma=1.0)
    a, b = P2.solve(sc, n=1, solver="direct"), P2.solve(sc, n=1, solver="amg")
    assert b.diagnostics["linear"]["u"]["solver"] == "pyamg-sa-cg"
    X = a.probe_points()[::5]
    assert np.max(np.abs(a.eval(X)["u"] - b.eval(X)["u"])) <= 1e-9 * np.max(np.abs(a.eval(X)["u"]))


# ---- the radial suite -----------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.xfail(raises=__import__("edema_verify.errors", fromlist=["ConvergenceError"]).ConvergenceError,
                   strict=False,
                   reason="measured: P2 Richardson on three nested levels (2.3e5 unknowns, 145 s) is not yet "
                          "asymptotic in strain_r (ratio 1.8) and the healthy-tissue stretch maxima (0.15-0.5) "
                          "against the >= 2.8 required; the fourth level (~2e6 unknowns) is beyond max_level")
@pytest.mark.parametrize("kin", ["small", "finite"])
def test_central_lesion_certified_agrees_with_spectral_within_the_estimate(kin):
    """One central lesion: the certified P2 answer (Richardson on three nested levels) agrees with the
    radial spectral reference on four rays within its own estimate, for every reported field."""
    from edema_verify.api import solve
    sc = scene(gamma=1.0, kinematics=kin)
    ref = solve(sc.radial(), "spectral", tol=1e-10)
    s = P2.solve(sc, tol=5e-2)
    est = s.error_estimate
    assert est["relative"] <= 5e-2 and est["method"].startswith("richardson")
    err = rel_errors(s, ref)
    for k in AT_KEYS:
        assert err[k] <= est[k] + ref.error_estimate[k], (k, err[k], est[k])
    assert abs(s.outflow() - ref.outflow()) / abs(ref.outflow()) <= est["outflow"] + ref.error_estimate["outflow"]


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
    """Finite strain, one central lesion: P1 on two nested levels and P2 on the coarse one approach
    the radial finite-strain reference (Newton from the small-strain answer)."""
    from edema_verify.api import solve
    sc = scene(gamma=1.0, kinematics="finite")
    ref = solve(sc.radial(), "spectral", tol=1e-10)
    keys = ("p", "u", "J", "strain_t")
    e0, e1 = (rel_errors(P1.solve(sc, n=2, level=lev), ref, keys) for lev in (0, 1))
    s2 = P2.solve(sc, n=2, level=0)
    e2 = rel_errors(s2, ref, keys)
    for k in keys:
        assert e1[k] < e0[k] / 1.8 and e2[k] < e1[k], (k, e0[k], e1[k], e2[k])
    assert s2.iterations <= 6 and s2.backward_error < 1e-10


# ---- one off-centre lesion ------------------------------------------------------------------
def _exact_errors(sol, ex):
    def exact(X):
        r = np.maximum(1.0, np.linalg.norm(X, axis=-1))[..., None]
        return ex.eval_cartesian(X / r)          # quadrature points of curved elements may sit 1e-4 outside
    return sol.error_norms(exact)


@pytest.fixture(scope="module")
def offcentre():
    pytest.importorskip("edema_verify.exact_offcentre")
    from edema_verify.exact_offcentre import ExactOffCentre
    sc = scene(a=0.25, d=0.35, gamma=1.0)
    return sc, ExactOffCentre.from_scene(sc)


@pytest.mark.convergence
def test_offcentre_small_strain_orders_against_the_exact_series(offcentre):
    sc, ex = offcentre
    # P1 on three levels (last pair), P2 on two (its first pair is pre-asymptotic on the Cartesian
    # manufactured case too: 2.6-2.9 there, 2.85-2.98 on the next pair)
    for B, levels, order, slack in ((P1, (0, 1, 2), 2.0, 0.3), (P2, (0, 1), 3.0, 0.5)):
        errs = [_exact_errors(B.solve(sc, n=1, level=lev), ex) for lev in levels]
        for k in ("p", "u"):
            rates = [math.log2(a[k] / b[k]) for a, b in zip(errs, errs[1:])]
            assert rates[-1] >= order - slack, (B.name, k, rates)


def test_offcentre_small_strain_p1_approaches_the_exact_series(offcentre):
    sc, ex = offcentre
    e = [_exact_errors(P1.solve(sc, n=1, level=lev), ex) for lev in (0, 1)]
    assert e[1]["p"] < e[0]["p"] / 3 and e[1]["u"] < e[0]["u"] / 3


def test_offcentre_finite_strain_agrees_with_axisym():
    axisym = pytest.importorskip("edema_verify.backends.axisym")
    if ("finite", "steady", "axisymmetric") not in axisym.AxisymBackend(2).serves:
        pytest.skip("axisym serves small strain only so far (its finite strain is the next issue): "
                    "the finite-strain cross-check waits for it")
    sc = scene(a=0.25, d=0.35, gamma=1.0, kinematics="finite")
    a = axisym.AxisymBackend(2).solve(sc, tol=1e-3)
    s = P2.solve(sc, tol=5e-2)
    X = s.probe_points()[::7]
    fa, fs = a.fields(X), s.fields(X)
    for k in ("p", "u", "J"):
        assert np.max(np.abs(fa[k] - fs[k])) / np.max(np.abs(fa[k])) <= s.error_estimate[k] + a.error_estimate[k]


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
    return fit, last


@pytest.mark.parametrize("name", ["cartesian-small", pytest.param("cartesian-finite", marks=pytest.mark.slow)])
def test_cartesian_forcing_is_the_model_written_out(name):
    """The sympy forcing (built from forms.py) satisfies the model's equations written out independently."""
    from edema_verify.manufactured import cartesian as mc
    assert mc.check(mc.case(name), points=2) < 1e-13


@pytest.mark.convergence
def test_mms_small_strain_p1_order_2():
    _, last = _mms("cartesian-small", P1, (0, 1, 2))
    for k in ("p", "u"):
        assert abs(last[k] - 2.0) <= 0.15, last
    assert abs(last["grad_u"] - 1.0) <= 0.15, last


@pytest.mark.convergence
@pytest.mark.slow
def test_mms_small_strain_p2_order_3():
    _, last = _mms("cartesian-small", P2, (0, 1, 2))
    for k in ("p", "u"):
        assert abs(last[k] - 3.0) <= 0.15, last


@pytest.mark.convergence
@pytest.mark.slow
def test_mms_finite_strain_orders():
    _, last = _mms("cartesian-finite", P1, (0, 1, 2))
    for k in ("p", "u"):
        assert abs(last[k] - 2.0) <= 0.15, last
    _, last = _mms("cartesian-finite", P2, (0, 1, 2))
    for k in ("p", "u"):
        assert abs(last[k] - 3.0) <= 0.15, last


@pytest.mark.convergence
@pytest.mark.slow
def test_mms_finite_strain_p1_converges():
    from edema_verify.manufactured import cartesian as mc
    c = mc.case("cartesian-finite")
    e = [P1.solve(c.scene, n=1, level=lev).error_norms(c.exact) for lev in (0, 1)]
    assert 3.0 < e[0]["p"] / e[1]["p"] < 5.0 and 3.0 < e[0]["u"] / e[1]["u"] < 5.0


# ---- properties ------------------------------------------------------------------------------
def test_p_at_most_Y_and_nonnegative():
    s = P1.solve(scene(a=0.3, d=0.4, L1=30.0, L2=1.0, gamma=0.01, Y=1.0), n=2, level=1)
    p = s.fields(s.probe_points())["p"]
    assert np.max(p) <= 1.0 + 1e-12 and np.min(p) >= -1e-12
    assert np.max(p) > 0.9                              # a leaky lesion at Γ̄ = 0.01: p near Ȳ


@pytest.mark.parametrize("G", [0.3, 1.0])
def test_global_balance_from_the_values(G):
    """Γ̄ ≤ 1: ∫ Lp (Y − p) dV = outflow exactly (both are sides of the discrete mass balance)."""
    assert P2.solve(scene(a=0.25, d=0.35, gamma=G), n=1).balance()["mismatch"] <= 1e-12
    assert P1.solve(scene(a=0.25, d=0.35, gamma=G, kinematics="finite"), n=1).balance()["mismatch"] <= 1e-10


def test_global_balance_from_the_gradients_converges():
    m = [P1.solve(scene(a=0.25, d=0.35, gamma=math.inf), n=1, level=lev).balance()["mismatch"] for lev in (0, 1)]
    assert m[1] < m[0] / 1.8


def _rotated(mesh, Q, perm=None):
    """The mesh rotated by Q (surfaces moved along; ellipsoid axes permuted by ``perm``)."""
    surf = {k: M.Ellipsoid(tuple(Q @ np.asarray(e.centre)), e.axes if perm is None else tuple(e.axes[i] for i in perm))
            for k, e in mesh.surfaces.items()}
    return M.TetMesh(p=Q @ mesh.p, t=mesh.t, mid=Q @ mesh.mid, region=mesh.region, region_names=mesh.region_names,
                     surfaces=surf, curved=mesh.curved, n=mesh.n, level=mesh.level)


@pytest.mark.parametrize("kin", ["small", "finite"])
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


def test_periphery_maxima_are_in_the_tissue_and_dominate_a_sample():
    les = (Lesion(centre=(0.0, 0.0, 0.4), radius=0.2, Lp=10.0), Lesion(centre=(0.0, 0.0, -0.4), radius=0.2, Lp=10.0))
    s = P2.solve(LesionScene(kinematics="small", Lp_tissue=0.1, lesions=les, gamma=1.0), n=2)
    per, loc = s.periphery(), s.periphery_locations()
    X = s.probe_points()
    healthy = np.all([L.level(X) > 1.0 + 1e-9 for L in les], axis=0) & (np.linalg.norm(X, axis=1) <= 1.0)
    F = s.fields(X[healthy])
    for k, fld in s.PERIPHERY.items():
        assert per[k] >= np.max(F[fld]) - 1e-12, k
        assert all(L.level(loc[k]) >= 1.0 - 1e-6 for L in les), k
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


def test_vtu_round_trip_and_slice_png(tmp_path):
    from edema_verify import vtkout
    les = (Lesion(centre=(0.0, 0.0, 0.4), radius=0.2, Lp=10.0), Lesion(centre=(0.0, 0.0, -0.4), radius=0.2, Lp=10.0))
    s = P2.solve(LesionScene(kinematics="small", Lp_tissue=0.1, lesions=les, gamma=1.0), n=1)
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
    png = vtkout.slice_png(s, str(tmp_path / "slice.png"), fields=("p", "principal_stretch"))
    with open(png, "rb") as fh:
        assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".edema-")]    # nothing half-written
