"""Physical properties over random valid scenes (hypothesis), and validation of invalid ones.

Profiles: ``ci`` (default: bounded, derandomized) and ``dev`` (longer), chosen by
the environment variable EDEMA_HYPOTHESIS_PROFILE.
"""
import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from edema_verify.api import solve
from edema_verify.exact import ExactSmallStrain
from edema_verify.scene import Scene, ValidationError

settings.register_profile("ci", max_examples=20, derandomize=True, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("EDEMA_HYPOTHESIS_PROFILE", "ci"))

pytestmark = pytest.mark.properties

log_lp = st.floats(-4, 6).map(lambda e: 10.0 ** e)
gammas = st.one_of(st.sampled_from([0.0, math.inf]), st.floats(-6, 8).map(lambda e: 10.0 ** e))


@st.composite
def scenes(draw, kinematics=None):
    nl = draw(st.integers(1, 3))
    edges = sorted(draw(st.lists(st.floats(0.05, 0.95), min_size=nl - 1, max_size=nl - 1, unique=True)))
    if any(b - a < 0.05 for a, b in zip(edges, edges[1:])):
        edges = edges[:1]
    Lp = tuple(draw(log_lp) for _ in range(len(edges) + 1))
    kin = kinematics or draw(st.sampled_from(["finite", "small"]))
    mu = draw(st.floats(0.1, 1.0))
    lam = draw(st.floats(0.0, 2.0))
    # finite strain: loads up to Ȳ = λ̄ + 2μ̄ (beyond, very soft tissue may lose its solution;
    # there the solver must fail loudly, which tests/test_fd.py checks separately)
    Y = draw(st.floats(0.0, (lam + 2 * mu) if kin == "finite" else 10.0))
    return Scene(kinematics=kin, edges=tuple(edges), Lp=Lp, Y=Y, gamma=draw(gammas), lam=lam, mu=mu)


@given(scenes())
def test_pressure_between_zero_and_Y(sc):
    # nodal values: the discrete solution itself (a cubic interpolant may overshoot an
    # unresolved boundary layer between nodes)
    sol = solve(sc, "fd", n=200)
    p = sol.p
    assert np.all(p <= sc.Y * (1 + 1e-12) + 1e-14) and np.all(p >= -1e-12 * max(sc.Y, 1e-300) - 1e-14)
    if sc.kinematics == "finite":          # the linear model can give J ≤ 0 under large loads
        assert np.all(sol.fields(sol.R)["J"] > 0)


@given(scenes(kinematics="small"))
def test_fd_agrees_with_exact_small_strain(sc):
    sol = solve(sc, "fd", tol=1e-5)
    e, g = ExactSmallStrain(sc).eval(np.linspace(0, 1, 2001)), sol.eval(np.linspace(0, 1, 2001))
    for k in ("p", "u"):
        assert np.max(np.abs(g[k] - e[k])) <= 3 * sol.error_estimate[k] + 1e-12 * max(sc.Y, 1e-300)


@given(scenes(kinematics="small"))
def test_outflow_decreases_boundary_pressure(sc):
    ps = [ExactSmallStrain(sc.replace(gamma=g)).eval(np.array([1.0]))["p"][0] for g in (0.1, 1.0, 10.0, math.inf)]
    assert all(a >= b - 1e-14 for a, b in zip(ps, ps[1:])) and abs(ps[-1]) < 1e-14


@given(scenes())
def test_no_drainage_gives_uniform_pressure_and_no_deformation(sc):
    sol = solve(sc.replace(gamma=0.0), "fd", n=100)
    assert np.max(np.abs(sol.p - sc.Y)) <= 1e-12 * max(1.0, sc.Y)
    assert np.max(np.abs(sol.u)) <= 1e-12 * max(1.0, sc.Y)


@given(st.one_of(
    st.fixed_dictionaries({"gamma": st.floats(max_value=-1e-300, allow_infinity=True, allow_nan=False)}),
    st.fixed_dictionaries({"mu": st.floats(max_value=0.0, allow_nan=False)}),
    st.fixed_dictionaries({"Lp": st.tuples(st.floats(max_value=-1e-300, allow_nan=False))}),
    st.fixed_dictionaries({"Y": st.just(float("nan"))}),
    st.fixed_dictionaries({"edges": st.tuples(st.one_of(st.floats(max_value=0.0), st.floats(min_value=1.0))),
                           "Lp": st.just((1.0, 1.0))}),
    st.fixed_dictionaries({"lam": st.floats(max_value=-0.2, allow_infinity=False, allow_nan=False),
                           "mu": st.just(0.25)}),
))
def test_invalid_scenes_are_rejected(kw):
    with pytest.raises(ValidationError):
        Scene(**kw)


# ---- every backend ----------------------------------------------------------------
PROFILE = os.environ.get("EDEMA_HYPOTHESIS_PROFILE", "ci")
FEW = 8 if PROFILE == "ci" else 100                 # examples for the multi-backend properties
STEADY = ["fd", "fem", "spectral", "collocation"]


def solved(sc, backend, tol):
    """A verified solution, or None when the backend failed loudly (an allowed outcome
    for collocation on stiff scenes; fd, fem and spectral must solve every case here)."""
    from edema_verify.newton import ConvergenceError
    try:
        return solve(sc, backend, tol=tol, **({"time_budget": 5.0} if backend == "collocation" else {}))
    except ConvergenceError:
        if backend != "collocation":
            raise
        return None


@pytest.mark.parametrize("backend", STEADY)
@settings(max_examples=FEW)
@given(sc=scenes())
def test_bounds_regularity_and_global_balance(backend, sc):
    """0 ≤ p ≤ Ȳ at the nodes, J > 0 (finite strain), p′(0) = 0 and f′(0) = f/R at the
    centre, and the capillary inflow equals the outflow through R = 1."""
    sol = solved(sc, backend, 1e-7)
    if sol is None:
        return
    Y = max(sc.Y, 1e-300)
    assert np.all(sol.p <= sc.Y + 1e-9 * Y) and np.all(sol.p >= -1e-9 * Y)
    if sc.kinematics == "finite":
        assert np.all(sol.fields(sol.R)["J"] > 0)
    c = sol.eval(np.array([0.0, 1e-7]))
    dp_scale = np.max(np.abs(sol.eval(np.linspace(0, 1, 2001))["dp"])) + 1e-9 * Y
    assert abs(c["dp"][0]) <= 1e-2 * dp_scale
    du_scale = np.max(np.abs(sol.eval(np.linspace(0, 1, 2001))["du"])) + 1e-9 * Y
    assert abs(c["u"][1] / 1e-7 - c["du"][0]) <= 1e-3 * du_scale
    assert sol.balance()["mismatch"] <= 1e-4


@pytest.mark.parametrize("backend", ["fd", "fem", "spectral"])
@settings(max_examples=FEW)
@given(sc=scenes())
def test_zero_permeability_leaves_tissue_undeformed(backend, sc):
    sc = sc.replace(Lp=tuple(0.0 for _ in sc.Lp), gamma=sc.gamma if sc.gamma > 0 else 1.0)
    sol = solve(sc, backend, n=40)
    assert np.max(np.abs(sol.p)) <= 1e-12 and np.max(np.abs(sol.u)) <= 1e-12


@st.composite
def decreasing_lp_scenes(draw):
    sc = draw(scenes())
    return sc.replace(Lp=tuple(sorted(sc.Lp, reverse=True)), gamma=sc.gamma if sc.gamma > 0 else 1.0)


@pytest.mark.parametrize("backend", ["fd", "spectral"])
@settings(max_examples=FEW)
@given(sc=decreasing_lp_scenes())
def test_pressure_decreases_outwards_for_decreasing_lp(backend, sc):
    sol = solve(sc, backend, tol=1e-7)
    R = np.linspace(0, 1, 2001)
    p = sol.eval(R)["p"] if backend == "spectral" else sol.p     # fd: its own nodal values
    assert np.all(np.diff(p) <= 1e-9 * max(sc.Y, 1e-300))


@pytest.mark.parametrize("backend", ["fd", "spectral"])
@settings(max_examples=FEW)
@given(sc=scenes(kinematics="finite"))
def test_finite_strain_tends_to_small_strain_quadratically(backend, sc):
    """Solutions scale with Ȳ; finite − small strain is O(Ȳ²): halving Ȳ quarters it."""
    sc = sc.replace(gamma=sc.gamma if sc.gamma > 0 else 1.0)
    d = []
    for Y in (2e-3, 1e-3):
        kw = dict(n=200) if backend == "fd" else dict(n=48)
        a = solve(sc.replace(Y=Y), backend, **kw)
        b = solve(sc.replace(Y=Y, kinematics="small"), backend, **kw)
        R = np.asarray(a.R)
        d.append(max(np.max(np.abs(a.eval(R)[k] - b.eval(R)[k])) for k in ("u", "p")))
    if d[1] <= 1e-13:            # no deformation at all (e.g. p ≡ Ȳ): nothing to compare
        return
    assert 3.6 < d[0] / d[1] < 4.4, d


@settings(max_examples=FEW)
@given(H=st.floats(1e-3, 1e-1), K=st.floats(-16, -12).map(lambda e: 10.0 ** e), mu=st.floats(1e2, 1e4),
       nu=st.floats(0.0, 0.45), Yr=st.floats(0.05, 1.0), lp=st.floats(-3, 3).map(lambda e: 10.0 ** e),
       g=st.floats(-2, 2).map(lambda e: 10.0 ** e), rd=st.floats(0.1, 0.9),
       a=st.floats(0.1, 10.0), b=st.floats(0.1, 10.0), c=st.floats(0.1, 10.0))
def test_dimensional_scaling_invariance(H, K, mu, nu, Yr, lp, g, rd, a, b, c):
    """Lengths × a, stresses × b, K × c (and Lp × c/a², Γ × c/a) keep every dimensionless
    group, hence the dimensionless solution."""
    from edema_verify.scene import from_dimensional
    lam = 2 * mu * nu / (1 - 2 * nu)
    P = lam + 2 * mu
    base = dict(H=H, K=K, mu_s=mu, lam_s=lam, Y=Yr * P, Lp=(lp * K / H ** 2, 0.1 * K / H ** 2),
                Gamma=g * K / H, R_damage=(rd * H,))
    s1, _ = from_dimensional(**base)
    s2, _ = from_dimensional(H=a * H, K=c * K, mu_s=b * mu, lam_s=b * lam, Y=b * Yr * P,
                             Lp=tuple(v * c / a ** 2 for v in base["Lp"]), Gamma=g * K / H * c / a,
                             R_damage=(rd * H * a,))
    for k in ("Lp", "Y", "gamma", "lam", "mu", "edges"):
        np.testing.assert_allclose(getattr(s1, k), getattr(s2, k), rtol=1e-12)
    u1, u2 = solve(s1, "spectral", n=32), solve(s2, "spectral", n=32)
    R = np.linspace(0, 1, 101)
    for k in ("p", "u"):
        assert np.max(np.abs(u1.eval(R)[k] - u2.eval(R)[k])) <= 1e-9 * max(1.0, np.max(np.abs(u1.eval(R)[k])))


@settings(max_examples=FEW)
@given(sc=scenes())
def test_backends_agree_within_their_estimates(sc):
    """fd, fem and collocation at tol 1e-6 against spectral at tol 1e-9 (an independent
    method): every reported quantity within 3× the backend's own estimate of it plus the
    reference's."""
    from edema_verify.quantities import relative_differences, steady_quantities
    ref = solve(sc, "spectral", tol=1e-9)      # (1e-10 is below spectral's rounding for u ≡ 0 at Γ̄ = 0)
    R = np.linspace(0, 1, 2001)
    r = steady_quantities(ref, R)
    for backend in ("fd", "fem", "collocation"):
        sol = solved(sc, backend, 1e-6)
        if sol is None:
            continue
        d = relative_differences(steady_quantities(sol, R), r)
        for k, v in d.items():            # every reported quantity, against its own estimate
            allowed = 3 * sol.error_estimate[k] + ref.error_estimate[k] + 1e-10
            assert v <= allowed, (backend, k, v, sol.error_estimate[k])
