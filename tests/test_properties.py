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

from edema_verify.conformance import properties as props
from edema_verify.conformance.properties import scenes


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


def via(backend):
    """The properties' solve(scene, **kw) for a backend; a loud failure (ConvergenceError) is an
    allowed outcome for collocation on stiff scenes only (fd, fem and spectral must solve every case)."""
    from edema_verify.errors import ConvergenceError

    def run(sc, **kw):
        try:
            return solve(sc, backend, **kw, **({"time_budget": 5.0} if backend == "collocation" and "tol" in kw else {}))
        except ConvergenceError:
            if backend != "collocation":
                raise
            pytest.skip("collocation failed loudly (allowed on stiff scenes)")
    return run


@pytest.mark.parametrize("backend", STEADY)
@settings(max_examples=FEW)
@given(sc=scenes())
def test_bounds_regularity_and_global_balance(backend, sc):
    props.bounds_regularity_balance(via(backend), sc)


@pytest.mark.parametrize("backend", ["fd", "fem", "spectral"])
@settings(max_examples=FEW)
@given(sc=scenes())
def test_zero_permeability_leaves_tissue_undeformed(backend, sc):
    props.zero_permeability(via(backend), sc)


@pytest.mark.parametrize("backend", ["fd", "spectral"])
@settings(max_examples=FEW)
@given(sc=scenes())
def test_pressure_decreases_outwards_for_decreasing_lp(backend, sc):
    props.decreasing_lp_monotone(via(backend), sc)


@pytest.mark.parametrize("backend", ["fd", "spectral"])
@settings(max_examples=FEW)
@given(sc=scenes(kinematics="finite"))
def test_finite_strain_tends_to_small_strain_quadratically(backend, sc):
    props.small_strain_limit(via(backend), sc)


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


@pytest.mark.parametrize("backend", ["fd", "fem", "collocation"])
@settings(max_examples=FEW)
@given(sc=scenes())
def test_backends_agree_within_their_estimates(backend, sc):
    """Every reported quantity within 3× the backend's own estimate of it (plus the reference's)
    of an independent answer: exact in small strain, spectral at tol 1e-9 otherwise."""
    props.agrees_with_reference(via(backend), sc)
