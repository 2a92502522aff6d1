"""Derived fields (strains, J, compressive stresses) are as good as the primary ones where
it is hardest: at R = 0 (u/R → u′(0)), on both sides of an Lp interface, and at R = 1.

For every built-in backend, against the exact small-strain solution and against a
spectral reference in finite strain: the pointwise error of every derived field at
those points stays within 10× of that field's worst error over the interior at every
resolution, and that interior error falls at the backend's order (theory's orders,
stated here; mean rate over the last two doublings). Together: the hard points
converge at the full order. (Pointwise rates at a single point are not asserted:
the error of a derived field can cross zero there, e.g. fem P1's u′ changes sign just
right of the interface, which makes single-point rates erratic while the error stays
small.) The first wave's fem lost an order at the hard points: J, strains and
stresses at R = 0 were 350× worse than p."""
import numpy as np
import pytest

from edema_verify.api import solve
from edema_verify.exact import exact_solution
from edema_verify.norms import field_scale
from edema_verify.scene import named_scene

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")

DERIVED = ("J", "strain_r", "strain_t", "compressive_stress_r", "compressive_stress_t")
#: backend -> (resolutions, theory's order)
CASES = {"fd": ((100, 200, 400, 800), 2.0), "fem-p1": ((40, 80, 160, 320), 2.0), "fem": ((20, 40, 80, 160), 3.0),
         "collocation": ((32, 64, 128, 256), 4.0)}
POINTS = np.array([0.0, 0.2 - 1e-12, 0.2, 0.2 + 1e-12, 1.0])


def _pointwise(sol, ref, P):
    a, b = sol.fields(P), ref.fields(P)
    dense = ref.fields(np.linspace(0, 1, 2001))
    return {k: np.abs(a[k] - b[k]) / field_scale(dense[k], dense["p"]) for k in DERIVED + ("p", "u")}


@pytest.fixture(scope="module", params=["small", "finite"])
def reference(request):
    sc = named_scene("fig3", kinematics=request.param)
    ref = exact_solution(sc) if request.param == "small" else solve(sc, "spectral", n=64)
    return sc, ref


@pytest.mark.parametrize("backend", list(CASES))
def test_derived_fields_keep_the_order_at_the_hard_points(backend, reference):
    sc, ref = reference
    ns, order = CASES[backend]
    inside = np.linspace(0.01, 0.99, 981)
    hard, interior = [], []
    for n in ns:
        s = solve(sc, backend, n=n)
        hard.append(_pointwise(s, ref, POINTS))
        interior.append(_pointwise(s, ref, inside))
    for k in DERIVED:
        worst = np.array([max(np.max(d[k]), 1e-13) for d in interior])
        rate = np.log2(worst[-3] / worst[-1]) / 2.0
        assert rate >= order - 0.3, f"{backend}: {k}: interior max errors {worst}, mean rate {rate:.2f}"
        for i, n in enumerate(ns):
            assert np.max(hard[i][k]) <= 10 * worst[i], (backend, n, k, hard[i][k], worst[i])


def test_spectral_derived_fields_at_the_hard_points(reference):
    sc, ref = reference
    d = _pointwise(solve(sc, "spectral", n=40), ref, POINTS)
    for k in DERIVED:
        assert np.max(d[k]) <= 1e-10, (k, d[k])


def test_centre_regular_is_exact_for_odd_cubics_and_quiets_u_over_R():
    """u/R near R = 0 comes from (2u′(0) + u′(R))/3, exact for u = aR + bR³; every answer's
    strain_t then stays at strain_t(0) to rounding inside R ≤ 1e-7 (a quotient of the
    evaluated u by R had carried ~1e-10 of the strain at R ≈ 1e-7 for the spectral
    reference and the closed form; fd's and fem's discrete u′ varies at O(h²) there)."""
    from edema_verify import physics
    R = np.array([0.0, 1e-9, 1e-6, 5e-5, 2e-4])
    a, b = 0.05, -0.3
    u, du = a * R + b * R ** 3, a + 3 * b * R ** 2
    v = physics.centre_regular(R, u, du, a)
    inside = (R > 0) & (R < physics.CENTRE)
    assert np.allclose(v[inside] / R[inside], a + b * R[inside] ** 2, rtol=1e-15, atol=0)
    assert np.array_equal(v[~inside], u[~inside])
    from edema_verify.api import solve
    from edema_verify.scene import named_scene
    for s in (solve(named_scene("fig3"), "spectral", n=48),
              exact_solution(named_scene("fig3", kinematics="small", gamma=1.0))):
        F = s.fields(np.array([0.0, 1e-9, 1e-8, 3e-8, 1e-7]))       # b R² < 1e-14 here
        scale = np.max(np.abs(s.fields(np.linspace(0, 1, 201))["strain_t"]))
        assert np.max(np.abs(F["strain_t"] - F["strain_t"][0])) <= 1e-12 * scale, s.backend
