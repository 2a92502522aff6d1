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

import statistics
import time

import numpy as np

from .quantities import estimated, relative_differences, steady_quantities, worst

__all__ = ["timed", "reference", "work_precision", "peer_ratios", "all_peer_ratios", "error_in", "scaling",
           "dynamic_certification", "effectivity_summary", "compare_steady", "paper_steady_cases", "unknowns",
           "EFF_FLOOR", "PEER", "RATIO_QUANTITIES", "RATIO_TARGETS", "WARMUPS"]

EFF_FLOOR = 1e-12
PEER_TOLS = [1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10]
PEER = "peer: plain solve_bvp"
#: the quantities a peer ratio's true error is taken over: the headline (p and u), and every reported one
RATIO_QUANTITIES = {"p_u": ("p", "u"), "every": None}
RATIO_TARGETS = (1e-8, 1e-11)
#: how a timing is warmed up: "each" (a warm-up call before every timed setting, excluded) or
#: "backend" (one warm-up solve per backend and scene first; every setting's own first call counts)
WARMUPS = ("each", "backend")


def paper_steady_cases():
    """The paper report's steady work-precision cases, [(label, key, scene)]: fig3 (finite strain,
    Γ̄ = 1) and its small-strain twin at Γ̄ = ∞ (a closed form)."""
    from .scene import named_scene
    return [("fig3 finite, Γ̄=1", "finite", named_scene("fig3")),
            ("fig3 small strain, Γ̄=∞", "small", named_scene("fig3", kinematics="small", gamma="inf"))]


def timed(fn, repeats, warmup=None):
    """(result, median seconds) over ``repeats`` calls after one warm-up (``warmup()``, default
    ``fn()``; False: none, the caller warmed up); the result is that of the run closest to the
    median, so its own setup/solve times belong to it."""
    if warmup is not False:
        (warmup or fn)()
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


def work_precision(scene, backends, repeats=3, every=1, ref=None, peer=True, log=None, warmup="each"):
    """Rows per setting: each backend's ``tolerances`` (``--tol``), its ``fixed`` resolutions,
    and the peer at residual tolerances (every ``every``-th of each list); with true errors,
    estimates and effectivities per quantity and timings (median of ``repeats``, warmed up as
    ``warmup`` says: :data:`WARMUPS`)."""
    from .api import get_backend
    from .errors import ConvergenceError
    from .peer import peer_solve
    ref, ref_acc, ref_what = reference(scene) if ref is None else ref
    rows = []
    each = warmup == "each"

    def first(fn):
        """The one warm-up of a backend (warmup="backend"); a loud failure is left to its timed row."""
        if not each:
            try:
                fn()
            except (ConvergenceError, RuntimeError):
                pass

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
        tols = be.tolerances[::every]
        first(lambda: be.solve(scene, tol=tols[0]))
        for tol in tols:
            if log:
                log(f"work-precision: {name} tol {tol:g}")
            try:
                sol, wall = timed(lambda: be.solve(scene, tol=tol), repeats, None if each else False)
            except ConvergenceError as exc:
                rows.append({"backend": name, "kind": "tol", "setting": tol, "error": None, "failed": str(exc)[:160]})
                continue
            add(name, "tol", tol, sol, wall)
        for n in be.fixed[::every]:
            sol, wall = timed(lambda: be.solve(scene, n=n), repeats, None if each else False)
            add(f"{name} (fixed n)", "n", n, sol, wall)
    if peer:
        first(lambda: peer_solve(scene, PEER_TOLS[0]))
        for tol in PEER_TOLS[::every]:
            try:
                sol, wall = timed(lambda: peer_solve(scene, tol), repeats, None if each else False)
            except RuntimeError as exc:
                rows.append({"backend": PEER, "kind": "peer", "setting": tol, "error": None,
                             "failed": str(exc)[:160]})
                continue
            add(PEER, "peer", tol, sol, wall)
    return {"reference": ref_what, "reference_accuracy": ref_acc, "rows": rows}


def error_in(row, keys=None):
    """A row's true error, worst over the quantities ``keys`` (None: every reported quantity)."""
    if row.get("error") is None:
        return None
    return row["error"] if keys is None else max(row["true"][k] for k in keys)


def time_to(rows, backend, target, keys=None):
    """Least median time of a backend's rows whose true error in ``keys`` is ≤ target (None if none)."""
    t = [r["time_s"] for r in rows if r["backend"] == backend and r.get("error") is not None
         and error_in(r, keys) <= target]
    return min(t) if t else None


def peer_ratios(rows, targets=RATIO_TARGETS, keys=None):
    """Per backend (its ``--tol`` path) and target accuracy: its least time to a true error
    ≤ target in the quantities ``keys`` (None: every reported quantity) ÷ the peer's least
    time to the same, i.e. the peer at its best tol (the fastest of its settings that gets
    there; no interpolation between settings)."""
    out = {}
    for target in targets:
        pt = time_to(rows, PEER, target, keys)
        for name in dict.fromkeys(r["backend"] for r in rows if r["kind"] == "tol"):
            t = time_to(rows, name, target, keys)
            out.setdefault(name, {})[f"{target:g}"] = {"time_s": t, "peer_s": pt,
                                                        "ratio": None if (t is None or pt is None) else t / pt}
    return out


def all_peer_ratios(rows, targets=RATIO_TARGETS):
    """:func:`peer_ratios` for each quantity set of :data:`RATIO_QUANTITIES`: {set: {backend: {target: ...}}}."""
    return {name: peer_ratios(rows, targets, keys) for name, keys in RATIO_QUANTITIES.items()}


def effectivity_summary(rows):
    """Per backend, min / median / max of every recorded per-quantity effectivity."""
    out = {}
    for r in rows:
        for v in (r.get("effectivity") or {}).values():
            out.setdefault(r["backend"], []).append(v)
    return {b: {"min": float(np.min(v)), "median": float(np.median(v)), "max": float(np.max(v)), "n": len(v),
                "in_1_10": float(np.mean((np.array(v) >= 1) & (np.array(v) <= 10)))} for b, v in out.items()}


def unknowns(sol, n, regime):
    """The number of unknowns of a solve at resolution ``n`` (the backend's own count when it gives one)."""
    return int(sol.diagnostics.get("unknowns") or sol.resolution.get("unknowns")
               or (2 * (n + 1) if regime == "steady" else n + 1))


def scaling_scene(regime):
    """The scene cost per unknown is measured on: fig3 (steady), fig5 with t_end = 1 (dynamic)."""
    from .scene import named_scene
    return named_scene("fig3") if regime == "steady" else named_scene("fig5", t_end=1.0)


def scaling(backends=("fd", "fem"), Ns=(1e3, 1e4, 1e5, 1e6), dynamic_Ns=(1e3, 1e4, 1e5), repeats=1, log=None,
            warmup="each"):
    """Seconds per unknown against the number of cells, steady (fig3) and dynamic (fig5), timed
    in this process (:func:`timed`; ``warmup``: :data:`WARMUPS`, "backend" warming up at the
    smallest N); memory per unknown is measured by ``edema-verify bench``
    (:func:`edema_verify.bench.scaling_point`, a fresh process per size)."""
    from .api import get_backend
    rows = []
    for regime, ns in (("steady", Ns), ("dynamic", dynamic_Ns)):
        sc = scaling_scene(regime)
        for name in backends:
            be = get_backend(name)
            if warmup == "backend":
                be.solve(sc, n=int(min(ns)))
            for N in ns:
                n = int(N)
                if log:
                    log(f"scaling: {name} {regime} N = {n}")
                sol, wall = timed(lambda: be.solve(sc, n=n), repeats, None if warmup == "each" else False)
                k = unknowns(sol, n, regime)
                rows.append({"backend": name, "regime": regime, "cells": n, "unknowns": k,
                             "time_s": wall, "per_unknown_s": wall / k, "steps": sol.diagnostics.get("steps")})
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
