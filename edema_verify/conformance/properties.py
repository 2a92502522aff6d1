"""Physical properties every steady backend must show, as plain functions of (backend, scene).

Each raises AssertionError (with the numbers) on a violation and returns None when the
property holds; a loud ConvergenceError is the backend's honest answer and is left to
the caller. The project's hypothesis suites (tests/test_properties.py) and the
conformance kit call the same functions, over scenes from :func:`scenes` (a
hypothesis strategy) or :data:`SAMPLE` (a fixed set, for the kit without hypothesis).
"""
from __future__ import annotations

import math

import numpy as np

from ..scene import Scene

__all__ = ["bounds_regularity_balance", "zero_permeability", "decreasing_lp_monotone", "small_strain_limit",
           "agrees_with_reference", "PROPERTIES", "SAMPLE", "scenes"]


def bounds_regularity_balance(solve, sc):
    """0 ≤ p ≤ Ȳ at the nodes, J > 0 (finite strain), p′(0) = 0 and f′(0) = f/R at the centre,
    and the capillary inflow equals the outflow through R = 1 (to 1e-4)."""
    sol = solve(sc, tol=1e-7)
    Y = max(sc.Y, 1e-300)
    slack = 1e-9 * Y
    over, under = float(np.max(sol.p)) - sc.Y, -float(np.min(sol.p))
    assert over <= slack, f"max p − Ȳ = {over:.1e} > 1e-9 Ȳ = {slack:.1e} (Ȳ = {sc.Y:g}, at R = {sol.R[np.argmax(sol.p)]:.4g})"
    assert under <= slack, f"min p = {-under:.1e} < −1e-9 Ȳ = {-slack:.1e} (Ȳ = {sc.Y:g}, at R = {sol.R[np.argmin(sol.p)]:.4g})"
    if sc.kinematics == "finite":
        J = sol.fields(sol.R)["J"]
        assert np.all(J > 0), f"min J = {np.min(J):.3e} ≤ 0 (at R = {sol.R[np.argmin(J)]:.4g})"
    c = sol.eval(np.array([0.0, 1e-7]))
    dense = sol.eval(np.linspace(0, 1, 2001))
    dp_scale = np.max(np.abs(dense["dp"])) + 1e-9 * Y
    assert abs(c["dp"][0]) <= 1e-2 * dp_scale, \
        f"|p′(0)| = {abs(c['dp'][0]):.2e} > 1e-2 max|p′| = {1e-2 * dp_scale:.2e} (p′(0) must be 0)"
    du_scale = np.max(np.abs(dense["du"])) + 1e-9 * Y
    gap = abs(c["u"][1] / 1e-7 - c["du"][0])
    assert gap <= 1e-3 * du_scale, \
        f"|u(1e-7)/1e-7 − u′(0)| = {gap:.2e} > 1e-3 max|u′| = {1e-3 * du_scale:.2e} (f′(0) must equal f/R)"
    b = sol.balance()
    assert b["mismatch"] <= 1e-4, \
        f"balance mismatch {b['mismatch']:.2e} > 1e-4 (inflow {b['inflow']:.6e}, outflow {b['outflow']:.6e})"


def zero_permeability(solve, sc):
    """Lp̄ = 0 everywhere: no fluid enters, the tissue stays undeformed."""
    sc = sc.replace(Lp=tuple(0.0 for _ in sc.Lp), gamma=sc.gamma if sc.gamma > 0 else 1.0)
    sol = solve(sc, n=40)
    mp, mu = float(np.max(np.abs(sol.p))), float(np.max(np.abs(sol.u)))
    assert mp <= 1e-12 and mu <= 1e-12, f"max |p| = {mp:.2e}, max |u| = {mu:.2e} at Lp̄ = 0 (limit 1e-12 each)"


def decreasing_lp_monotone(solve, sc):
    """Lp̄ decreasing outwards: p decreases outwards (at the backend's nodes)."""
    sc = sc.replace(Lp=tuple(sorted(sc.Lp, reverse=True)), gamma=sc.gamma if sc.gamma > 0 else 1.0)
    sol = solve(sc, tol=1e-7)
    rise = float(np.max(np.diff(sol.p))) if sol.p.size > 1 else 0.0
    limit = 1e-9 * max(sc.Y, 1e-300)
    assert rise <= limit, f"p rises outwards by {rise:.2e} > 1e-9 Ȳ = {limit:.1e} (Lp̄ decreasing outwards)"


def small_strain_limit(solve, sc):
    """Finite − small strain is O(Ȳ²): halving Ȳ quarters it (finite-strain backends, at their
    default resolution)."""
    sc = sc.replace(gamma=sc.gamma if sc.gamma > 0 else 1.0, kinematics="finite")
    d = []
    for Y in (2e-3, 1e-3):              # one fixed grid: its discretisation error must not differ between loads
        a = solve(sc.replace(Y=Y))
        b = solve(sc.replace(Y=Y, kinematics="small"))
        R = np.linspace(0, 1, 401)
        d.append(max(np.max(np.abs(a.eval(R)[k] - b.eval(R)[k])) for k in ("u", "p")))
    if d[1] <= 1e-13:
        return
    assert 3.5 < d[0] / d[1] < 4.5, (f"(finite − small) at Ȳ = 2e-3 over Ȳ = 1e-3: ratio {d[0] / d[1]:.3g} outside "
                                     f"(3.5, 4.5) (differences {d[0]:.3e}, {d[1]:.3e}; O(Ȳ²) gives 4)")


def agrees_with_reference(solve, sc):
    """Every reported quantity within 3× the backend's own estimate (plus the reference's) of an
    independent answer: the exact solution in small strain, spectral at tol 1e-9 otherwise."""
    from ..api import solve as solve_with
    from ..exact import ExactSmallStrain
    from ..quantities import estimated, relative_differences, steady_quantities
    sol = solve(sc, tol=1e-6)
    R = np.linspace(0, 1, 2001)
    if sc.kinematics == "small":
        ex = ExactSmallStrain(sc)
        ref, unc = ex.solution(), ex.uncertainty(R)
    else:
        ref = solve_with(sc, "spectral", tol=1e-9)
        unc = estimated(ref.error_estimate)
    d = relative_differences(steady_quantities(sol, R), steady_quantities(ref, R))
    limit = {k: 3 * sol.error_estimate[k] + unc.get(k, 0.0) + 1e-10 for k in d}
    bad = [k for k, v in d.items() if v > limit[k]]
    assert not bad, "outside its estimate: " + ", ".join(
        f"{k} off by {d[k]:.2e} > {limit[k]:.2e} (3 × estimate {sol.error_estimate[k]:.2e} + reference "
        f"{unc.get(k, 0.0):.1e} + 1e-10)" for k in bad)


#: name -> (function, kinematics it needs: None = any the backend serves)
PROPERTIES = {"bounds_regularity_balance": (bounds_regularity_balance, None),
              "zero_permeability": (zero_permeability, None),
              "decreasing_lp_monotone": (decreasing_lp_monotone, None),
              "small_strain_limit": (small_strain_limit, "finite"),
              "agrees_with_reference": (agrees_with_reference, None)}

#: a fixed, varied sample of valid scenes (layers, stiff Lp̄, Γ̄ from 0 to ∞, soft and stiff tissue)
SAMPLE = [
    Scene(kinematics="finite", edges=(0.2,), Lp=(10.0, 0.1), Y=1.0, gamma=1.0),
    Scene(kinematics="finite", edges=(0.3, 0.7), Lp=(1e3, 1.0, 1e-2), Y=0.5, gamma=math.inf, lam=1.0, mu=0.5),
    Scene(kinematics="finite", edges=(), Lp=(1e4,), Y=0.8, gamma=0.0, lam=0.0, mu=1.0),
    Scene(kinematics="small", edges=(0.5,), Lp=(1e-3, 1e2), Y=3.0, gamma=1e-4),
    Scene(kinematics="small", edges=(0.1,), Lp=(1e5, 0.3), Y=1.0, gamma=1e6, lam=2.0, mu=0.1),
    Scene(kinematics="small", edges=(), Lp=(2.0,), Y=10.0, gamma=math.inf),
]


def scenes(kinematics=None):
    """A hypothesis strategy of valid steady scenes (1–3 layers, Lp̄ 1e-4…1e6, Γ̄ 0…∞)."""
    from hypothesis import strategies as st
    log_lp = st.floats(-4, 6).map(lambda e: 10.0 ** e)
    gammas = st.one_of(st.sampled_from([0.0, math.inf]), st.floats(-6, 8).map(lambda e: 10.0 ** e))

    @st.composite
    def draw_scene(draw):
        nl = draw(st.integers(1, 3))
        edges = sorted(draw(st.lists(st.floats(0.05, 0.95), min_size=nl - 1, max_size=nl - 1, unique=True)))
        if any(b - a < 0.05 for a, b in zip(edges, edges[1:])):
            edges = edges[:1]
        Lp = tuple(draw(log_lp) for _ in range(len(edges) + 1))
        kin = kinematics or draw(st.sampled_from(["finite", "small"]))
        mu = draw(st.floats(0.1, 1.0))
        lam = draw(st.floats(0.0, 2.0))
        # finite strain: loads up to Ȳ = λ̄ + 2μ̄ (beyond, very soft tissue may lose its solution)
        Y = draw(st.floats(0.0, (lam + 2 * mu) if kin == "finite" else 10.0))
        return Scene(kinematics=kin, edges=tuple(edges), Lp=Lp, Y=Y, gamma=draw(gammas), lam=lam, mu=mu)
    return draw_scene()
