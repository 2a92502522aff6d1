import math

import numpy as np
import pytest

from edema_verify.api import solve
from edema_verify.backends.base import Unsupported
from edema_verify.exact import ExactSmallStrain
from edema_verify.newton import ConvergenceError
from edema_verify.norms import relative_max
from edema_verify.scene import named_scene

from conftest import GAMMAS

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")
PROBE = np.linspace(0, 1, 4001)


@pytest.mark.parametrize("G", GAMMAS)
def test_collocation_matches_exact_small_strain(G):
    sc = named_scene("fig3", kinematics="small", gamma=G)
    sol = solve(sc, "collocation", tol=1e-10)
    e, g = ExactSmallStrain(sc).eval(PROBE), sol.eval(PROBE)
    assert relative_max(g["p"], e["p"]) <= 1e-9 and relative_max(g["u"], e["u"]) <= 1e-9
    # the estimate is honest: true error within it
    for k in ("p", "u"):
        assert np.max(np.abs(g[k] - e[k])) <= 2.0 * sol.error_estimate[k]


@pytest.mark.parametrize("G", [0.01, 1.0, 100.0])
def test_collocation_agrees_with_fd_richardson_on_fig3(G):
    sc = named_scene("fig3", gamma=G)
    a, b = solve(sc, "fd", n=32, level=8).eval(PROBE), solve(sc, "fd", n=32, level=9).eval(PROBE)
    c = solve(sc, "collocation", tol=1e-10).eval(PROBE)
    for k in ("p", "u"):
        extrap = (4 * b[k] - a[k]) / 3
        fd_est = np.max(np.abs(b[k] - a[k])) / 3
        assert np.max(np.abs(c[k] - extrap)) <= fd_est


@pytest.mark.parametrize("Lp", [1e4, 1e6])
@pytest.mark.parametrize("G", [0.0, pytest.param(1e-8, marks=pytest.mark.slow), 1e8, math.inf])
def test_collocation_stiff_cases_cross_checked_with_fd(Lp, G):
    sc = named_scene("fig3", Lp_damaged=Lp, gamma=G, Y=3.0)
    try:
        c = solve(sc, "collocation", tol=1e-8)
    except ConvergenceError as exc:       # allowed: a loud failure with a reason
        assert "collocation" in str(exc) and len(str(exc).splitlines()) == 1
        if G == 1e-8:
            pytest.xfail(f"known limitation, fails loudly: {exc}")
        raise
    f = solve(sc, "fd", tol=1e-7)
    g, h = c.eval(PROBE), f.eval(PROBE)
    for k in ("p", "u"):
        assert np.max(np.abs(g[k] - h[k])) <= 3 * f.error_estimate[k] + 3 * c.error_estimate[k] + 1e-13


def test_collocation_refuses_dynamic():
    with pytest.raises(Unsupported, match="cannot serve"):
        solve(named_scene("fig5"), "collocation")


def test_fixed_mesh_is_verified_and_nested():
    sc = named_scene("fig3")
    s = solve(sc, "collocation", n=16)
    assert s.diagnostics["collocation_defect"] < 1e-8 and s.resolution["nodes_per_layer"] == 17
    s2 = solve(sc, "collocation", n=16, level=1)
    assert s2.resolution["nodes_per_layer"] == 33 and np.all(np.isin(np.round(s.R, 12), np.round(s2.R, 12)))
