"""The stiff/extreme robustness sweep: every backend on a grid of hard scenes.

Each case is solved by every backend at ``tol``. The outcome is ``verified``
(the backend's own checks passed), ``failed loudly`` (ConvergenceError) or
``unsupported``. Verified answers are compared with the best independent
answer: the exact solution in small strain; in finite strain the spectral
solution at tol 1e-11 (for spectral itself: fd at tol 1e-8). A verified answer
whose error exceeds ``max(10 tol, 3 × its own estimate) + the reference's
uncertainty`` is a **silent wrong answer** — a bug, counted separately.
"""
from __future__ import annotations

import math
import time
from itertools import product

import numpy as np

from .norms import field_scale

__all__ = ["stress_cases", "run_stress", "summarise"]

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


def _reference(case):
    """(evaluation on the probe, uncertainty, source) of the best independent answer."""
    from .api import solve
    sc = _scene(case)
    P = _probe(sc)
    if sc.kinematics == "small":
        from .exact import ExactSmallStrain
        return ExactSmallStrain(sc).eval(P), 1e-12, "exact"
    s = solve(sc, "spectral", tol=1e-11)
    return s.eval(P), s.error_estimate["relative"], "spectral tol 1e-11"


def _rel(a, b):
    return max(float(np.max(np.abs(a[k] - b[k]))) / field_scale(b[k], b["p"]) for k in ("p", "u"))


def stress_task(case, backend, tol=TOL, budget=5.0):
    """One backend on one case; never raises for solver failures (they are outcomes)."""
    from .api import get_backend
    from .backends.base import Unsupported
    from .newton import ConvergenceError
    import warnings
    sc = _scene(case)
    row = {**case, "gamma": "inf" if math.isinf(case["gamma"]) else case["gamma"], "backend": backend}
    be = get_backend(backend)
    opts = {"time_budget": budget} if backend == "collocation" else {}
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            s = be.solve(sc, tol=tol, **opts)
    except Unsupported as exc:
        return {**row, "outcome": "unsupported", "message": str(exc)}
    except ConvergenceError as exc:
        return {**row, "outcome": "failed loudly", "message": str(exc)[:200], "time_s": time.perf_counter() - t0}
    wall = time.perf_counter() - t0
    row.update(outcome="verified", time_s=wall, iterations=int(s.iterations),
               estimate=float(s.error_estimate["relative"]))
    try:
        if backend == "spectral" and sc.kinematics == "finite":
            from .api import solve
            f = solve(sc, "fd", tol=1e-8)
            ref, unc, src = f.eval(_probe(sc)), 3 * f.error_estimate["relative"], "fd tol 1e-8"
        else:
            ref, unc, src = _reference(case)
    except ConvergenceError as exc:
        return {**row, "error": None, "reference": f"none ({str(exc)[:80]})", "wrong": False}
    err = _rel(s.eval(_probe(sc)), ref)
    allowed = max(10 * tol, 3 * row["estimate"]) + unc
    row.update(error=err, reference=src, allowed=allowed, wrong=bool(err > allowed))
    return row


def run_stress(executor=None, quick=False, backends=None):
    """Rows for every (case, backend); the sweep runs through ``executor.map``."""
    from .api import backend_names
    backends = backends or backend_names()
    jobs = [(c, b) for c in stress_cases(quick) for b in backends]
    mapper = map if executor is None else executor.map
    rows = list(mapper(stress_task, [j[0] for j in jobs], [j[1] for j in jobs]))
    return rows


def summarise(rows):
    """Per backend: verified / failed loudly / unsupported / silent wrong counts, worst error."""
    out = {}
    for r in rows:
        d = out.setdefault(r["backend"], {"verified": 0, "failed loudly": 0, "unsupported": 0,
                                          "silent wrong": 0, "worst_error": 0.0, "time_s": 0.0})
        d[r["outcome"]] += 1
        if r.get("wrong"):
            d["silent wrong"] += 1
        if r.get("error") is not None:
            d["worst_error"] = max(d["worst_error"], r["error"])
        d["time_s"] += r.get("time_s", 0.0)
    return out
