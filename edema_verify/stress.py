"""The stiff/extreme robustness sweep: every backend on a grid of hard scenes.

Each case is solved by every backend at ``tol``. The outcome is ``verified``
(the backend's own checks passed), ``failed loudly`` (ConvergenceError) or
``unsupported``. Verified answers are compared with the best independent
answer: the exact solution in small strain; in finite strain the first of
spectral (tol 1e-10), fem, fd (tol 1e-8) that is not the backend itself and
converges. A verified answer with no reference is counted as unchecked. A verified answer
whose error exceeds ``max(10 tol, 3 × its own estimate) + the reference's
uncertainty`` is a **silent wrong answer** — a bug, counted separately.
"""
from __future__ import annotations

import math
import time
from itertools import product

import numpy as np

from .norms import relative_fields

__all__ = ["stress_cases", "stress_case", "run_stress", "summarise", "stress_markdown"]

TOL = 1e-6
LP_FULL = (1e-6, 1e-2, 1.0, 1e2, 1e4, 1e6)
GAMMA_FULL = (0.0, 1e-8, 1.0, 1e8, math.inf)
# (Y, R_damage, Lp_healthy): the paper's load and geometry, a large load, a damaged core near 0
# and near 1, and uniform tissue (Lp_healthy = Lp_damaged: the boundary layer sits at R = 1)
SHAPES_FULL = ((1.0, 0.2, 0.1), (30.0, 0.2, 0.1), (1.0, 0.02, 0.1), (1.0, 0.98, 0.1), (1.0, 0.5, None))
LP_QUICK, GAMMA_QUICK = (1e-6, 1.0, 1e4, 1e6), (0.0, 1e-8, 1.0, math.inf)
SHAPES_QUICK = ((1.0, 0.2, 0.1), (30.0, 0.02, 0.1), (1.0, 0.5, None))
PROBE = np.linspace(0.0, 1.0, 4001)


def stress_cases(quick=False):
    """Case dicts: kinematics, Lp_damaged, Lp_healthy, gamma, Y, R_damage."""
    lps, gs, shapes = (LP_QUICK, GAMMA_QUICK, SHAPES_QUICK) if quick else (LP_FULL, GAMMA_FULL, SHAPES_FULL)
    kins = ("finite",) if quick else ("finite", "small")
    return [{"kinematics": k, "Lp_damaged": lp, "Lp_healthy": lp if lh is None else lh, "gamma": g, "Y": Y,
             "R_damage": rd} for k, lp, g, (Y, rd, lh) in product(kins, lps, gs, shapes)]


def _scene(case):
    from .scene import named_scene
    return named_scene("fig3", **case)


def _probe(scene):
    """Uniform points plus dense clusters at the damage front and at R = 1 (where boundary layers live)."""
    rd = scene.edges[0]
    w = min(rd, 1 - rd) * 0.5
    return np.unique(np.concatenate([PROBE, rd + np.linspace(-w, w, 2001), np.linspace(0.98, 1.0, 2001)]))


#: independent answers tried in order (backend, tol, uncertainty factor on its own estimate)
REFERENCES = (("spectral", 1e-10, 1.0), ("fem", 1e-8, 3.0), ("fd", 1e-8, 3.0))


def _references(sc, P):
    """Lazily built best independent answers on the probe P: ``ref(backend)`` returns
    (evaluation, uncertainty, source) from the first of :data:`REFERENCES` that is not
    ``backend`` itself and converges (the exact solution in small strain); each is
    computed at most once per case. Raises ConvergenceError when none converges."""
    from .api import solve
    from .newton import ConvergenceError
    cache = {}

    def ref(backend):
        if sc.kinematics == "small":
            if "exact" not in cache:
                from .exact import ExactSmallStrain
                cache["exact"] = (ExactSmallStrain(sc).eval(P), 1e-12, "exact")
            return cache["exact"]
        errors = []
        for name, tol, factor in REFERENCES:
            if name == backend:
                continue
            if name not in cache:
                try:
                    s = solve(sc, name, tol=tol)
                    cache[name] = (s.eval(P), factor * s.error_estimate["relative"], f"{name} tol {tol:g}")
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
    from .backends.base import Unsupported
    from .newton import ConvergenceError
    opts = {"time_budget": budget} if backend == "collocation" else {}
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            s = get_backend(backend).solve(sc, tol=tol, **opts)
    except Unsupported as exc:
        return {"outcome": "unsupported", "message": str(exc)}, None
    except ConvergenceError as exc:
        return {"outcome": "failed loudly", "message": str(exc)[:200], "time_s": time.perf_counter() - t0}, None
    return {"outcome": "verified", "time_s": time.perf_counter() - t0, "iterations": int(s.iterations),
            "estimate": float(s.error_estimate["relative"])}, s


def stress_case(case, backends, tol=TOL, budget=5.0):
    """Every backend on one case (the references are built once and shared)."""
    from .newton import ConvergenceError
    sc = _scene(case)
    P = _probe(sc)
    ref = _references(sc, P)
    base = {**case, "gamma": "inf" if math.isinf(case["gamma"]) else case["gamma"]}
    rows = []
    for backend in backends:
        row, s = _outcome(sc, backend, tol, budget)
        row = {**base, "backend": backend, **row}
        if s is not None:
            try:
                r, unc, src = ref(backend)
            except ConvergenceError as exc:
                row.update(error=None, reference=f"none ({str(exc)[:80]})", wrong=False)
            else:
                err = max(relative_fields(s.eval(P), r).values())
                allowed = max(10 * tol, 3 * row["estimate"]) + unc
                row.update(error=err, reference=src, allowed=allowed, wrong=bool(err > allowed))
        rows.append(row)
    return rows


def run_stress(executor=None, quick=False, backends=None):
    """Rows for every (case, backend); the sweep runs a case per task through ``executor.map``."""
    from .api import backend_names
    backends = list(backends or backend_names())
    cases = stress_cases(quick)
    mapper = map if executor is None else executor.map
    return [row for rows in mapper(stress_case, cases, [backends] * len(cases)) for row in rows]


def summarise(rows):
    """Per backend: verified / failed loudly / unsupported / silent wrong / unchecked (verified,
    but no independent reference converged) counts, worst error."""
    out = {}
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
        d["time_s"] += r.get("time_s", 0.0)
    return out


def stress_markdown(rows, summary):
    """The sweep's summary and full table (also used by the report)."""
    L = ["| backend | verified | failed loudly | unsupported | silent wrong | unchecked | worst error | total time [s] |",
         "|---|---|---|---|---|---|---|---|"]
    for b, d in summary.items():
        L.append(f"| {b} | {d['verified']} | {d['failed loudly']} | {d['unsupported']} | {d['silent wrong']} | "
                 f"{d['unchecked']} | "
                 f"{d['worst_error']:.1e} | {d['time_s']:.1f} |")
    L += ["", "| kinematics | Lp̄ damaged | Lp̄ healthy | Γ̄ | Ȳ | R_d | backend | outcome | error | estimate | iterations | time [s] |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    f = lambda v, fmt=".1e": "—" if v is None else format(v, fmt)
    for r in rows:
        out = r["outcome"] + (" **WRONG**" if r.get("wrong") else "")
        L.append(f"| {r['kinematics']} | {r['Lp_damaged']:g} | {r['Lp_healthy']:g} | {r['gamma']} | {r['Y']:g} | {r['R_damage']:g} | "
                 f"{r['backend']} | {out} | {f(r.get('error'))} | {f(r.get('estimate'))} | "
                 f"{r.get('iterations', '—')} | {f(r.get('time_s'), '.3f')} |")
    return "\n".join(L) + "\n"
