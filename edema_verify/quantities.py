"""The reported quantities, and how two answers for them are compared.

Everything a user is given for a steady scene is one of

* an ``at`` field, :data:`AT_KEYS` (INTERFACE.md), evaluated anywhere in [0, 1];
* a periphery maximum, :data:`PERIPHERY` (Fig 4: over R_damage < R ≤ 1);
* the outflow −m̂ p′(1) through R = 1 (equal to the capillary inflow: the balance);

for a dynamic scene the ``at`` fields over (t, R) and t_ss. Every estimate in
``diagnostics.error_estimate`` is keyed by these names, relative to the scale of
:mod:`edema_verify.norms` (fields: max|field| over the domain, floored at
1e-4 max|p|; a periphery maximum: the scale of its field; the outflow:
max(|outflow|, the floor); t_ss: |t_ss|), and ``relative`` is their max.

Errors are measured in the max norm over a dense probe: every node of the
coarser answer plus three interior points per interval (:func:`probe`), so an
estimate holds at any ``--at`` point, not only at the points asked for.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .norms import field_scales, max_abs, scalar_scale

__all__ = ["AT_KEYS", "PERIPHERY", "STEADY_SCALARS", "DYNAMIC_SCALARS", "Quantities", "probe",
           "steady_quantities", "dynamic_quantities", "relative_differences", "estimate_record", "estimated", "worst"]

AT_KEYS = ("p", "f", "u", "J", "strain_r", "strain_t", "compressive_stress_r", "compressive_stress_t")
#: periphery maximum -> the field it maximises
PERIPHERY = {"max_compressive_stress_r": "compressive_stress_r", "max_compressive_stress_t": "compressive_stress_t",
             "max_stretch_r": "stretch_r", "max_stretch_t": "stretch_t"}
STEADY_SCALARS = tuple(PERIPHERY) + ("outflow",)
DYNAMIC_SCALARS = ("t_ss",)
_SCALE_FIELDS = AT_KEYS + ("stretch_r", "stretch_t")


@dataclass
class Quantities:
    """Values of the reported quantities of one answer: ``fields`` (key -> array over the
    probe, (nt, nR) for dynamic scenes), ``scalars`` (key -> float) and their ``scales``."""
    fields: dict
    scalars: dict
    scales: dict


def probe(sol, extra=()) -> np.ndarray:
    """The answer's nodes, three interior points per interval, the layer bounds and ``extra``;
    an answer on another geometry supplies its own points (``sol.probe_points(extra)``)."""
    own = getattr(sol, "probe_points", None)
    if callable(own):
        return own(extra)
    R = np.unique(np.concatenate([np.asarray(sol.R, dtype=float), sol.scene.bounds, np.asarray(extra, float)]))
    a, b = R[:-1], R[1:]
    return np.unique(np.concatenate([R] + [a + f * (b - a) for f in (0.25, 0.5, 0.75)]))


def _scales(fields, scalars):
    p = fields["p"]
    sc = field_scales(fields, _SCALE_FIELDS, p)
    for k in scalars:
        if k in PERIPHERY:
            sc[k] = sc[PERIPHERY[k]]
        elif k == "t_ss":
            sc[k] = max(abs(float(scalars[k])), 1e-300)
        else:
            sc[k] = scalar_scale(scalars[k], p)
    return sc


def steady_quantities(sol, R) -> Quantities:
    """Fields at R, periphery maxima and outflow of a steady answer (memoised on the answer per R)."""
    R = np.asarray(R, dtype=float)
    cache = sol.__dict__.setdefault("_quantities", {})
    key = hash(R.tobytes())
    if key in cache:
        return cache[key]
    cache[key] = q = _steady(sol, R)
    return q


def _steady(sol, R) -> Quantities:
    F = sol.fields(R)
    fields = {k: np.asarray(F[k]) for k in _SCALE_FIELDS}
    scalars = dict(sol.periphery())
    scalars["outflow"] = float(sol.outflow())
    return Quantities(fields, scalars, _scales(fields, scalars))


def dynamic_quantities(sol, R, t) -> Quantities:
    """Fields over (t, R) and t_ss of a dynamic answer."""
    F = sol.fields(np.asarray(R, dtype=float), np.asarray(t, dtype=float))
    fields = {k: np.asarray(F[k]) for k in _SCALE_FIELDS}
    t_ss = sol.t_ss()
    scalars = {} if t_ss is None else {"t_ss": float(t_ss)}
    return Quantities(fields, scalars, _scales(fields, scalars))


def relative_differences(a: Quantities, b: Quantities, scales=None) -> dict:
    """Per reported quantity, max|a − b| / scale (the scales of ``b`` unless given)."""
    scales = b.scales if scales is None else scales
    out = {k: max_abs(a.fields[k], b.fields[k]) / scales[k] for k in AT_KEYS}
    for k in set(a.scalars) | set(b.scalars):      # a scalar only one answer has (t_ss not reached): no agreement
        out[k] = abs(a.scalars[k] - b.scalars[k]) / scales[k] if k in a.scalars and k in b.scalars else math.inf
    return out


def worst(d: dict) -> float:
    return max(d.values()) if d else 0.0


def estimate_record(est: dict, method: str, **details) -> dict:
    """``diagnostics.error_estimate``: one relative estimate per quantity, ``relative`` their
    max, the ``method``, and the estimator's own ``details`` (history, rtol, ...)."""
    rec = {k: float(v) for k, v in est.items()}
    rec["relative"] = worst(est)
    rec["method"] = method
    rec["details"] = details
    return rec


def estimated(rec: dict) -> dict:
    """The per-quantity estimates of an ``error_estimate`` record (without relative/method/details)."""
    return {k: v for k, v in rec.items() if k not in ("relative", "method", "details")}
