"""Error norms, the relative-error convention and observed-order fits: the one place they live.

**The scale convention.** Every relative error or estimate in the suite is an
absolute error divided by the quantity's *scale*:

    scale(field) = max( max|field|, SCALE_FLOOR · max|p| ),   SCALE_FLOOR = 1e-4,

the max taken over the domain (and the requested times, for dynamic fields). A
scalar (a periphery maximum, the outflow, t_ss) is measured against the scale of
the field it is taken from (the outflow −m̂p′(1) against max(|outflow|, the floor)).
The floor keeps a field that is (nearly) identically zero, such as u when Γ̄ = 0,
from being measured against its own rounding noise.
"""
from __future__ import annotations

import numpy as np

__all__ = ["max_abs", "relative_max", "field_scale", "field_scales", "scalar_scale", "relative_fields", "weighted_l2",
           "fit_order", "pairwise_orders", "SCALE_FLOOR"]

SCALE_FLOOR = 1e-4


def max_abs(a, b=None) -> float:
    d = np.asarray(a) if b is None else np.asarray(a) - np.asarray(b)
    return float(np.abs(d).max()) if d.size else 0.0


def relative_max(num, ref) -> float:
    """max|num − ref| / max|ref|; the absolute error where ref is identically zero."""
    scale = max_abs(ref)
    err = max_abs(num, ref)
    return err / scale if scale > 0 else err


def field_scale(values, p_values) -> float:
    """The scale of a field (module docstring): max|values|, floored at 1e-4 max|p|."""
    return max(max_abs(values), SCALE_FLOOR * max_abs(p_values), 1e-300)


def field_scales(fields: dict, keys, p_values) -> dict:
    """:func:`field_scale` of each of ``keys`` in ``fields`` (the floor computed once)."""
    floor = max(SCALE_FLOOR * max_abs(p_values), 1e-300)
    return {k: max(max_abs(fields[k]), floor) for k in keys if k in fields}


def scalar_scale(value, p_values) -> float:
    """The scale of a scalar with no field of its own (outflow, t_ss): |value|, floored likewise."""
    return max(abs(float(value)), SCALE_FLOOR * max_abs(p_values), 1e-300)


def relative_fields(a: dict, ref: dict, keys=("p", "u")) -> dict:
    """Per field, max|a − ref| / field_scale(ref) (evaluations as dicts of arrays)."""
    return {k: max_abs(a[k], ref[k]) / field_scale(ref[k], ref["p"]) for k in keys}


def weighted_l2(R, v, w=None) -> float:
    """(∫₀¹ w R² v² dR)^{1/2} by the trapezoidal rule on the (dense, sorted) points R
    (w: an optional extra weight, an array on R or a scalar; default 1)."""
    R = np.asarray(R, dtype=float)
    v = np.asarray(v, dtype=float)
    w = 1.0 if w is None else np.asarray(w, dtype=float)
    return float(np.sqrt(np.trapezoid(w * R * R * v * v, R)))


def fit_order(h, err) -> float:
    """Least-squares slope of log(err) against log(h)."""
    h, err = np.asarray(h, dtype=float), np.asarray(err, dtype=float)
    return float(np.polyfit(np.log(h), np.log(err), 1)[0])


def pairwise_orders(h, err) -> list:
    h, err = np.asarray(h, dtype=float), np.asarray(err, dtype=float)
    return [float(np.log(err[i] / err[i + 1]) / np.log(h[i] / h[i + 1])) for i in range(len(h) - 1)]
