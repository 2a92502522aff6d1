"""Benchmarks behind the report: work-precision with certified estimates, the peer ratios,
the dynamic ``--tol`` table, and the cost per unknown.

Timing: ``time.perf_counter`` around the whole call, one warm-up excluded, the median
of ``repeats``; solutions also carry their own setup/solve split. True errors are
measured against a reference far more accurate than any setting timed (exact in
small strain; spectral at N = 64 points per piece in finite strain, whose own error
is the difference to N = 48, ~1e-13), over a dense probe, in every reported quantity
(:mod:`edema_verify.quantities`). Effectivity (estimate ÷ true error) is recorded per
quantity wherever the true error stands 100× above the reference's error and above
rounding (1e-12).
"""
from __future__ import annotations

import math
import statistics
import time

import numpy as np

from .quantities import estimated, relative_differences, steady_quantities, worst

__all__ = ["timed", "reference", "work_precision", "peer_ratios", "scaling", "dynamic_certification",
           "effectivity_summary", "compare_steady", "EFF_FLOOR"]

EFF_FLOOR = 1e-12
PEER_TOLS = [1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10]


def timed(fn, repeats):
    """(result, median seconds) over ``repeats`` calls after one warm-up; the result is
    that of the run closest to the median, so its own setup/solve times belong to it."""
    fn()
    runs = []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        out = fn()
        runs.append((time.perf_counter() - t0, out))
    med = statistics.median(t for t, _ in runs)
    return min(runs, key=lambda r: abs(r[0] - med))[1], med


def reference(scene):
    """(reference answer, its relative accuracy, description): exact in small strain
    (accuracy: its measured rounding, at least 1e-13), else spectral at N = 64 per piece
    (accuracy: its difference to N = 48)."""
    from .api import solve
    if scene.kinematics == "small" and not scene.forced:
        from .exact import ExactSmallStrain
        ex = ExactSmallStrain(scene)
        acc = max(worst(ex.uncertainty(_probe(scene))), 1e-13)
        return ex.solution(), acc, f"closed-form small-strain solution (rounding ≤ {acc:.0e})"
    a, b = solve(scene, "spectral", n=64), solve(scene, "spectral", n=48)
    P = np.linspace(0, 1, 4001)
    acc = worst(relative_differences(steady_quantities(b, P), steady_quantities(a, P)))
    return a, max(acc, 1e-14), f"spectral, 64 points per piece (differs from 48 by {acc:.1e})"


def _probe(scene, sol=None):
    from .quantities import probe
    P = [np.linspace(0, 1, 4001)] + [b + np.linspace(-2e-3, 2e-3, 201) for b in scene.edges]
    if sol is not None and hasattr(sol, "R"):
        P.append(probe(sol))
    P = np.unique(np.concatenate(P))
    return P[(P >= 0) & (P <= 1)]


def compare_steady(scene, backends, tol, extra_probe=()):
    """Every backend that serves a steady scene solved at ``--tol`` (plus the closed form in
    small strain), compared pairwise in every reported quantity over the union of their
    probes. Returns (rows, unsupported, failed): rows {a, b, max, within_estimates, <quantity>:
    relative difference}, where within_estimates is max ≤ the sum of the two estimates;
    unsupported and failed map a backend to its refusal or its loud failure."""
    from .api import get_backend
    from .errors import ConvergenceError, Unsupported
    from .quantities import probe
    sols, unsupported, failed = {}, {}, {}
    for b in backends:
        be = get_backend(b)
        try:
            be.check(scene)
            sols[b] = be.solve(scene, tol=tol)
        except Unsupported as exc:
            unsupported[b] = str(exc)
        except ConvergenceError as exc:
            failed[b] = str(exc)
    if scene.kinematics == "small" and not scene.forced:
        from .exact import exact_solution
        sols["exact"] = exact_solution(scene)
    rows = []
    if sols:
        P = np.unique(np.concatenate([probe(s) for s in sols.values() if hasattr(s, "R")] + [np.asarray(extra_probe, float)]))
        Q = {k: steady_quantities(s, P) for k, s in sols.items()}
        names = list(sols)
        est = {k: s.error_estimate["relative"] if s.error_estimate else 1e-12 for k, s in sols.items()}
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                d = relative_differences(Q[a], Q[b])
                rows.append({"a": a, "b": b, "max": max(d.values()), "within_estimates": max(d.values()) <= est[a] + est[b],
                             **d})
    return rows, unsupported, failed


def true_errors(sol, ref, scene):
    P = _probe(scene, sol)
    return relative_differences(steady_quantities(sol, P), steady_quantities(ref, P))


def _effectivities(est, true, ref_acc):
    if not est:
        return {}
    return {k: est[k] / true[k] for k in true if k in est and true[k] > max(100 * ref_acc, EFF_FLOOR)}


def work_precision(scene, backends, repeats=3, quick=False, ref=None, peer=True, log=None):
    """Rows per setting: each backend's ``tolerances`` (``--tol``), its ``fixed`` resolutions,
    and the peer at residual tolerances; with true errors, estimates and effectivities per
    quantity and timings."""
    from .api import get_backend
    from .errors import ConvergenceError
    from .peer import peer_solve
    ref, ref_acc, ref_what = reference(scene) if ref is None else ref
    rows = []

    def add(label, kind, setting, sol, wall):
        true = true_errors(sol, ref, scene)
        est = sol.error_estimate
        eff = _effectivities(estimated(est) if est else {}, true, ref_acc)
        rows.append({"backend": label, "kind": kind, "setting": setting, "error": worst(true),
                     "worst_quantity": max(true, key=true.get), "true": true,
                     "estimate": None if est is None else est["relative"],
                     "estimates": None if est is None else {k: est[k] for k in true if k in est},
                     "effectivity": eff, "time_s": wall,
                     "setup_s": getattr(sol, "setup_time", float("nan")),
                     "solve_s": getattr(sol, "solve_time", float("nan")), "resolution": sol.resolution,
                     "resolved": worst(true) >= 100 * ref_acc})
    for name in backends:
        be = get_backend(name)
        try:
            be.check(scene)
        except Exception:
            continue
        tols = be.tolerances[::2] if quick else be.tolerances
        for tol in tols:
            if log:
                log(f"work-precision: {name} tol {tol:g}")
            try:
                sol, wall = timed(lambda: be.solve(scene, tol=tol), repeats)
            except ConvergenceError as exc:
                rows.append({"backend": name, "kind": "tol", "setting": tol, "error": None, "failed": str(exc)[:160]})
                continue
            add(name, "tol", tol, sol, wall)
        for n in (be.fixed[::2] if quick else be.fixed):
            sol, wall = timed(lambda: be.solve(scene, n=n), repeats)
            add(f"{name} (fixed n)", "n", n, sol, wall)
    if peer:
        for tol in (PEER_TOLS[::2] if quick else PEER_TOLS):
            try:
                sol, wall = timed(lambda: peer_solve(scene, tol), repeats)
            except RuntimeError as exc:
                rows.append({"backend": "peer: plain solve_bvp", "kind": "peer", "setting": tol, "error": None,
                             "failed": str(exc)[:160]})
                continue
            add("peer: plain solve_bvp", "peer", tol, sol, wall)
    return {"reference": ref_what, "reference_accuracy": ref_acc, "rows": rows}


def time_to(rows, backend, target):
    """Least median time of a backend's rows whose true error is ≤ target (None if none)."""
    t = [r["time_s"] for r in rows if r["backend"] == backend and r.get("error") is not None
         and r["error"] <= target]
    return min(t) if t else None


def peer_ratios(rows, targets=(1e-8, 1e-11)):
    """Per backend and target accuracy: its least time to reach it ÷ the peer's (interpolated
    in log-log between the peer's settings when the peer has no exact hit)."""
    peer = sorted([(r["error"], r["time_s"]) for r in rows if r["kind"] == "peer" and r.get("error")],
                  key=lambda x: -x[0])
    out = {}
    for target in targets:
        pt = _interp_time(peer, target)
        for name in dict.fromkeys(r["backend"] for r in rows if r["kind"] == "tol"):
            t = time_to(rows, name, target)
            out.setdefault(name, {})[f"{target:g}"] = {"time_s": t, "peer_s": pt,
                                                        "ratio": None if (t is None or pt is None) else t / pt}
    return out


def _interp_time(pts, target):
    """Time at which the (error, time) curve reaches ``target`` (log-log interpolation)."""
    if not pts:
        return None
    for (e1, t1), (e2, t2) in zip(pts, pts[1:]):
        if e1 >= target >= e2 and e1 > e2:
            w = (math.log(e1) - math.log(target)) / (math.log(e1) - math.log(e2))
            return math.exp(math.log(t1) + w * (math.log(t2) - math.log(t1)))
    hits = [t for e, t in pts if e <= target]
    return min(hits) if hits else None


def effectivity_summary(rows):
    """Per backend, min / median / max of every recorded per-quantity effectivity."""
    out = {}
    for r in rows:
        for v in (r.get("effectivity") or {}).values():
            out.setdefault(r["backend"], []).append(v)
    return {b: {"min": float(np.min(v)), "median": float(np.median(v)), "max": float(np.max(v)), "n": len(v),
                "in_1_10": float(np.mean((np.array(v) >= 1) & (np.array(v) <= 10)))} for b, v in out.items()}


def scaling(backends=("fd", "fem"), Ns=(1e3, 1e4, 1e5, 1e6), dynamic_Ns=(1e3, 1e4, 1e5), repeats=1, log=None):
    """Seconds per unknown against the number of cells, steady (fig3) and dynamic (fig5)."""
    from .api import get_backend
    from .scene import named_scene
    rows = []
    for regime, ns, sc in (("steady", Ns, named_scene("fig3")), ("dynamic", dynamic_Ns, named_scene("fig5", t_end=1.0))):
        for name in backends:
            be = get_backend(name)
            for N in ns:
                n = int(N)
                if log:
                    log(f"scaling: {name} {regime} N = {n}")
                sol, wall = timed(lambda: be.solve(sc, n=n), repeats)
                unknowns = sol.diagnostics.get("unknowns") or sol.resolution.get("unknowns") or \
                    (2 * (n + 1) if regime == "steady" else n + 1)
                rows.append({"backend": name, "regime": regime, "cells": n, "unknowns": int(unknowns),
                             "time_s": wall, "per_unknown_s": wall / unknowns,
                             "steps": sol.diagnostics.get("steps")})
    return rows


def dynamic_certification(backends, tols, Lp=1.0, times=(1e-3, 1e-2, 0.1, 1.0), log=None):
    """``--tol`` on fig5 (Lp̄, Γ̄ = ∞, t_end = 1) against the Laplace reference: p(r, t) on
    r = 0 … 0.95 (Talbot inversion per point), e(0, t) = J(0, t) − 1 and t_ss, each relative
    to its field's scale, beside the certified estimates of the p and J fields and of t_ss."""
    from .api import get_backend
    from .errors import ConvergenceError
    from .exact import LaplaceReference
    from .scene import named_scene
    t = np.asarray(times, dtype=float)
    ref = LaplaceReference(Lp)
    pe, ee, tss = ref.p0(t), ref.e0(t), ref.t_ss()
    r_grid = np.linspace(0.0, 0.95, 11)
    p_field = ref.p(r_grid, t)                      # (nt, nr): p(r, t) by Talbot inversion
    sc = named_scene("fig5", Lp=Lp, t_end=1.0)
    rows = []
    for name in backends:
        be = get_backend(name)
        if ("small", "dynamic") not in be.serves:
            continue
        for tol in tols:
            if log:
                log(f"dynamic --tol: {name} {tol:g}")
            t0 = time.perf_counter()
            try:
                s = be.solve(sc, tol=tol, times=t)
            except ConvergenceError as exc:
                rows.append({"backend": name, "tol": tol, "failed": str(exc)[:160]})
                continue
            wall = time.perf_counter() - t0
            p, e = s.centre(t)
            F = s.fields(np.linspace(0, 1, 401), t)
            sp, sj = np.max(np.abs(F["p"])), np.max(np.abs(F["J"]))
            est = s.error_estimate
            true_p = float(np.max(np.abs(s.eval(r_grid, t)["p"] - p_field)) / sp)
            true_e = float(np.max(np.abs(e - ee)) / sj)
            true_t = abs(s.t_ss() - tss) / tss
            rows.append({"backend": name, "tol": tol, "time_s": wall, "cells": s.resolution.get("cells",
                         s.resolution.get("elements")), "rtol": est["details"].get("rtol"),
                         "p0_error": true_p, "p_estimate": est["p"], "e0_error": true_e, "J_estimate": est["J"],
                         "t_ss_error": true_t, "t_ss_estimate": est.get("t_ss"), "relative": est["relative"],
                         "t_ss_effectivity": None if not est.get("t_ss") else est["t_ss"] / max(true_t, 1e-300)})
    return rows
