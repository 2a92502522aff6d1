"""The conformance checks. Each takes a Backend and returns a one-line report of what it
verified, raises :class:`CheckFailed` (or AssertionError) with a one-line reason, or
:class:`NotApplicable` when the backend's ``serves`` excludes what the check needs
(the only way a check is skipped)."""
from __future__ import annotations

import math
import time

import numpy as np

from ..errors import ConvergenceError, Unsupported, ValidationError

__all__ = ["CHECKS", "CheckFailed", "NotApplicable"]


class CheckFailed(AssertionError):
    """A conformance check failed; the message is the one-line reason."""


class NotApplicable(Exception):
    """The check needs something the backend does not declare in ``serves``."""


def _need(be, *pairs):
    if not any(p in be.serves for p in pairs):
        raise NotApplicable(f"serves none of {', '.join(f'{r} {k}' for k, r in pairs)}")


def _fail(msg):
    raise CheckFailed(" ".join(str(msg).split())[:300])


def rejects_bad_input(be, quick=True):
    """Bad resolutions, tolerances and unknown options are refused with a ValidationError."""
    from ..scene import named_scene
    key = next(iter(sorted(be.serves)))
    sc = named_scene("fig3" if key[1] == "steady" else "fig5", kinematics=key[0])
    bad = [dict(n=0), dict(n=-3), dict(n=2.5), dict(tol=0.0), dict(tol=-1e-6), dict(tol=float("nan")),
           dict(tol=float("inf")), dict(n=10, tol=1e-6), dict(n=10, not_an_option=1)]
    for kw in bad:
        try:
            be.solve(sc, **kw)
        except ValidationError:
            continue
        except Exception as exc:
            _fail(f"solve(**{kw}) raised {type(exc).__name__} instead of ValidationError: {exc}")
        _fail(f"solve(**{kw}) was accepted")
    return f"{len(bad)} bad calls refused with ValidationError"


def honours_serves(be, quick=True):
    """A scene outside ``serves`` is refused with Unsupported, never mis-solved; one inside is solved."""
    from ..scene import named_scene
    if not be.serves:
        _fail("the backend serves nothing")
    refused = 0
    for kin in ("finite", "small"):
        for regime in ("steady", "dynamic"):
            sc = named_scene("fig3" if regime == "steady" else "fig5", kinematics=kin).replace(regime=regime,
                                                                                              t_end=1.0)
            served = (kin, regime) in be.serves
            try:
                be.solve(sc, n=be.dynamic_n if regime == "dynamic" else be.default_n)
            except Unsupported:
                if served:
                    _fail(f"refused {regime} {kin}-strain, which it declares in serves")
                refused += 1
                continue
            except ConvergenceError as exc:
                if not served:
                    _fail(f"tried {regime} {kin}-strain, which it does not serve (ConvergenceError: {exc})")
                continue
            if not served:
                _fail(f"returned an answer for {regime} {kin}-strain, which it does not declare in serves")
    return f"serves {len(be.serves)} pair(s), refused the other {refused}"


def exact_small_strain(be, quick=True):
    """On the closed-form small-strain solution (fig3 and a stiff layered scene), at tol 1e-5 and
    1e-7: every reported quantity is within its certified estimate, and the estimates are ≤ tol."""
    _need(be, ("small", "steady"))
    from ..benchmarks import true_errors
    from ..exact import exact_solution
    from ..scene import Scene, named_scene
    scenes = [named_scene("fig3", kinematics="small", gamma=g) for g in (0.01, 1.0, math.inf)]
    scenes.append(Scene(kinematics="small", edges=(0.3,), Lp=(1e4, 0.5), Y=2.0, gamma=3.0))
    worst_eff = math.inf
    for sc in scenes[:2] if quick else scenes:
        ref = exact_solution(sc)
        for tol in (1e-5, 1e-7):
            try:
                sol = be.solve(sc, tol=tol)
            except ConvergenceError as exc:
                _fail(f"tol {tol:g} on a smooth small-strain scene (Γ̄ = {sc.gamma:g}) failed: {exc}")
            est = sol.error_estimate
            if not est or est.get("relative", math.inf) > tol:
                _fail(f"tol {tol:g}: error_estimate {est and est.get('relative')} does not meet tol")
            true = true_errors(sol, ref, sc)
            for k, v in true.items():
                if v > est.get(k, est["relative"]) + 1e-10:      # (1e-10: rounding of derivatives at piece ends)
                    _fail(f"Γ̄ = {sc.gamma:g}, tol {tol:g}: {k} is off by {v:.2e}, its estimate says {est.get(k):.2e}")
                if v > 1e-11:
                    worst_eff = min(worst_eff, est.get(k, est["relative"]) / v)
    return f"every quantity within its estimate (least effectivity {worst_eff:.2g})"


def _convergence(be, dynamic):
    from ..manufactured import cases
    from ..studies import convergence_study, order_matches, order_text, supported_pairs
    names = set(cases.dynamic_names() if dynamic else cases.names())
    pairs = [(b, c) for b, c in supported_pairs([be]) if c in names]
    if not pairs:
        raise NotApplicable("no manufactured case of a kinematics/regime it serves")
    notes = []
    for _, case in pairs:
        st = convergence_study(be, case)
        if st.kind == "exponential":
            for key, errs in st.errors.items():
                use = st.used[key]
                if len(use) < 4 or min(errs) > 1e-10 or st.orders[key] is None or st.orders[key] < 0.3:
                    _fail(f"{case} {key}: not exponential (errors {['%.1e' % e for e in errs]})")
            notes.append(f"{case}: exponential")
            continue
        checked = 0
        for (fld, norm), order in st.orders.items():
            expected = st.expected_order(fld, norm)
            if expected is None:
                continue
            checked += 1
            if order is None or len(st.used[(fld, norm)]) < 4:
                _fail(f"{case}: {fld} {norm}: too few asymptotic refinements (errors "
                      f"{['%.1e' % e for e in st.errors[(fld, norm)]]})")
            if not order_matches(order, expected):
                _fail(f"{case}: {fld} {norm} order {order:.2f}, declared {order_text(expected)}")
        if not checked:
            _fail(f"{case}: the backend declares no orders to check (orders = {be.orders})")
        notes.append(f"{case} ok")
    return "; ".join(notes)


def manufactured_convergence(be, quick=True):
    """Steady manufactured cases: the observed orders match the declared ``orders`` within ±0.15
    over ≥ 4 asymptotic refinements (exponential methods: geometric decay to 1e-10)."""
    _need(be, ("small", "steady"), ("finite", "steady"))
    return _convergence(be, dynamic=False)


def dynamic_convergence(be, quick=True):
    """Dynamic manufactured cases: observed orders match ``dynamic_orders``."""
    _need(be, ("small", "dynamic"))
    return _convergence(be, dynamic=True)


def dynamic_against_laplace(be, quick=True):
    """fig5 (Lp̄ = 1, Γ̄ = ∞) at --tol 1e-4 against the Laplace-space reference: the centre values
    and t_ss within the certified estimates (never optimistic by more than ×3)."""
    _need(be, ("small", "dynamic"))
    from ..benchmarks import dynamic_certification
    rows = dynamic_certification([be], (1e-4,), Lp=1.0)
    if not rows:
        _fail("no row")
    r = rows[0]
    if "failed" in r:
        _fail(f"--tol 1e-4 failed: {r['failed']}")
    if r["p0_error"] > 3 * r["p_estimate"] or r["e0_error"] > 3 * r["J_estimate"] or \
            (r["t_ss_estimate"] is not None and r["t_ss_error"] > 3 * r["t_ss_estimate"]):
        _fail(f"optimistic: p {r['p0_error']:.1e} vs {r['p_estimate']:.1e}, e(0,t) {r['e0_error']:.1e} vs "
              f"{r['J_estimate']:.1e}, t_ss {r['t_ss_error']:.1e} vs {r['t_ss_estimate']}")
    return f"p, e(0,t), t_ss within their estimates (t_ss effectivity {r['t_ss_effectivity']:.2g})"


def properties(be, quick=True):
    """The physical properties (edema_verify.conformance.properties) over a fixed sample of
    scenes (quick) or hypothesis-drawn ones: bounds, regularity, balance, Lp̄ = 0, monotone p,
    the small-strain limit, agreement with an independent answer."""
    _need(be, ("small", "steady"), ("finite", "steady"))
    from .properties import PROPERTIES, SAMPLE
    solve = lambda sc, **kw: be.solve(sc, **kw)
    ran, loud = 0, 0
    for name, (fn, kin) in PROPERTIES.items():
        if kin is not None and (kin, "steady") not in be.serves:
            continue
        sample = [sc for sc in SAMPLE if (sc.kinematics, "steady") in be.serves]
        for sc in sample[:3] if quick else sample:
            try:
                fn(solve, sc)
                ran += 1
            except ConvergenceError:
                loud += 1
            except AssertionError as exc:
                _fail(f"{name} on {sc.params()}: {exc}")
    if ran == 0:
        _fail("no property could be checked (every solve failed loudly)")
    return f"{ran} property checks held ({loud} loud failures)"


def stiff_sweep(be, quick=True):
    """The stiff/extreme grid (Lp̄ to 1e6, Γ̄ 0…∞, Ȳ to 30, thin layers): every verified answer
    within max(10 tol, 3 × its own estimate) of the best independent answer in every quantity
    (no silent wrong answer); loud failures are allowed and counted."""
    _need(be, ("small", "steady"), ("finite", "steady"))
    from ..stress import run_stress, summarise
    kins = [k for k in ("finite", "small") if (k, "steady") in be.serves]
    rows = run_stress(None, quick=quick, backends=[be], kinematics=kins if quick else None)
    rows = [r for r in rows if r["outcome"] != "unsupported"]
    d = summarise(rows)[be.name]
    if d["silent wrong"]:
        bad = [r for r in rows if r.get("wrong")][:3]
        _fail(f"{d['silent wrong']} silent wrong answer(s), e.g. " + "; ".join(
            f"Lp̄ {r['Lp_damaged']:g}, Γ̄ {r['gamma']}, Ȳ {r['Y']:g}: {r['worst_quantity']} off by {r['error']:.1e}"
            for r in bad))
    if d["verified"] == 0:
        _fail("no case verified")
    return f"{d['verified']} verified, {d['failed loudly']} failed loudly, 0 silent wrong of {len(rows)}"


def agrees_with_spectral(be, quick=True):
    """fig3 (finite and small strain, Γ̄ = 0.01, 1, ∞) at tol 1e-7: every reported quantity within
    the backend's estimate plus spectral's (tol 1e-10) of the spectral answer."""
    _need(be, ("small", "steady"), ("finite", "steady"))
    from ..api import solve
    from ..quantities import estimated, relative_differences, steady_quantities
    from ..scene import named_scene
    n = 0
    for kin in ("finite", "small"):
        if (kin, "steady") not in be.serves:
            continue
        for g in ((1.0,) if quick else (0.01, 1.0, math.inf)):
            sc = named_scene("fig3", kinematics=kin, gamma=g)
            ref = solve(sc, "spectral", tol=1e-10)
            try:
                sol = be.solve(sc, tol=1e-7)
            except ConvergenceError as exc:
                _fail(f"fig3 {kin} Γ̄ = {g:g}: tol 1e-7 failed: {exc}")
            P = np.unique(np.concatenate([np.linspace(0, 1, 2001), ref.R]))
            d = relative_differences(steady_quantities(sol, P), steady_quantities(ref, P))
            ue = estimated(ref.error_estimate)
            for k, v in d.items():
                if v > sol.error_estimate[k] + ue.get(k, 0.0) + 1e-10:
                    _fail(f"fig3 {kin} Γ̄ = {g:g}: {k} differs from spectral by {v:.2e}, estimate {sol.error_estimate[k]:.2e}")
            n += 1
    return f"{n} scene(s): every quantity within its estimate of spectral"


#: check name -> function, in the order they run
CHECKS = {f.__name__: f for f in (rejects_bad_input, honours_serves, exact_small_strain, manufactured_convergence,
                                  dynamic_convergence, dynamic_against_laplace, properties, stiff_sweep,
                                  agrees_with_spectral)}
