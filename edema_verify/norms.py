"""Error norms and observed-order fits: the one place they live."""
from __future__ import annotations

import numpy as np

__all__ = ["max_abs", "relative_max", "field_scale", "relative_fields", "weighted_l2", "fit_order", "pairwise_orders"]


def max_abs(a, b=None) -> float:
    d = np.asarray(a) if b is None else np.asarray(a) - np.asarray(b)
    return float(np.max(np.abs(d))) if d.size else 0.0


def relative_max(num, ref) -> float:
    """max|num − ref| / max|ref|; the absolute error where ref is identically zero."""
    scale = max_abs(ref)
    err = max_abs(num, ref)
    return err / scale if scale > 0 else err


SCALE_FLOOR = 1e-4


def field_scale(values, p_values) -> float:
    """Scale for relative errors of a field: its max, floored at 1e-4 max|p|, so that a
    field that is (nearly) identically zero, such as u when Γ̄ = 0, is measured against
    the pressure scale instead of its own rounding noise."""
    return max(max_abs(values), SCALE_FLOOR * max_abs(p_values), 1e-300)


def relative_fields(a: dict, ref: dict, keys=("p", "u")) -> dict:
    """Per field, max|a − ref| / field_scale(ref) (evaluations as dicts of arrays)."""
    return {k: max_abs(a[k], ref[k]) / field_scale(ref[k], ref["p"]) for k in keys}


def weighted_l2(R, v, w=None) -> float:
    """(∫₀¹ R² v² dR)^{1/2} by the trapezoidal rule on the (dense, sorted) points R."""
    R = np.asarray(R, dtype=float)
    v = np.asarray(v, dtype=float)
    return float(np.sqrt(np.trapezoid(R * R * v * v, R)))


def fit_order(h, err) -> float:
    """Least-squares slope of log(err) against log(h)."""
    h, err = np.asarray(h, dtype=float), np.asarray(err, dtype=float)
    return float(np.polyfit(np.log(h), np.log(err), 1)[0])


def pairwise_orders(h, err) -> list:
    h, err = np.asarray(h, dtype=float), np.asarray(err, dtype=float)
    return [float(np.log(err[i] / err[i + 1]) / np.log(h[i] / h[i + 1])) for i in range(len(h) - 1)]
