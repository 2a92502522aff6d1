"""The backend contract and the bookkeeping every backend shares.

A backend is a class with

1. ``name``: the registry key;
2. ``serves``: the set of (kinematics, regime) pairs it can solve;
3. ``orders``: the convergence orders it must show, per norm (``"max"``, ``"L2"``,
   ``"H1"``), read by the convergence tests and studies (dynamic backends also
   declare ``dynamic_orders``, per field: ``{"p": {...}, "u": {...}}``; a backend
   converging geometrically in N declares ``convergence = "exponential"``);
4. ``_solve(scene, n, level=0, guess=None, **options) -> Solution`` for a fixed
   resolution (``n`` base cells, refined ``2**level`` times; successive levels must
   nest); ``guess`` is a coarser Solution to start from (nested iteration),
   raising :class:`~edema_verify.newton.ConvergenceError` on any failure;
5. optionally ``_solve_tol(scene, tol, **options)``; the default refines by
   levels until a Richardson estimate from three nested levels meets ``tol``.

:meth:`Backend.solve` checks the scene is served (else :class:`Unsupported`),
dispatches on ``n``/``tol``, and :func:`richardson` attaches ``error_estimate``.
"""
from __future__ import annotations

import math

import numpy as np

from edema_verify.newton import ConvergenceError
from edema_verify.norms import field_scale, max_abs

__all__ = ["Backend", "Unsupported", "compare_points", "field_differences"]


class Unsupported(Exception):
    """The backend cannot serve this scene (CLI exit 2)."""


def compare_points(sol) -> np.ndarray:
    """The solution's nodes plus three interior points per cell (catches errors between nodes)."""
    R = np.unique(np.asarray(sol.R, dtype=float))
    a, b = R[:-1], R[1:]
    inner = [a + f * (b - a) for f in (0.25, 0.5, 0.75)]
    return np.sort(np.concatenate([R] + inner))


def field_differences(s1, s2, R) -> dict:
    e1, e2 = s1.eval(R), s2.eval(R)
    return {k: max_abs(e1[k], e2[k]) for k in ("p", "u")}


class Backend:
    name = "base"
    serves: frozenset = frozenset()
    orders: dict = {}
    default_n = 100
    tol_n = 16
    max_level = 12

    def check(self, scene):
        key = (scene.kinematics, scene.regime)
        if key not in self.serves:
            raise Unsupported(f"backend {self.name!r} cannot serve {scene.regime} {scene.kinematics}-strain "
                              f"scenes (serves: {', '.join(f'{r} {k}' for k, r in sorted(self.serves))})")

    def solve(self, scene, n=None, tol=None, **options):
        self.check(scene)
        if n is not None and tol is not None:
            raise ValueError("give n or tol, not both")
        if tol is not None:
            if not (tol > 0 and math.isfinite(tol)):
                from edema_verify.scene import ValidationError
                raise ValidationError(f"tol must be finite and > 0, got {tol}")
            return self._solve_tol(scene, float(tol), **options)
        n = self.default_n if n is None else int(n)
        if n < 1:
            from edema_verify.scene import ValidationError
            raise ValidationError(f"n must be an integer >= 1, got {n}")
        return self._solve(scene, n, **options)

    def _solve(self, scene, n, level=0, **options):
        raise NotImplementedError

    def _solve_tol(self, scene, tol, **options):
        return richardson(self, scene, tol, **options)


def _scale(sol, key):
    return field_scale(getattr(sol, key), sol.p)


def richardson(backend, scene, tol, *, n0=None, **options):
    """Refine nested levels until the estimated relative max error in p and u ≤ tol.

    With d₁, d₂ the max differences between levels (ℓ−2, ℓ−1) and (ℓ−1, ℓ), the
    observed ratio ρ = d₁/d₂ gives err(ℓ) ≈ d₂/(ρ̂ − 1), ρ̂ = clip(ρ, 1.5, 2^order):
    never more optimistic than the theoretical order. Accepts only when ρ is
    within a factor 2^{±0.5} of 2^order (asymptotic range), unless d₂ is already at
    the rounding floor, max(1e-11, 1e-3 tol) times the field's scale.
    """
    n0 = backend.tol_n if n0 is None else n0
    order = float(backend.orders.get("max", backend.orders.get("L2", 2.0)))
    sols, diffs = [], []
    setup = solve = 0.0
    for level in range(backend.max_level + 1):
        s = backend._solve(scene, n0, level=level, guess=sols[-1] if sols else None, **options)
        setup += s.setup_time
        solve += s.solve_time
        sols.append(s)
        if len(sols) >= 2:
            diffs.append(field_differences(sols[-2], s, compare_points(sols[-2])))
        if len(diffs) < 2:
            continue
        est, ok = {}, True
        for k in ("p", "u"):
            d1, d2 = diffs[-2][k], diffs[-1][k]
            if d2 == 0.0:
                est[k] = 0.0
                continue
            rho = d1 / d2
            rho_hat = min(max(rho, 1.5), 2.0 ** order)
            est[k] = d2 / (rho_hat - 1.0)
            if d2 > max(1e-11, 1e-3 * tol) * _scale(s, k) and not (2 ** (order - 0.5) <= rho <= 2 ** (order + 0.5)):
                ok = False
        rel = max(est[k] / _scale(s, k) for k in est)
        if ok and rel <= tol:
            s.error_estimate = {"p": est["p"], "u": est["u"], "relative": rel, "method": "richardson"}
            s.setup_time, s.solve_time = setup, solve
            s.diagnostics["levels_used"] = level + 1
            return s
    raise ConvergenceError(f"{backend.name}: tolerance {tol:g} not reached by level {backend.max_level} "
                           f"(last differences p {diffs[-1]['p']:.3e}, u {diffs[-1]['u']:.3e})")
