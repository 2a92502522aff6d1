"""Certified answers for the nested-grid backends (fd, fem): ``--tol`` for every reported quantity.

A backend of algebraic order p is solved on nested grids n_b·2^ℓ (warm-started
from the coarser level). For every reported quantity k (:mod:`edema_verify.quantities`)
the max-norm differences d₁ = ‖Q_{ℓ−1} − Q_{ℓ−2}‖, d₂ = ‖Q_ℓ − Q_{ℓ−1}‖ give the
observed ratio ρ = d₁/d₂ and the Richardson estimate of the finest answer's error

    est_k = SAFETY · d₂ / (ρ̂ − 1),   ρ̂ = clip(ρ, 1.5, 2^p),

relative to the quantity's scale; ρ̂ never exceeds the theoretical ratio, so a
sequence converging faster than theory is not trusted further than theory (a backend
may state a higher theoretical order for some quantities, ``quantity_orders``: the
values of a P2 answer converge at 3 where its recovered strains converge at 2). A
quantity is *asymptotic* when ρ ≥ 2^{p − ½} (or d₂ is at the rounding floor,
max(1e-11, 1e-3 tol) of its scale, or both differences are below tol/(10·SAFETY)
with an erratic ratio: rounding noise, whose amplitude SAFETY·max(d₁, d₂) is then
the estimate); an answer is accepted only when every quantity is asymptotic and
every estimate is ≤ tol.

**Extrapolated answers** (``extrapolate=True``, fd): E_ℓ = S_ℓ + (S_ℓ − S_{ℓ−1})/(2^p − 1)
cancels the leading error term. Its error is estimated from the next pair the
same way, est_k = 1.25 ‖E_ℓ − E_{ℓ−1}‖/(2^p − 1): if E converges at order q > p this
over-estimates by 1.25 (2^q − 1)/(2^p − 1) (2.9 for q = 3), and where extrapolation
does not help (a quantity still of order p) by 1.25. (The factor 1.25 covers the
irregular convergence of E that one triple cannot detect: fd's outflow −p′(1) on a
stiff layered scene, Lp̄ = 1e4 / 0.1 at Γ̄ = ∞, measured 0.87 without it.) The
extrapolated answer is returned when it is asymptotic and its estimate meets
tol, the plain finest answer otherwise.

**Predicted resolution.** Once a triple is asymptotic but not yet accurate enough,
the grid that meets tol/2 is predicted from the observed constant (est ∝ n^{−p},
n^{−(p+1)} for the extrapolated answer) and solved directly instead of doubling up
to it (in 1-D when it lies beyond one doubling; on 2- and 3-D grids, ``dim``, also within one
doubling where the pair costs less, and not where the doubled grid is predicted to meet tol at
no more cost): a pair (n*/2, n*) for the plain answer (its ratio was verified on the
coarse triple; the pair's difference must agree with the prediction within ×4,
else refinement continues by doubling with triple checks), a triple for the
extrapolated one. A grid already solved within REUSE (×1.15) above the predicted
first grid starts that sequence instead (one solve fewer; fd's 400 cells for a
predicted 386 on fig3). While an answer is being certified its evaluations are
kept per point set (:class:`_Memo`), so the differences, the extrapolations and
their periphery searches evaluate each answer once per probe.

:func:`certify_dynamic` does the same for the method-of-lines backends, in space
at an integrator tolerance tied to tol (rtol = tol/20). At one rtol the time error
barely changes from grid to grid, so it cancels in the spatial differences; it is
measured separately, on the accepted grid against a run at rtol/16 (error ∝ rtol),
and added; rtol is tightened if it does not fit. Rates in time-dependent fields are
irregular (the initial layer at r = 1, first order at t = 0 for a cell-centred
start), so there the observed ratio is used down to ρ = 1.5.
"""
from __future__ import annotations

import math
import time

import numpy as np

from .errors import ConvergenceError
from .quantities import dynamic_quantities, estimate_record, probe, relative_differences, steady_quantities, worst
from .solution import extrapolated

__all__ = ["certify_steady", "certify_dynamic", "SAFETY", "richardson_estimates"]

SAFETY = 1.5
SAFETY_EXT = 1.25      # extrapolated answers (the order of E is not checked within one triple)
ROUND_REL = 1e-11
MARGIN = 2.0           # predictions aim at tol / MARGIN
REUSE = 1.15          # a solved grid within this factor above a predicted base is reused
PAIR_SLACK = 2.0       # a predicted pair's estimate is at least its prediction / PAIR_SLACK
RTOL_FACTOR = 0.05     # dynamic: integrator rtol = RTOL_FACTOR · tol


def ratio_cap(order: float, quantity_orders, k) -> float:
    """The largest ratio per halving Richardson trusts for quantity k: 2^(its own theoretical
    order if the backend states one above ``order``, else ``order``)."""
    return 2.0 ** max(order, (quantity_orders or {}).get(k, order))


def richardson_estimates(d1: dict, d2: dict, order: float, tol: float, rho_min=None, quantity_orders=None) -> tuple:
    """(estimates, asymptotic flags, observed ratios) per quantity from consecutive differences.
    ``quantity_orders``: a quantity's own theoretical order where it is above ``order`` (e.g. the
    values of a P2 answer, order 3): its ratio is trusted up to 2^that instead of 2^order; the
    asymptotic test stays at ``order``."""
    est, asym, rho = {}, {}, {}
    floor = max(ROUND_REL, 1e-3 * tol)
    low = 2.0 ** (order - 0.5) if rho_min is None else rho_min
    for k, b in d2.items():
        a = d1.get(k, math.inf)
        r = a / b if b > 0 else math.inf
        rho[k] = r
        est[k] = SAFETY * b / (min(max(r, 1.5), ratio_cap(order, quantity_orders, k)) - 1.0)
        asym[k] = b <= floor or r >= low
        if _noise(a, b, r, low, tol):
            # both differences far below tol with an erratic ratio: rounding noise (e.g. u ≡ 0
            # when Γ̄ = 0), resolved; the noise amplitude bounds the error
            asym[k], est[k] = True, SAFETY * max(a, b)
    return est, asym, rho


def _noise(a, b, r, low, tol) -> bool:
    """Differences d₁ = a, d₂ = b (ratio r) that are noise: not asymptotic (b above the rounding floor,
    r < ``low``) and both far below tol (:func:`richardson_estimates`)."""
    return not (b <= max(ROUND_REL, 1e-3 * tol) or r >= low) and max(a, b) <= tol / (10.0 * SAFETY)


class _Evaluator:
    """Quantities of answers on probes, each evaluated once (references are kept, so ids stay unique)."""

    def __init__(self, fn, extra=()):
        self.fn, self.extra, self.probes, self.cache = fn, extra, {}, {}

    def probe(self, sol):
        if id(sol) not in self.probes:
            self.probes[id(sol)] = (probe(sol, self.extra), sol)
        return self.probes[id(sol)][0]

    def __call__(self, sol, on):
        key = (id(sol), id(on))
        if key not in self.cache:
            self.cache[key] = (self.fn(sol, self.probe(on)), sol, on)
        return self.cache[key][0]

    def diff(self, coarse, fine):
        """Relative differences on the coarse answer's probe, in the fine answer's scales."""
        return relative_differences(self(coarse, coarse), self(fine, coarse))


class _Memo:
    """An answer's interpolant with its evaluations kept (by the exact points asked for) while
    it is being certified: the same answer is evaluated on the same probe by the differences,
    by the extrapolated answers built on it and by their periphery searches. The arrays are
    returned read-only; :meth:`release` puts the plain interpolant back."""

    def __init__(self, sol):
        self.sol, self.fn, self.cache = sol, sol.interpolant, {}
        sol.interpolant = self

    def __call__(self, R):
        R = np.asarray(R, dtype=float)
        key = (R.shape, R.tobytes())
        out = self.cache.get(key)
        if out is None:
            out = self.fn(R)
            for v in out.values():
                if isinstance(v, np.ndarray):
                    v.flags.writeable = False
            self.cache[key] = out
        return out

    def release(self):
        self.sol.interpolant = self.fn
        self.cache = {}


def _doubling_preferred(factor: float, dim: int, order: float) -> bool:
    """Refine by doubling (its triple verifies it) rather than jump to the predicted pair (n*/2, n*),
    n* = factor·n (the finest grid so far n): in 1-D when the doubled grid meets tol/MARGIN (factor ≤ 2);
    on 2- and 3-D grids (work ∝ n^dim) when the doubled grid is predicted to meet tol (factor ≤
    2·MARGIN^(1/order)) and costs no more than the pair."""
    if dim <= 1:
        return factor <= 2.0
    return factor <= 2.0 * MARGIN ** (1.0 / order) and 2.0 ** dim <= (factor / 2.0) ** dim + factor ** dim


def _beyond(backend, tol, cells, max_cells):
    return ConvergenceError(f"{backend.name}: tolerance {tol:g} needs about {cells:.0f} cells, beyond the "
                            f"{max_cells} allowed")


def certify_steady(backend, scene, tol, solve_level, *, n0, order, extrapolate=False, max_level=12,
                   extra_points=(), quantity_orders=None, dim=1, asymptotic_order=None):
    """The certified steady answer of a nested-grid backend (module docstring); ``quantity_orders``
    as in :func:`richardson_estimates`; ``dim``: the grids' dimension (the work of grid n ∝ n^dim
    decides between doubling and a predicted pair, :func:`_doubling_preferred`); ``asymptotic_order``: the order the asymptotic
    test checks, ρ ≥ 2^(it − ½) (default ``order``; a backend whose ``order`` is a measured rate
    above its theoretical one states the theoretical one here).

    ``solve_level(n, level, guess)`` returns the verified Solution on grid (n, level)
    (n base cells refined 2^level times). Returns a Solution whose ``error_estimate``
    holds one relative estimate per reported quantity; raises ConvergenceError when
    tol is not reached within n0·2^max_level cells.
    """
    t_start = time.perf_counter()
    Q = _Evaluator(steady_quantities, extra_points)
    history, work = [], {"setup": 0.0}
    max_cells = n0 * 2 ** max_level
    top = 2.0 ** order
    low = 2.0 ** ((order if asymptotic_order is None else asymptotic_order) - 0.5)   # the asymptotic test

    memos, solved = [], {}

    def run(n, level, guess):
        if n * 2 ** level > max_cells:
            raise _beyond(backend, tol, n * 2 ** level, max_cells)
        s = solve_level(n, level, guess)
        work["setup"] += s.setup_time
        if callable(getattr(s, "interpolant", None)):       # a Solution (other geometries evaluate their own way)
            memos.append(_Memo(s))
        solved[n * 2 ** level] = s
        return s

    def finish(sol, est, method, seq):
        for m in memos:
            m.release()
        sol.error_estimate = estimate_record(est, method, history=history,
                                             grids=[s.resolution.get("n", 0) * 2 ** s.resolution.get("level", 0)
                                                    for s in seq])
        sol.setup_time, sol.solve_time = work["setup"], time.perf_counter() - t_start - work["setup"]
        return sol

    def record(kind, seq, est, rho=None, **more):
        k = max(est, key=est.get)
        # n: the cells of the sequence's first grid, level: refinements from it (a reused grid
        # (REUSE) starts a sequence whatever its own level)
        lv = lambda s: s.resolution.get("level", 0)
        history.append({"kind": kind, "n": seq[0].resolution.get("n", 0) * 2 ** lv(seq[0]),
                        "level": lv(seq[-1]) - lv(seq[0]),
                        "estimate": worst(est), "worst": k, "rho": None if rho is None else rho[k], **more})

    n_b, level, seq, predicted, noise = n0, 0, [], None, set()
    while True:
        seq.append(run(n_b, level, seq[-1] if seq else None))
        level += 1
        if len(seq) == 2 and predicted is not None:      # a predicted pair: ratio verified on the triple before
            d2 = Q.diff(seq[-2], seq[-1])
            pair = {k: SAFETY * v / (ratio_cap(order, quantity_orders, k) - 1.0) for k, v in d2.items()}
            floor = max(ROUND_REL, 1e-3 * tol)
            agrees = all(pair[k] <= 4.0 * predicted[k] or d2[k] <= floor for k in pair)
            # a pair difference well below the verified prediction may be a lucky crossing
            # (irregular convergence, e.g. a boundary flux): the prediction bounds it from below
            # (a quantity at its noise level: the whole noise amplitude)
            est = {k: max(pair[k], predicted[k] if k in noise else predicted[k] / PAIR_SLACK) for k in pair}
            record("predicted pair", seq, est, agrees_with_prediction=agrees)
            if agrees and worst(est) <= tol:
                return finish(seq[-1], est, "richardson (pair at the predicted grid; ratio verified on the "
                                            "coarser triple)", seq)
            continue
        if len(seq) < 3:
            continue
        d1, d2 = Q.diff(seq[-3], seq[-2]), Q.diff(seq[-2], seq[-1])
        est, asym, rho = richardson_estimates(d1, d2, order, tol, rho_min=low, quantity_orders=quantity_orders)
        record("triple", seq, est, rho, asymptotic=all(asym.values()))
        ext_est = None
        if extrapolate and all(asym.values()):
            E1, E2 = extrapolated(seq[-2], seq[-3], order), extrapolated(seq[-1], seq[-2], order)
            ext_est = {k: SAFETY_EXT * v / (top - 1.0) for k, v in Q.diff(E1, E2).items()}
            history[-1]["extrapolated_estimate"] = worst(ext_est)
            if worst(ext_est) <= tol and worst(ext_est) < worst(est):
                return finish(E2, ext_est, "richardson-extrapolated (error from the next-coarser "
                                           "extrapolation)", seq)
        if not all(asym.values()):
            continue
        if worst(est) <= tol:
            return finish(seq[-1], est, "richardson", seq)
        # asymptotic, not accurate enough: jump to the grid predicted to meet tol / MARGIN
        n_fin = n_b * 2 ** (level - 1)
        if ext_est is not None:
            factor = max((v * MARGIN / tol) ** (1.0 / (order + 1.0)) for v in ext_est.values())
        else:
            factor = max((v * MARGIN / tol) ** (1.0 / order) for v in est.values())
        if _doubling_preferred(factor, dim, order + (ext_est is not None)):
            continue
        n_target = n_fin * factor
        if n_target > max_cells:
            raise _beyond(backend, tol, n_target, max_cells)
        guess = seq[-1]
        if ext_est is not None:                          # a triple ending at n_target
            n_b, predicted = max(1, int(math.ceil(n_target / 4.0))), None
        else:                                            # a pair ending at n_target
            n_b = max(1, int(math.ceil(n_target / 2.0)))
            # noise does not fall with the grid: its estimate is carried over unscaled
            noise = {k for k in est if _noise(d1.get(k, math.inf), d2[k], rho[k], low, tol)}
            predicted = {k: est[k] if k in noise else est[k] * (n_fin / (2.0 * n_b)) ** order for k in est}
        # a grid already solved at most REUSE above the predicted base starts the new sequence
        # (its finest grid is then n_target at most REUSE larger): one solve fewer. Only the
        # extrapolated triple can reuse one: a pair's base ceil(n_target / 2) exceeds n_fin, the
        # finest grid solved so far
        near = [c for c in solved if n_b <= c <= REUSE * n_b]
        if near:
            s0 = solved[min(near)]
            n_b, level = s0.resolution.get("n"), s0.resolution.get("level")
            seq = [s0]
            level += 1
            continue
        seq = [run(n_b, 0, guess)]
        level = 1


def certify_dynamic(backend, scene, tol, solve_level, *, n0, order, times, max_level=7):
    """The certified dynamic answer of a method-of-lines backend (module docstring).

    ``solve_level(n, level, rtol)`` returns the DynamicSolution on grid (n, level);
    the estimate covers every field over ``times`` and t_ss."""
    t_start = time.perf_counter()
    times = np.asarray(times, dtype=float)
    rtol = max(RTOL_FACTOR * tol, 1e-13)
    Q = _Evaluator(lambda sol, R: dynamic_quantities(sol, R, times))
    seq, history, work = [], [], {"setup": 0.0}
    max_cells = n0 * 2 ** max_level
    n_b, level = n0, 0
    while True:
        if n_b * 2 ** level > max_cells:
            last = history[-1] if history else None
            raise ConvergenceError(f"{backend.name}: dynamic tolerance {tol:g} not reached within {max_cells} cells"
                                   + (f" (last estimate {last['estimate']:.2e} in {last['worst']})" if last else ""))
        s = solve_level(n_b, level, rtol)
        work["setup"] += s.setup_time
        seq.append(s)
        level += 1
        if len(seq) < 3:
            continue
        d1, d2 = Q.diff(seq[-3], seq[-2]), Q.diff(seq[-2], seq[-1])
        est, asym, rho = richardson_estimates(d1, d2, order, tol, rho_min=1.5)
        k = max(est, key=est.get)
        history.append({"n": s.resolution.get("n"), "level": level - 1, "estimate": worst(est), "worst": k,
                        "rho": rho[k], "asymptotic": all(asym.values())})
        if all(asym.values()) and worst(est) <= tol:
            # the time error hardly changes between grids at one rtol, so it cancels in the
            # differences: measure it on the finest grid against rtol/16 (error ∝ rtol)
            for _ in range(4):
                tight = solve_level(n_b, level - 1, rtol / 16.0)
                work["setup"] += tight.setup_time
                dt = Q.diff(s, tight)
                t_est = {k: SAFETY * v * 16.0 / 15.0 for k, v in dt.items()}
                total = {k: est[k] + t_est.get(k, 0.0) for k in est}
                history.append({"n": s.resolution.get("n"), "rtol": rtol, "time_estimate": worst(t_est),
                                "estimate": worst(total), "worst": max(total, key=total.get)})
                if worst(total) <= tol:
                    s.error_estimate = estimate_record(
                        total, "richardson in space plus the time error against rtol/16 on the finest grid",
                        rtol=rtol, times=times.tolist(), space=worst(est), time=worst(t_est), history=history)
                    s.setup_time, s.solve_time = work["setup"], time.perf_counter() - t_start - work["setup"]
                    return s
                rtol = max(rtol * min(1.0 / 16.0, 0.5 * (tol - worst(est)) / worst(t_est)), 1e-14)
                s = tight if rtol == tight.resolution.get("rtol") else solve_level(n_b, level - 1, rtol)
                work["setup"] += s.setup_time
            raise ConvergenceError(f"{backend.name}: the time error ({worst(t_est):.2e}) is not brought under "
                                   f"tol {tol:g} by rtol {rtol:.1e}")
        if all(asym.values()):
            factor = max((v * MARGIN / tol) ** (1.0 / order) for v in est.values())
            if factor > 2.0:
                n_t = n_b * 2 ** (level - 1) * factor
                if n_t > max_cells:
                    raise ConvergenceError(f"{backend.name}: dynamic tolerance {tol:g} needs about {n_t:.0f} "
                                           f"cells, beyond the {max_cells} allowed")
                n_b, level, seq = max(1, int(math.ceil(n_t / 4.0))), 0, []
