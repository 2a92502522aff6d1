"""Convergence studies: run a backend over a refinement sequence, measure errors
in stated norms, detect pre-asymptotic and round-off points, fit observed orders.

Norms (R² weight of the spherical volume element): ``max`` = max over a dense
probe set, ``L2`` = (∫ R² e² dR)^½, ``H1`` = the same of the derivative error.
Points whose error is within 1e3·eps of the field scale are round-off limited
and dropped; of the rest, leading points are dropped while the pairwise rate
differs from the last pairwise rate by more than 0.2 (pre-asymptotic, in the
spirit of Celik et al. 2008's asymptotic-range check). The order is the
least-squares slope over the points that remain (at least 4 are required to
report a fit).

Backends that declare ``convergence = "exponential"`` (spectral) are refined in
the number of points N instead; their "order" is the geometric rate, decades of
error gained per added point (least squares of log₁₀ err against N over the
points above round-off).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .norms import field_scale, fit_order, pairwise_orders, weighted_l2

__all__ = ["Study", "convergence_study", "select_asymptotic", "resolutions", "exponential_rate",
           "supported_pairs", "time_convergence_study", "TimeStudy", "convergence_markdown", "order_text", "order_matches"]

PROBE = np.linspace(0.0, 1.0, 20001)

def resolutions(backend, n0=None, levels=None, dynamic=False):
    """[(n, level)] of a backend's convergence study: its declared ``refinement`` (a base n
    refined 2^level times) or, for exponential methods, its explicit list of N."""
    ref = backend.dynamic_refinement if dynamic else backend.refinement
    if isinstance(ref, (list, tuple)) and not (len(ref) == 2 and isinstance(ref[1], range)):
        if levels is None:
            return [(int(n), 0) for n in ref]
        ref = (ref[0], levels)
    base, lev = ref
    base = n0 or base
    return [(base, L) for L in (levels if levels is not None else lev)]


def exponential_rate(N, err, scale):
    """Decades of error gained per added point, over the points above round-off."""
    use = [i for i, e in enumerate(err) if e > 1e3 * np.finfo(float).eps * scale]
    if len(use) < 2:
        return None, use
    slope = np.polyfit(np.asarray(N, dtype=float)[use], np.log10(np.asarray(err)[use]), 1)[0]
    return float(-slope), use


@dataclass
class Study:
    backend: str
    case: str
    h: list
    errors: dict                 # (field, norm) -> list of errors
    times: list
    orders: dict = field(default_factory=dict)       # (field, norm) -> fitted order or None
    pairwise: dict = field(default_factory=dict)
    used: dict = field(default_factory=dict)         # (field, norm) -> indices used in the fit
    expected: dict = field(default_factory=dict)     # norm -> theoretical order
    kind: str = "algebraic"                          # or "exponential": orders are decades per point
    expected_by_field: dict = field(default_factory=dict)   # (field, norm) -> theoretical order

    def expected_order(self, fld, norm):
        return self.expected_by_field.get((fld, norm), self.expected.get(norm))

    def table_rows(self):
        rows = []
        for (fld, norm), errs in self.errors.items():
            rows.append({"backend": self.backend, "case": self.case, "field": fld, "norm": norm,
                         "expected": ("exponential" if self.kind == "exponential" else self.expected_order(fld, norm)),
                         "observed": self.orders.get((fld, norm)),
                         "points_used": len(self.used.get((fld, norm), [])),
                         "pairwise": self.pairwise.get((fld, norm)), "errors": errs})
        return rows


def order_text(expected) -> str:
    """A declared order as text: a number, a range (lo, hi), or 'exponential'."""
    if expected is None or isinstance(expected, str):
        return str(expected)
    if isinstance(expected, (tuple, list)):
        return f"{expected[0]:g}–{expected[1]:g}"
    return f"{expected:g}"


def order_matches(observed, expected, slack=0.15) -> bool:
    """Is an observed order within ``slack`` of a declared one (a number, or a range (lo, hi)
    for rates that lie between two orders before the asymptotic range)?"""
    if observed is None:
        return False
    if isinstance(expected, (tuple, list)):
        return expected[0] - slack <= observed <= expected[1]
    return abs(observed - expected) <= slack


def select_asymptotic(h, err, scale, tol=0.2):
    """Indices of the asymptotic, non-round-off points of an error sequence."""
    idx = [i for i, e in enumerate(err) if e > 1e3 * np.finfo(float).eps * scale]
    if len(idx) < 3:
        return idx
    hh, ee = np.asarray(h)[idx], np.asarray(err)[idx]
    rates = pairwise_orders(hh, ee)
    last = rates[-1]
    start = 0
    while start < len(rates) - 1 and abs(rates[start] - last) > tol:
        start += 1
    return idx[start:]


#: dynamic studies: errors are the worst over these times; the integrator's
#: rtol is far below the spatial error so that only space is refined
DYNAMIC_TIMES = np.array([0.25, 0.5, 1.0])
DYNAMIC_RTOL = 1e-11


def _errors_into(errors, g, exact, norms):
    """Append the errors of evaluation g against exact (rows = times, worst row kept)."""
    for f in ("p", "u"):
        d = np.atleast_2d(g[f] - exact[f])
        dd = np.atleast_2d(g["d" + f] - exact["d" + f])
        for nm in norms:
            if nm == "max":
                v = np.max(np.abs(d))
            elif nm == "L2":
                v = max(weighted_l2(PROBE, row) for row in d)
            else:
                v = max(weighted_l2(PROBE, row) for row in dd)
            errors[(f, nm)].append(float(v))


def convergence_study(backend_name: str, case_name, *, n0=None, levels=None) -> Study:
    """Space refinement on a manufactured case (a name, or a Case / DynamicCase object;
    steady, or dynamic at fixed tight rtol)."""
    from .api import get_backend
    from .manufactured import cases
    be = get_backend(backend_name)
    if isinstance(case_name, str):
        dynamic = case_name in cases.dynamic_names()
        case = cases.dynamic_case(case_name) if dynamic else cases.case(case_name)
    else:
        case = case_name
        dynamic = isinstance(case, cases.DynamicCase)
        case_name = case.name
    be.check(case.scene)
    kind = getattr(be, "convergence", "algebraic")
    exact = case.exact(PROBE, DYNAMIC_TIMES) if dynamic else case.exact(PROBE)
    declared = be.dynamic_orders if dynamic else {f: be.orders for f in ("p", "u")}
    norms = [k for k in ("max", "L2", "H1") if k in declared["p"]] or ["max", "L2"]
    errors = {(f, nm): [] for f in ("p", "u") for nm in norms}
    h, times, prev = [], [], None
    seq = resolutions(be, n0, levels, dynamic=dynamic)
    for base, L in seq:
        t0 = time.perf_counter()
        if dynamic:
            sol = be.solve(case.scene, n=base, level=L, rtol=DYNAMIC_RTOL)
        else:
            sol = prev = be.solve(case.scene, n=base, level=L, guess=prev)
        times.append(time.perf_counter() - t0)
        h.append(1.0 / (base * 2 ** L))
        _errors_into(errors, sol.eval(PROBE, DYNAMIC_TIMES) if dynamic else sol.eval(PROBE), exact, norms)
    st = Study(backend=be.name, case=case_name, h=h, errors=errors, times=times,
               expected={nm: be.orders.get(nm) for nm in norms}, kind=kind,
               expected_by_field={(f, nm): declared[f].get(nm) for f in ("p", "u") for nm in norms})
    for key, errs in errors.items():
        scale = field_scale(exact[key[0]], exact["p"])
        if kind == "exponential":
            st.orders[key], st.used[key] = exponential_rate(1.0 / np.asarray(h), errs, scale)
            st.pairwise[key] = []
            continue
        use = select_asymptotic(h, errs, scale)
        st.used[key] = use
        st.pairwise[key] = pairwise_orders(h, errs) if min(errs) > 0 else []
        st.orders[key] = (fit_order(np.asarray(h)[use], np.asarray(errs)[use]) if len(use) >= 4 else None)
    return st


def supported_pairs(backends=None):
    """(backend, manufactured case) for every given (default: registered) backend and every
    case whose kinematics and regime it serves (none for a backend that declines forcing or
    is adaptive only: it has no fixed-resolution study of a manufactured case)."""
    from .api import backend_names, get_backend
    from .manufactured import cases
    pairs = []
    for b in backends or backend_names("radial"):
        be = get_backend(b)
        b = b if isinstance(b, str) else be
        if not getattr(be, "forcing", True) or getattr(be, "adaptive", False):
            continue
        pairs += [(b, name) for name in cases.names()
                  if (cases.case_kinematics(name), "steady") in be.serves]
        if ("small", "dynamic") in be.serves:
            pairs += [(b, name) for name in cases.dynamic_names()]
    return pairs


def convergence_markdown(rows) -> str:
    """The convergence table (Markdown) of :meth:`Study.table_rows` rows."""
    lines = ["| backend | case | field | norm | expected | observed | points |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        obs = "—" if r["observed"] is None else f"{r['observed']:.3f}"
        exp = order_text(r["expected"])
        if r["expected"] == "exponential" and r["observed"] is not None:
            obs += " decades/point"
        lines.append(f"| {r['backend']} | {r['case']} | {r['field']} | {r['norm']} | {exp} | {obs} | "
                     f"{r['points_used']} |")
    return "\n".join(lines) + "\n"


@dataclass
class TimeStudy:
    backend: str
    case: str
    n: int
    rows: list                   # rtol, time_error, total_error, wall_s, steps


def time_convergence_study(backend_name: str, case_name: str, *, n=80, rtols=(1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9),
                           reference_rtol=1e-12) -> TimeStudy:
    """Integrator tolerance against error on a fixed grid: the time error is measured
    against the same grid at ``reference_rtol`` (space error cancels), the total
    error against the manufactured solution; wall time is the solve's own."""
    from .api import get_backend
    from .manufactured import cases
    be = get_backend(backend_name)
    case = cases.dynamic_case(case_name)
    ref = be.solve(case.scene, n=n, rtol=reference_rtol).eval(PROBE, DYNAMIC_TIMES)
    exact = case.exact(PROBE, DYNAMIC_TIMES)
    scale = field_scale(exact["p"], exact["p"])
    rows = []
    for rtol in rtols:
        s = be.solve(case.scene, n=n, rtol=rtol)
        g = s.eval(PROBE, DYNAMIC_TIMES)
        rows.append({"rtol": rtol, "time_error": float(np.max(np.abs(g["p"] - ref["p"]))) / scale,
                     "total_error": float(np.max(np.abs(g["p"] - exact["p"]))) / scale,
                     "wall_s": s.wall_time, "steps": s.diagnostics["steps"]})
    return TimeStudy(backend=backend_name, case=case_name, n=n, rows=rows)
