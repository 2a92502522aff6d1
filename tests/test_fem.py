import math

import numpy as np
import pytest

from edema_verify.api import get_backend, solve
from edema_verify.backends.base import Unsupported
from edema_verify.exact import ExactSmallStrain
from edema_verify.grids import layer_grid
from edema_verify.norms import fit_order, relative_max, weighted_l2
from edema_verify.quantities import relative_differences, steady_quantities
from edema_verify.scene import named_scene

from conftest import GAMMAS

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")
PROBE = np.linspace(0, 1, 20001)


@pytest.mark.convergence
@pytest.mark.parametrize("name,k", [("fem-p1", 1), ("fem", 2)])
@pytest.mark.parametrize("G", [0.01, 1.0, math.inf])
def test_fem_orders_against_exact(name, k, G):
    """Values O(h^{k+1}) in L²; the recovered derivative O(h^{k+1}) too (plus the patch fit's
    O(h^{k+2}), which P2 still shows at 160 elements: rates in [k + 1 − 0.15, k + 2])."""
    sc = named_scene("fig3", kinematics="small", gamma=G)
    e = ExactSmallStrain(sc).eval(PROBE)
    ns = [20, 40, 80, 160]
    l2, h1 = [], []
    for n in ns:
        g = solve(sc, name, n=n).eval(PROBE)
        l2.append([weighted_l2(PROBE, g[f] - e[f]) for f in ("p", "u")])
        h1.append([weighted_l2(PROBE, g["d" + f] - e["d" + f]) for f in ("p", "u")])
    l2, h1 = np.array(l2), np.array(h1)
    for j, f in enumerate(("p", "u")):
        o2, o1 = -fit_order(ns, l2[:, j]), -fit_order(ns, h1[:, j])
        assert abs(o2 - (k + 1)) <= 0.15, f"{name} L2 order {o2:.3f} for {f}"
        assert k + 1 - 0.15 <= o1 <= k + 2, f"{name} recovered-derivative order {o1:.3f} for {f}"


@pytest.mark.parametrize("G", GAMMAS)
def test_p2_reaches_1e8_on_exact(G):
    sc = named_scene("fig3", kinematics="small", gamma=G)
    g, e = solve(sc, "fem", n=1280).eval(PROBE), ExactSmallStrain(sc).eval(PROBE)
    assert relative_max(g["p"], e["p"]) <= 1e-8 and relative_max(g["u"], e["u"]) <= 1e-8


@pytest.mark.parametrize("kin", ["finite", "small"])
@pytest.mark.parametrize("G", [1.0, math.inf])
@pytest.mark.parametrize("degree", [1, 2])
def test_jacobian_taylor_test(kin, G, degree):
    from edema_verify.backends.fem import FEMSystem
    sc = named_scene("fig3", kinematics=kin, gamma=G, Y=3.0)
    from edema_verify.backends.fem_common import LagrangeMesh
    sysm = FEMSystem(sc, LagrangeMesh(layer_grid(sc, 20), degree))
    rng = np.random.default_rng(3)
    x = np.zeros(sysm.N)
    R = sysm.locs
    x[sysm.iu] = 0.3 * R[sysm.iu] * (1 - R[sysm.iu]) * (1 + 0.5 * np.sin(7 * R[sysm.iu]))  # J well away from 1
    x[sysm.ip] = 1.0 + 0.5 * np.cos(3 * R[sysm.ip])
    d = rng.normal(size=sysm.N)
    d[sysm.D] = 0.0
    F, J = sysm.residual(x), sysm.jacobian(x)
    errs = [np.linalg.norm(sysm.residual(x + eps * d) - F - eps * (J @ d)) for eps in (1e-3, 5e-4, 2.5e-4, 1.25e-4)]
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    if kin == "small":
        assert max(errs) < 1e-10 * np.linalg.norm(F)      # linear: the linearisation is exact
    else:
        assert np.all(rates > 1.9), rates    # a consistent Jacobian: error O(ε²) or better


@pytest.mark.parametrize("G", [0.01, 1.0, 100.0])
def test_fem_agrees_with_fd_and_collocation_on_fig3(G):
    sc = named_scene("fig3", gamma=G)
    ref = solve(sc, "collocation", tol=1e-10).eval(PROBE)
    g = solve(sc, "fem", n=1280).eval(PROBE)
    f = solve(sc, "fd", tol=1e-8).eval(PROBE)
    for k in ("p", "u"):
        assert relative_max(g[k], ref[k]) <= 1e-8
        assert relative_max(f[k], ref[k]) <= 1e-8


@pytest.mark.parametrize("Lp", [1e4, 1e6])
@pytest.mark.parametrize("G", [0.0, 1e-8, 1e8, math.inf])
def test_fem_stiff_cases_cross_checked_with_fd(Lp, G):
    sc = named_scene("fig3", Lp_damaged=Lp, gamma=G, Y=3.0)
    c = solve(sc, "fem", tol=1e-7)
    f = solve(sc, "fd", tol=1e-7)
    d = relative_differences(steady_quantities(c, PROBE), steady_quantities(f, PROBE))
    for k, v in d.items():          # every reported quantity: within the two certified estimates
        assert v <= c.error_estimate[k] + f.error_estimate[k] + 1e-13, (k, v)


@pytest.mark.parametrize("backend", ["fem", "fd"])
def test_mol_refuses_dynamic_body_force(backend):
    """The exact elimination of u has no room for a body force: refused, not faked."""
    from edema_verify.scene import Forcing
    sc = named_scene("fig5").replace(forcing=Forcing(momentum=lambda R, t: 0 * R + 1.0, name="body force"))
    with pytest.raises(Unsupported, match="body force"):
        solve(sc, backend, n=20)


@pytest.mark.parametrize("n", [100, 400, 1600])
def test_graded_mesh_pins_only_the_end_node(n):
    """Regression (found by the dev hypothesis profile): on a mesh graded towards R = 1
    for Lp̄ = 1e6, np.isclose put several nodes 'at' R = 1 and fem converged to a wrong
    limit (p off by 1e-2 at every n ≥ 400)."""
    from edema_verify.exact import ExactSmallStrain
    from edema_verify.scene import Scene
    sc = Scene(kinematics="small", Lp=(1e6,), Y=1.0, gamma=float("inf"), lam=0.0, mu=1.0)
    s = solve(sc, "fem", n=n)
    assert np.max(np.abs(s.p - ExactSmallStrain(sc).eval(s.R)["p"])) < 1e-6
