"""The stiff/extreme robustness sweep: every backend on a grid of hard scenes.

Each case is solved by every backend at ``tol``. The outcome is ``verified``
(the backend's own checks passed), ``failed loudly`` (ConvergenceError) or
``unsupported``. Verified answers are compared, in **every reported quantity**
(:mod:`edema_verify.quantities`: the eight ``at`` fields over a dense probe, the four
periphery maxima and the outflow), with the best independent answer: the exact
solution in small strain; in finite strain the first of spectral (tol 1e-10), fem,
fd (tol 1e-8) that is not the backend itself and converges. A verified answer with
no reference is counted as unchecked. A verified answer whose error in any quantity
exceeds ``max(10 tol, 3 × its own estimate of that quantity) + the reference's
uncertainty`` is a **silent wrong answer** — a bug, counted separately. Where the
true error stands clear of the reference's uncertainty (×100) and of rounding, the
effectivity (estimate ÷ true error) is recorded per quantity.
"""
from __future__ import annotations

import math
import time
from itertools import product

import numpy as np

from .norms import relative_fields

__all__ = ["stress_cases", "stress_case", "stress_scene", "neighbourhood", "run_stress", "summarise", "stress_markdown", "judge"]

TOL = 1e-6
LP_FULL = (1e-6, 1e-2, 1.0, 1e2, 1e4, 1e6)
GAMMA_FULL = (0.0, 1e-8, 1.0, 1e8, math.inf)
# (Y, R_damage, Lp_healthy): the paper's load and geometry, a large load, a damaged core near 0
# and near 1, and uniform tissue (Lp_healthy = Lp_damaged: the boundary layer sits at R = 1)
SHAPES_FULL = ((1.0, 0.2, 0.1), (30.0, 0.2, 0.1), (1.0, 0.02, 0.1), (1.0, 0.98, 0.1), (1.0, 0.5, None))
LP_QUICK, GAMMA_QUICK = (1e-6, 1.0, 1e4, 1e6), (0.0, 1e-8, 1.0, math.inf)
SHAPES_QUICK = ((1.0, 0.2, 0.1), (30.0, 0.02, 0.1), (1.0, 0.5, None))
PROBE = np.linspace(0.0, 1.0, 4001)


def stress_cases(quick=False, kinematics=None, every=1):
    """Case dicts: kinematics, Lp_damaged, Lp_healthy, gamma, Y, R_damage (``kinematics``: the
    ones to sweep; default finite only when quick, both otherwise). ``every`` = k > 1: every
    k-th case of the full grid, a systematic sample (k prime to the axes' lengths 2, 6, 5, 5,
    e.g. 23: 14 cases holding every shape and both kinematics, each Lp̄ and Γ̄ at least twice)."""
    quick = quick and every == 1
    lps, gs, shapes = (LP_QUICK, GAMMA_QUICK, SHAPES_QUICK) if quick else (LP_FULL, GAMMA_FULL, SHAPES_FULL)
    kins = tuple(kinematics) if kinematics else (("finite",) if quick else ("finite", "small"))
    cases = [{"kinematics": k, "Lp_damaged": lp, "Lp_healthy": lp if lh is None else lh, "gamma": g, "Y": Y,
              "R_damage": rd} for k, lp, g, (Y, rd, lh) in product(kins, lps, gs, shapes)]
    return cases[::every]


def _scene(case):
    from .scene import named_scene
    return named_scene("fig3", **case)


def _probe(scene):
    """Uniform points plus dense clusters at every interface and at R = 1 (where boundary layers live)."""
    pts = [PROBE, np.linspace(0.98, 1.0, 2001)]
    for rd in scene.edges:
        w = min(rd, 1 - rd) * 0.5
        pts.append(rd + np.linspace(-w, w, 2001))
    return np.unique(np.concatenate(pts))


#: independent answers tried in order (backend, tol, uncertainty factor on its own estimate)
REFERENCES = (("spectral", 1e-10, 1.0), ("fem", 1e-8, 3.0), ("fd", 1e-8, 3.0))
EFFECTIVITY_FLOOR = 1e-12       # true errors below this are rounding: no effectivity


def _references(sc, P):
    """Lazily built best independent answers on the probe P: ``ref(backend)`` returns
    (quantities, uncertainty per quantity, source) from the first of :data:`REFERENCES`
    that is not ``backend`` itself and converges (the exact solution in small strain);
    each is computed at most once per case. Raises ConvergenceError when none converges."""
    from .api import solve
    from .errors import ConvergenceError
    from .quantities import estimated, steady_quantities
    cache = {}

    def ref(backend):
        if sc.kinematics == "small":
            if "exact" not in cache:
                from .exact import ExactSmallStrain
                ex = ExactSmallStrain(sc)
                cache["exact"] = (steady_quantities(ex.solution(), P), ex.uncertainty(P, floor=1e-13), "exact")
            return cache["exact"]
        errors = []
        for name, tol, factor in REFERENCES:
            if name == backend:
                continue
            if name not in cache:
                try:
                    s = solve(sc, name, tol=tol)
                    est = s.error_estimate
                    cache[name] = (steady_quantities(s, P), {k: factor * v for k, v in estimated(est).items()},
                                   f"{name} tol {tol:g}")
                except ConvergenceError as exc:
                    cache[name] = exc
            if not isinstance(cache[name], Exception):
                return cache[name]
            errors.append(f"{name}: {str(cache[name])[:60]}")
        raise ConvergenceError("no independent reference converged (" + "; ".join(errors) + ")")
    return ref


def _outcome(sc, backend, tol, budget):
    """(row fields, solution or None) for one backend; solver failures are outcomes."""
    import warnings
    from .api import get_backend
    from .errors import ConvergenceError, Unsupported
    be = get_backend(backend)
    opts = {"time_budget": budget} if "time_budget" in be.options else {}
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            s = be.solve(sc, tol=tol, **opts)
    except Unsupported as exc:
        return {"outcome": "unsupported", "message": str(exc)}, None
    except ConvergenceError as exc:
        return {"outcome": "failed loudly", "message": str(exc)[:200], "time_s": time.perf_counter() - t0}, None
    return {"outcome": "verified", "time_s": time.perf_counter() - t0, "iterations": int(s.iterations),
            "estimate": float(s.error_estimate["relative"])}, s


def judge(sol, ref_q, unc, tol, P):
    """Per-quantity verdict of a verified answer against a reference: (error, allowed, wrong,
    worst quantity, effectivities)."""
    from .quantities import relative_differences, steady_quantities
    err = relative_differences(steady_quantities(sol, P), ref_q)
    est = sol.error_estimate
    allowed = {k: max(10 * tol, 3 * est.get(k, est["relative"])) + unc.get(k, 0.0) for k in err}
    bad = [k for k in err if err[k] > allowed[k]]
    eff = {k: est[k] / err[k] for k in err if k in est and err[k] > max(100 * unc.get(k, 0.0), EFFECTIVITY_FLOOR)}
    worst = max(err, key=err.get)
    return err, allowed, bad, worst, eff


def stress_case(case, backends, tol=TOL, budget=5.0):
    """Every backend on one case of the sweep's grid."""
    base = {**case, "gamma": "inf" if math.isinf(case["gamma"]) else case["gamma"]}
    return stress_scene(_scene(case), backends, tol, budget, base)


def neighbourhood(scene, k=2):
    """(label, scene) for each parameter of a steady scene × 10^{±k} (Lp̄ per layer, Ȳ, Γ̄ when
    finite and > 0, μ̄ with λ̄ scaled alike): the scene's local stiff neighbourhood. Scenes
    that fail validation (e.g. an overflow) are skipped."""
    from .errors import ValidationError
    out = []
    for f in (10.0 ** -k, 10.0 ** k):
        changes = [(f"Lp[{i}] × {f:g}", {"Lp": tuple(v * f if j == i else v for j, v in enumerate(scene.Lp))})
                   for i in range(len(scene.Lp))]
        changes.append((f"Y × {f:g}", {"Y": scene.Y * f}))
        if 0.0 < scene.gamma < math.inf:
            changes.append((f"gamma × {f:g}", {"gamma": scene.gamma * f}))
        changes.append((f"lam, mu × {f:g}", {"lam": scene.lam * f, "mu": scene.mu * f}))
        for label, kw in changes:
            try:
                out.append((label, scene.replace(**kw)))
            except ValidationError:
                continue
    return out


def stress_scene(sc, backends, tol=TOL, budget=5.0, base=None):
    """Every backend on one scene (the references are built once and shared)."""
    from .errors import ConvergenceError
    P = _probe(sc)
    ref = _references(sc, P)
    if base is None:
        base = {"kinematics": sc.kinematics, "Lp_damaged": sc.Lp[0], "Lp_healthy": sc.Lp[-1],
                "gamma": "inf" if math.isinf(sc.gamma) else sc.gamma, "Y": sc.Y,
                "R_damage": sc.edges[0] if sc.edges else 0.0}
    rows = []
    for backend in backends:
        row, s = _outcome(sc, backend, tol, budget)
        backend = getattr(backend, "name", backend)
        row = {**base, "backend": backend, **row}
        if s is not None:
            try:
                r, unc, src = ref(backend)
            except ConvergenceError as exc:
                row.update(error=None, reference=f"none ({str(exc)[:80]})", wrong=False)
            else:
                err, allowed, bad, worst, eff = judge(s, r, unc, tol, P)
                row.update(error=err[worst], worst_quantity=worst, reference=src, allowed=allowed[worst],
                           wrong=bool(bad), wrong_quantities=bad,
                           effectivity_min=min(eff.values()) if eff else None,
                           effectivity_median=float(np.median(list(eff.values()))) if eff else None,
                           effectivity_max=max(eff.values()) if eff else None, effectivities=eff)
        rows.append(row)
    return rows


def run_stress(executor=None, quick=False, backends=None, tol=TOL, progress=False, kinematics=None, every=1):
    """Rows for every (case, backend) of :func:`stress_cases` (``quick``, ``kinematics``, ``every``);
    the sweep runs a case per task through ``executor.map``. ``progress``: True prints a line per
    10 cases on stderr; a callable is called as ``progress(cases done, cases)`` after each case."""
    import sys
    from .api import backend_names
    backends = list(backends or backend_names("radial"))
    cases = stress_cases(quick, kinematics, every)
    mapper = map if executor is None else executor.map
    out, t0 = [], time.perf_counter()
    for i, rows in enumerate(mapper(stress_case, cases, [backends] * len(cases), [tol] * len(cases))):
        out += rows
        if callable(progress):
            progress(i + 1, len(cases))
        elif progress and (i + 1) % 10 == 0:
            left = (time.perf_counter() - t0) / (i + 1) * (len(cases) - i - 1)
            print(f"[stress {time.perf_counter() - t0:6.1f} s] {i + 1}/{len(cases)} cases, about {left:.0f} s left",
                  file=sys.stderr, flush=True)
    return out


def summarise(rows):
    """Per backend: verified / failed loudly / unsupported / silent wrong / unchecked (verified,
    but no independent reference converged) counts, worst error, effectivity range."""
    out = {}
    effs = {}
    for r in rows:
        d = out.setdefault(r["backend"], {"verified": 0, "failed loudly": 0, "unsupported": 0,
                                          "silent wrong": 0, "unchecked": 0, "worst_error": 0.0, "time_s": 0.0})
        d[r["outcome"]] += 1
        if r["outcome"] == "verified" and r.get("error") is None:
            d["unchecked"] += 1
        if r.get("wrong"):
            d["silent wrong"] += 1
        if r.get("error") is not None:
            d["worst_error"] = max(d["worst_error"], r["error"])
        effs.setdefault(r["backend"], []).extend((r.get("effectivities") or {}).values())
        d["time_s"] += r.get("time_s", 0.0)
    for b, d in out.items():
        e = np.array(effs.get(b, []))
        d["effectivity"] = ({"min": float(e.min()), "median": float(np.median(e)), "max": float(e.max()),
                             "below_1": int(np.sum(e < 1.0)), "above_10": int(np.sum(e > 10.0)), "n": int(e.size)}
                            if e.size else None)
    return out


def stress_markdown(rows, summary, units=None):
    """The sweep's summary and full table (also used by the report); ``units`` (a
    :class:`~edema_verify.scenefile.Units`): the scene parameters in SI."""
    L = ["| backend | verified | failed loudly | unsupported | silent wrong | unchecked | worst error | "
         "effectivity min / median / max (n; < 1; > 10) | total time [s] |",
         "|---|---|---|---|---|---|---|---|---|"]
    for b, d in summary.items():
        e = d.get("effectivity")
        es = "—" if not e else (f"{e['min']:.2g} / {e['median']:.2g} / {e['max']:.2g} "
                                f"({e['n']}; {e['below_1']}; {e['above_10']})")
        L.append(f"| {b} | {d['verified']} | {d['failed loudly']} | {d['unsupported']} | {d['silent wrong']} | "
                 f"{d['unchecked']} | {d['worst_error']:.1e} | {es} | {d['time_s']:.1f} |")
    params = (("Lp_damaged", "Lp̄ damaged", "Lp damaged"), ("Lp_healthy", "Lp̄ healthy", "Lp healthy"),
              ("gamma", "Γ̄", "Γ"), ("Y", "Ȳ", "Y"), ("R_damage", "R_d", "R_d"))
    if units is None:
        head = [t for _, t, _ in params]
        show = lambda k, v: v if isinstance(v, str) else format(v, "g")
    else:
        head = [units.label(k, t) for k, _, t in params]
        show = lambda k, v: format(units.value(k, float(v)), ".4g")
    L += ["", "| kinematics | " + " | ".join(head) + " | backend | outcome | error (worst quantity) | "
          "estimate | effectivity min / median | time [s] |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    f = lambda v, fmt=".1e": "—" if v is None else format(v, fmt)
    for r in rows:
        out = r["outcome"] + (f" **WRONG** ({', '.join(r.get('wrong_quantities', []))})" if r.get("wrong") else "")
        errs = f"{f(r.get('error'))} ({r['worst_quantity']})" if r.get("worst_quantity") else f(r.get("error"))
        L.append(f"| {r['kinematics']} | " + " | ".join(show(k, r[k]) for k, _, _ in params) + f" | {r['backend']} | "
                 f"{out} | {errs} | {f(r.get('estimate'))} | "
                 f"{f(r.get('effectivity_min'), '.2g')} / {f(r.get('effectivity_median'), '.2g')} | "
                 f"{f(r.get('time_s'), '.3f')} |")
    return "\n".join(L) + "\n"
