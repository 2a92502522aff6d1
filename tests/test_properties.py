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
