"""The conformance checks. Each takes a Backend and returns a one-line report of what it
verified, raises :class:`CheckFailed` (or AssertionError) with a one-line reason that
states the number that failed and the limit it failed against, or :class:`NotApplicable`
when the backend's ``serves`` excludes what the check needs (the only way a check is
skipped).

How a backend is solved follows its declarations (backends/base.py): a backend with
``adaptive = True`` is only ever asked for a tolerance (fixed resolutions become
:data:`ADAPTIVE_FIXED_TOL`), and its convergence is a tolerance sweep; one with
``forcing = False`` is measured against unforced truths instead of manufactured cases.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from ..errors import ConvergenceError, Unsupported, ValidationError

__all__ = ["CHECKS", "CheckFailed", "NotApplicable", "ADAPTIVE_TOLS", "ADAPTIVE_FIXED_TOL", "ADAPTIVE_SLOPE"]

#: the tolerance sweep of an adaptive backend's convergence checks (quick: every other one)
ADAPTIVE_TOLS = (1e-4, 1e-5, 1e-6, 1e-7, 1e-8)
#: the fitted slope of log(error) over log(tol) an adaptive backend must reach
ADAPTIVE_SLOPE = 0.5
#: what an adaptive backend is asked where others get a fixed resolution (the properties)
ADAPTIVE_FIXED_TOL = 1e-8
#: relative errors below this are rounding: they take no part in a slope or order fit
ROUNDING = 1e-12


class CheckFailed(AssertionError):
    """A conformance check failed; the message is the one-line reason."""


class NotApplicable(Exception):
    """The check needs something the backend does not declare in ``serves``."""


def _need(be, *pairs):
    if not any(p in be.serves for p in pairs):
        raise NotApplicable(f"serves none of {', '.join(f'{r} {k}' for k, r in pairs)}")


def _fail(msg):
    raise CheckFailed(" ".join(str(msg).split())[:300])


def _adaptive(be) -> bool:
    return bool(getattr(be, "adaptive", False))


def _fixed(be, sc, n):
    """A fixed-resolution answer, or (adaptive backends) the answer at ADAPTIVE_FIXED_TOL."""
    return be.solve(sc, tol=ADAPTIVE_FIXED_TOL) if _adaptive(be) else be.solve(sc, n=n)


def rejects_bad_input(be, quick=True):
    """Bad resolutions, tolerances and unknown options are refused with a ValidationError
    (an adaptive backend refuses every n)."""
    from ..scene import named_scene
    key = next(iter(sorted(be.serves)))
    sc = named_scene("fig3" if key[1] == "steady" else "fig5", kinematics=key[0])
    bad = [dict(n=0), dict(n=-3), dict(n=2.5), dict(tol=0.0), dict(tol=-1e-6), dict(tol=float("nan")),
           dict(tol=float("inf")), dict(n=10, tol=1e-6), dict(n=10, not_an_option=1),
           dict(tol=1e-6, not_an_option=1)]
    if _adaptive(be):
        bad.append(dict(n=10))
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
                if _adaptive(be):
                    be.solve(sc, tol=1e-4)
                else:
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
            rel = None if not est else est.get("relative")
            if rel is None or not rel <= tol:
                _fail(f"Γ̄ = {sc.gamma:g}: error_estimate relative = {rel} > tol {tol:g} (a --tol answer must "
                      f"meet its tol)")
            true = true_errors(sol, ref, sc)
            for k, v in true.items():
                e = est.get(k, est["relative"])
                if v > e + 1e-10:      # (1e-10: rounding of derivatives at piece ends)
                    _fail(f"Γ̄ = {sc.gamma:g}, tol {tol:g}: {k} off by {v:.2e} > its estimate {e:.2e} + 1e-10")
                if v > 1e-11:
                    worst_eff = min(worst_eff, e / v)
    return f"every quantity within its estimate (least effectivity {worst_eff:.2g})"


# ---- what the convergence checks measure against -----------------------------------------
@dataclass(frozen=True)
class Truth:
    """An unforced scene with an independent answer, for a backend with ``forcing = False``:
    ``exact(R)`` -> {"u", "du", "p", "dp"} (steady) or ``p(R, t)`` -> (nt, nR) (dynamic),
    ``uncertainty``: the truth's own relative error."""
    name: str
    scene: object
    exact: Optional[Callable] = None
    p: Optional[Callable] = None
    uncertainty: float = 0.0
    reference: object = None          # the truth as a Solution (steady), for every quantity


#: the points and times of the dynamic unforced truth (Talbot inversion per point)
LAPLACE_R = np.array([0.0, 0.3, 0.6, 0.9])
#: the unforced steady truth: one layer, Robin outflow (smooth, so the declared orders show over
#: the backend's own refinements; interfaces are the exact checks' business)
UNFORCED = dict(edges=(), Lp=(1.0,), Y=1.0, gamma=1.0, lam=0.5, mu=0.25)


def unforced_truths(be, dynamic, quick=True):
    """The truths of a backend that declines forcing, for the kinematics/regimes it serves: the
    closed form (small strain), spectral at N = 64 (finite strain), the Laplace-space p (dynamic)."""
    from ..scene import Scene, named_scene
    out = []
    if dynamic:
        if ("small", "dynamic") in be.serves:
            from ..exact import LaplaceReference
            ref = LaplaceReference(1.0)
            out.append(Truth("fig5 (Laplace-space p(R, t))", named_scene("fig5", t_end=1.0), p=ref.p,
                             uncertainty=1e-12))
        return out
    from ..benchmarks import reference
    for kin in ("small", "finite"):
        if (kin, "steady") not in be.serves:
            continue
        for g in ((1.0,) if quick or kin == "finite" else (1.0, math.inf)):
            sc = Scene(name="unforced", kinematics=kin, **{**UNFORCED, "gamma": g})
            ref, acc, what = reference(sc)
            out.append(Truth(f"one layer, {kin} strain, Γ̄ = {g:g} ({what.split(' (')[0]})", sc, exact=ref.eval,
                             uncertainty=acc, reference=ref))
    return out


def _manufactured(be, dynamic):
    from ..manufactured import cases
    if dynamic:
        return [cases.dynamic_case(n) for n in cases.dynamic_names()] if ("small", "dynamic") in be.serves else []
    return [cases.case(n) for n in cases.names() if (cases.case_kinematics(n), "steady") in be.serves]


def _ignores_forcing(be, case):
    """Fail if the answer to a manufactured case equals the answer without its forcing."""
    sc = case.scene
    try:
        if _adaptive(be):
            a, b = be.solve(sc, tol=1e-4), be.solve(sc.replace(forcing=None), tol=1e-4)
        else:
            n, level = _first_resolution(be, dynamic=sc.regime == "dynamic")
            kw = {"rtol": 1e-6} if sc.regime == "dynamic" else {}
            a = be.solve(sc, n=n, level=level, **kw)
            b = be.solve(sc.replace(forcing=None), n=n, level=level, **kw)
    except (ConvergenceError, Unsupported, ValidationError):
        return                                # the study itself will say what fails
    R = np.linspace(0.0, 1.0, 201)
    if sc.regime == "dynamic":
        from ..studies import DYNAMIC_TIMES
        ea, eb = a.eval(R, DYNAMIC_TIMES), b.eval(R, DYNAMIC_TIMES)
    else:
        ea, eb = a.eval(R), b.eval(R)
    scale = max(float(np.max(np.abs(ea["p"]))), float(np.max(np.abs(ea["u"]))), 1e-300)
    d = max(float(np.max(np.abs(ea[k] - eb[k]))) for k in ("p", "u"))
    if d <= 1e-12 * scale:
        _fail(f"{case.name}: the answer with the manufactured forcing equals the answer without it "
              f"(max difference {d:.1e} ≤ 1e-12 × {scale:.2g}): the backend ignores scene.forcing; apply "
              f"scene.terms (q, b, u_outer, p_outer; backends/base.py) or declare forcing = False")


def _first_resolution(be, dynamic):
    from ..studies import resolutions
    return resolutions(be, dynamic=dynamic)[0]


def _exact_solution(case):
    """A manufactured case's fields as a Solution (every reported quantity through the physics core)."""
    from ..solution import Solution
    from ..studies import PROBE
    R = np.unique(np.concatenate([PROBE, case.scene.bounds]))
    e = case.exact(R)
    return Solution(scene=case.scene, backend="exact", R=R, u=e["u"], p=e["p"], interpolant=case.exact,
                    message="manufactured")


def _order_failure(case, key, errs, order, expected, forced):
    from ..studies import order_text
    fld, norm = key
    hint = ""
    if errs[-1] > 0.25 * errs[0]:
        hint = (" — the error does not fall with refinement: " +
                ("are all of scene.terms applied (q, b, u_outer, p_outer)?" if forced else
                 "is the mesh fixed by (n, level) and the Newton converged?"))
    _fail(f"{case.name}: {fld} {norm} observed order {order:.2f}, declared {order_text(expected)} "
          f"(allowed ±0.15; errors {['%.1e' % e for e in errs]}){hint}")


def _refit(st, key, floor):
    """Drop the points of ``key`` whose error is within ``floor`` (the truth's own error) and refit."""
    from ..norms import fit_order
    use = [i for i in st.used[key] if st.errors[key][i] > floor]
    st.used[key] = use
    st.orders[key] = fit_order(np.asarray(st.h)[use], np.asarray(st.errors[key])[use]) if len(use) >= 4 else None


def _order_study(be, case):
    """Observed orders over the backend's refinements against a manufactured case or a steady Truth."""
    from ..norms import field_scale
    from ..studies import PROBE, convergence_study, order_matches
    st = convergence_study(be, case)
    forced = not isinstance(case, Truth)
    if st.kind == "exponential":
        for key, errs in st.errors.items():
            use, rate = st.used[key], st.orders[key]
            what = (f"{len(use)} points above rounding < 4" if len(use) < 4 else
                    f"smallest error {min(errs):.1e} > 1e-10" if min(errs) > 1e-10 else
                    f"rate {rate if rate is None else round(rate, 3)} < 0.3 decades/point"
                    if rate is None or rate < 0.3 else None)
            if what:
                _fail(f"{case.name} {key[0]} {key[1]}: not exponential: {what} (errors {['%.1e' % e for e in errs]})")
        return f"{case.name}: exponential"
    if isinstance(case, Truth) and case.uncertainty > 0:
        ex = case.exact(PROBE)
        for key in st.errors:
            _refit(st, key, 100 * case.uncertainty * field_scale(ex[key[0]], ex["p"]))
    checked = 0
    for (fld, norm), order in st.orders.items():
        expected = st.expected_order(fld, norm)
        if expected is None:
            continue
        checked += 1
        errs = st.errors[(fld, norm)]
        if order is None or len(st.used[(fld, norm)]) < 4:
            _fail(f"{case.name}: {fld} {norm}: {len(st.used[(fld, norm)])} asymptotic refinements < 4 needed "
                  f"(errors {['%.1e' % e for e in errs]}; a fixed-resolution solve must not adapt its mesh; an "
                  f"adaptive-only backend declares adaptive = True)")
        if not order_matches(order, expected):
            _order_failure(case, (fld, norm), errs, order, expected, forced)
    if not checked:
        _fail(f"{case.name}: the backend declares no orders to check (orders = {be.orders})")
    return f"{case.name} ok"


def _dynamic_truth_study(be, truth):
    """Without forcing, a dynamic order is measured by self-convergence: the max over the dense
    probe × DYNAMIC_TIMES of p_ℓ − p_ℓ₊₁ between successive levels, whose fitted order must match
    the declared max-norm (else L²) order of p; the finest level must then agree with the
    Laplace-space p at LAPLACE_R within 3× its Richardson error d/(2^order − 1) (+ 1e-10)."""
    from ..norms import fit_order
    from ..studies import DYNAMIC_RTOL, DYNAMIC_TIMES, PROBE, order_matches, order_text, resolutions, select_asymptotic
    declared = be.dynamic_orders.get("p") or {}
    expected = declared.get("max", declared.get("L2"))
    if expected is None:
        _fail(f"{truth.name}: the backend declares no dynamic max or L2 order for p (dynamic_orders = "
              f"{be.dynamic_orders})")
    h, prev, diffs, last = [], None, [], None
    for base, L in resolutions(be, dynamic=True):
        last = be.solve(truth.scene, n=base, level=L, rtol=DYNAMIC_RTOL)
        p = last.eval(PROBE, DYNAMIC_TIMES)["p"]
        if prev is not None:
            diffs.append(float(np.max(np.abs(p - prev))))
        h.append(1.0 / (base * 2 ** L))
        prev = p
    scale = max(float(np.max(np.abs(prev))), 1e-300)
    hd = h[:-1]
    use = select_asymptotic(hd, diffs, scale)
    shown = ['%.1e' % d for d in diffs]
    if len(use) < 4:
        _fail(f"{truth.name}: p max: {len(use)} asymptotic refinements < 4 needed (differences between levels "
              f"{shown})")
    order = fit_order(np.asarray(hd)[use], np.asarray(diffs)[use])
    lo = expected[0] if isinstance(expected, (tuple, list)) else expected
    if not order_matches(order, expected):
        _fail(f"{truth.name}: p observed order {order:.2f} (self-convergence), declared {order_text(expected)} "
              f"(allowed ±0.15; differences between levels {shown})")
    err = float(np.max(np.abs(last.eval(LAPLACE_R, DYNAMIC_TIMES)["p"] - truth.p(LAPLACE_R, DYNAMIC_TIMES))))
    limit = 3.0 * diffs[-1] / (2.0 ** lo - 1.0) + 1e-10 * scale
    if err > limit:
        _fail(f"{truth.name}: the finest level is off the Laplace-space p by {err:.2e} > 3 × its Richardson error "
              f"+ 1e-10 = {limit:.2e}: it converges, at order {order:.2f}, to a wrong answer")
    return f"{truth.name} ok"


def _sweep_errors(be, case, tol, dynamic):
    """(true relative error per quantity, its estimate per quantity) of an adaptive answer at tol."""
    sol = be.solve(case.scene, tol=tol, **({"times": _dynamic_times()} if dynamic else {}))
    est = sol.error_estimate or {}
    if dynamic:
        from ..norms import field_scale
        from ..studies import DYNAMIC_TIMES, PROBE
        if isinstance(case, Truth):
            ref = case.p(LAPLACE_R, DYNAMIC_TIMES)
            got = sol.eval(LAPLACE_R, DYNAMIC_TIMES)["p"]
            true = {"p": float(np.max(np.abs(got - ref))) / max(float(np.max(np.abs(ref))), 1e-300)}
        else:
            ex, got = case.exact(PROBE, DYNAMIC_TIMES), sol.eval(PROBE, DYNAMIC_TIMES)
            true = {k: float(np.max(np.abs(got[k] - ex[k]))) / field_scale(ex[k], ex["p"]) for k in ("p", "u")}
        unc = {k: getattr(case, "uncertainty", 0.0) for k in true}
    else:
        from ..benchmarks import true_errors
        ref = case.reference if isinstance(case, Truth) else _exact_solution(case)
        true = true_errors(sol, ref, case.scene)
        unc = {k: getattr(case, "uncertainty", 0.0) for k in true}
    return true, est, unc


def _dynamic_times():
    from ..studies import DYNAMIC_TIMES
    return DYNAMIC_TIMES


def _tolerance_sweep(be, case, dynamic, quick):
    """An adaptive backend on one truth: at every tol of the sweep, each quantity's true error is
    within its estimate (+ the truth's own error and 1e-10), the estimate within tol, and the worst
    error falls with tol (slope ≥ ADAPTIVE_SLOPE above rounding)."""
    tols = ADAPTIVE_TOLS[::2] if quick else ADAPTIVE_TOLS
    worst_err = []
    for tol in tols:
        try:
            true, est, unc = _sweep_errors(be, case, tol, dynamic)
        except ConvergenceError as exc:
            _fail(f"{case.name}: tol {tol:g} failed: {exc}")
        rel = est.get("relative")
        if rel is None or not rel <= tol:
            _fail(f"{case.name}: tol {tol:g}: error_estimate relative = {rel} > tol {tol:g}")
        for k, v in true.items():
            e = est.get(k, rel)
            if v > e + unc[k] + 1e-10:
                truth = f" + the truth's {unc[k]:.0e}" if unc[k] else ""
                _fail(f"{case.name}, tol {tol:g}: {k} off by {v:.2e} > its estimate {e:.2e}{truth} + 1e-10")
        worst_err.append(max(true.values()))
    use = [i for i, e in enumerate(worst_err) if e > ROUNDING]
    if len(use) < 3:
        return f"{case.name}: within estimates at every tol (errors at rounding)"
    slope = float(np.polyfit(np.log(np.asarray(tols)[use]), np.log(np.asarray(worst_err)[use]), 1)[0])
    if slope < ADAPTIVE_SLOPE:
        _fail(f"{case.name}: the error does not fall with tol: slope of log(error) over log(tol) {slope:.2f} < "
              f"{ADAPTIVE_SLOPE} (errors {['%.1e' % e for e in worst_err]} at tol {[f'{t:g}' for t in tols]})")
    return f"{case.name}: within estimates, slope {slope:.2f}"


def _convergence(be, dynamic, quick=True):
    forced = bool(getattr(be, "forcing", True))
    cases = _manufactured(be, dynamic) if forced else unforced_truths(be, dynamic, quick)
    if not cases:
        raise NotApplicable("no manufactured case of a kinematics/regime it serves" if forced else
                            "no unforced truth of a kinematics/regime it serves")
    notes = []
    for case in cases:
        if forced:
            _ignores_forcing(be, case)
        if _adaptive(be):
            notes.append(_tolerance_sweep(be, case, dynamic, quick))
        elif dynamic and isinstance(case, Truth):
            notes.append(_dynamic_truth_study(be, case))
        else:
            notes.append(_order_study(be, case))
    return "; ".join(notes)


def manufactured_convergence(be, quick=True):
    """Steady manufactured cases: the observed orders match the declared ``orders`` within ±0.15
    over ≥ 4 asymptotic refinements (exponential methods: geometric decay to 1e-10). With
    ``forcing = False``: against the closed form / spectral instead; ``adaptive = True``: a
    tolerance sweep."""
    _need(be, ("small", "steady"), ("finite", "steady"))
    return _convergence(be, dynamic=False, quick=quick)


def dynamic_convergence(be, quick=True):
    """Dynamic manufactured cases: observed orders match ``dynamic_orders`` (``forcing = False``:
    p against the Laplace-space reference; ``adaptive = True``: a tolerance sweep)."""
    _need(be, ("small", "dynamic"))
    return _convergence(be, dynamic=True, quick=quick)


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
    bad = [(k, err, est) for k, err, est in (("p", r["p0_error"], r["p_estimate"]), ("e(0,t)", r["e0_error"],
                                                                                         r["J_estimate"]),
                                             ("t_ss", r["t_ss_error"], r["t_ss_estimate"]))
           if est is not None and err > 3 * est]
    if bad:
        _fail("optimistic: " + "; ".join(f"{k} off by {err:.1e} > 3 × its estimate {est:.1e} = {3 * est:.1e}"
                                         for k, err, est in bad))
    return f"p, e(0,t), t_ss within their estimates (t_ss effectivity {r['t_ss_effectivity']:.2g})"


def _property_sample(be, quick):
    """SAMPLE scenes of the kinematics the backend serves: quick keeps 3 of one kinematics, or the
    first 2 of each when it serves both."""
    from .properties import SAMPLE
    kins = [k for k in ("finite", "small") if (k, "steady") in be.serves]
    per = [[sc for sc in SAMPLE if sc.kinematics == k] for k in kins]
    if not quick:
        return [sc for group in per for sc in group]
    keep = 3 if len(per) == 1 else 2
    return [sc for group in per for sc in group[:keep]]


def properties(be, quick=True):
    """The physical properties (edema_verify.conformance.properties) over a fixed sample of
    scenes (quick: 3, or 2 per kinematics when both are served) or the whole sample: bounds,
    regularity, balance, Lp̄ = 0, monotone p, the small-strain limit, agreement with an
    independent answer."""
    _need(be, ("small", "steady"), ("finite", "steady"))
    from .properties import PROPERTIES

    def solve(sc, **kw):
        if _adaptive(be) and "tol" not in kw:
            return be.solve(sc, tol=ADAPTIVE_FIXED_TOL)
        return be.solve(sc, **kw)
    ran, loud = 0, 0
    sample = _property_sample(be, quick)
    for name, (fn, kin) in PROPERTIES.items():
        if kin is not None and (kin, "steady") not in be.serves:
            continue
        for sc in sample:
            try:
                fn(solve, sc)
                ran += 1
            except ConvergenceError:
                loud += 1
            except AssertionError as exc:
                _fail(f"{name}: {exc} (scene {sc.params()})")
    if ran == 0:
        _fail(f"no property could be checked: 0 held, {loud} solves failed loudly (at least 1 needed)")
    return f"{ran} property checks held ({loud} loud failures)"


def stiff_sweep(be, quick=True):
    """The stiff/extreme grid (Lp̄ to 1e6, Γ̄ 0…∞, Ȳ to 30, thin layers): every verified answer
    within max(10 tol, 3 × its own estimate) of the best independent answer in every quantity
    (no silent wrong answer); loud failures are allowed and counted."""
    _need(be, ("small", "steady"), ("finite", "steady"))
    from ..stress import run_stress, summarise
    from . import release_memory
    kins = [k for k in ("finite", "small") if (k, "steady") in be.serves]
    rows = run_stress(None, quick=quick, backends=[be], kinematics=kins if quick else None,
                      progress=lambda done, total: release_memory())
    rows = [r for r in rows if r["outcome"] != "unsupported"]
    d = summarise(rows)[be.name]
    if d["silent wrong"]:
        bad = [r for r in rows if r.get("wrong")][:3]
        _fail(f"{d['silent wrong']} silent wrong answer(s), e.g. " + "; ".join(
            f"Lp̄ {r['Lp_damaged']:g}, Γ̄ {r['gamma']}, Ȳ {r['Y']:g}: {r['worst_quantity']} off by {r['error']:.1e} "
            f"> allowed {r['allowed']:.1e}" for r in bad))
    if d["verified"] == 0:
        _fail(f"0 of {len(rows)} cases verified (at least 1 needed); every one failed loudly")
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
                limit = sol.error_estimate[k] + ue.get(k, 0.0) + 1e-10
                if v > limit:
                    _fail(f"fig3 {kin} Γ̄ = {g:g}: {k} differs from spectral by {v:.2e} > {limit:.2e} (its estimate "
                          f"{sol.error_estimate[k]:.2e} + spectral's {ue.get(k, 0.0):.1e} + 1e-10)")
            n += 1
    return f"{n} scene(s): every quantity within its estimate of spectral"


def by_geometry(radial):
    """The named check over every geometry the backend serves: a backend that serves only radial
    scenes (pairs in ``serves``) runs ``radial`` exactly as before; for a lesion geometry
    ("axisymmetric", triples in ``serves``) the check's version in
    :data:`edema_verify.conformance.lesion.CHECKS_BY_GEOMETRY` runs (none there: not applicable,
    with the reason). Several geometries: each runs, any failure fails (named by its geometry),
    and the check is not applicable only when it is so for every one of them."""
    import functools

    @functools.wraps(radial)
    def check(be, quick=True):
        from .lesion import CHECKS_BY_GEOMETRY, geometries
        geos = geometries(be)
        if not be.serves or geos == {"radial"}:
            return radial(be, quick=quick)
        notes, na = [], []
        for geo in sorted(geos, key=lambda g: (g != "radial", g)):
            fn = radial if geo == "radial" else CHECKS_BY_GEOMETRY.get(geo, {}).get(radial.__name__)
            if fn is None:
                na.append(f"{geo}: no {radial.__name__} for {geo} scenes yet")
                continue
            try:
                info = fn(be, quick=quick)
            except NotApplicable as exc:
                na.append(f"{geo}: {exc}")
                continue
            except AssertionError as exc:
                _fail(f"{geo}: {exc}" if len(geos) > 1 else exc)
            notes.append(f"{geo}: {info}" if len(geos) > 1 else str(info or "ok"))
        if not notes:
            raise NotApplicable("; ".join(na) if len(geos) > 1 else na[0].split(": ", 1)[1])
        return "; ".join(notes + [f"(not applicable: {x})" for x in na])
    return check


#: check name -> function, in the order they run
CHECKS = {f.__name__: by_geometry(f) for f in (rejects_bad_input, honours_serves, exact_small_strain,
                                               manufactured_convergence, dynamic_convergence,
                                               dynamic_against_laplace, properties, stiff_sweep,
                                               agrees_with_spectral)}
