"""JSON records of answers (INTERFACE.md), below every verb: the CLI, the report and the map use them."""
from __future__ import annotations

import math

import numpy as np

from .errors import ValidationError
from .quantities import AT_KEYS

__all__ = ["jsonable", "solution_record"]


def jsonable(obj):
    """Make obj JSON-safe: numpy → Python, ±inf → "inf"/"-inf", NaN → null."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        if math.isnan(v):
            return None
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return v
    if isinstance(obj, range):
        return list(obj)
    return obj


def solution_record(sol, scene_name, backend, at=None, times=None, wall=None, units=None) -> dict:
    """The INTERFACE.md JSON object for a verified answer.

    ``at`` (points in [0, 1]) and ``times`` (in [0, t_end]) are dimensionless;
    ``units`` (a :class:`~edema_verify.units.Units`) converts the output to SI and adds ``scales``."""
    diag = {"error_estimate": sol.error_estimate, "resolution": sol.resolution,
            "message": sol.message, "setup_time_s": sol.setup_time, "solve_time_s": sol.solve_time}
    if sol.scene.regime == "dynamic":
        diag.update({"bdf_steps": sol.steps, "constraint_drift": sol.constraint_drift})
    else:
        diag.update({"iterations": sol.iterations, "backward_error": sol.backward_error})
    diag.update(sol.diagnostics)
    rec = {"scene": scene_name, "backend": backend, "params": sol.scene.params(),
           "converged": True, "wall_time_s": wall if wall is not None else sol.wall_time,
           "diagnostics": diag}
    R = np.asarray(at if at is not None else np.sort(sol.R), dtype=float)
    if np.any(R < 0) or np.any(R > 1):
        raise ValidationError("--at points must lie in [0, 1] (in units of the tissue radius)")
    if sol.scene.regime == "dynamic":
        t = np.asarray(times if times is not None else sol.default_times(), dtype=float)
        if np.any(t < 0) or np.any(t > sol.scene.t_end):
            raise ValidationError(f"--times must lie in [0, t_end = {sol.scene.t_end:g}]")
        fields = sol.fields(R, t)
        rec["t"] = t
        rec["t_ss"] = sol.t_ss()
        if rec["t_ss"] is None:
            diag["t_ss_note"] = "p(0, t) does not reach the 1/e band of its steady value by t_end"
    else:
        fields = sol.fields(R)
        rec["periphery"] = sol.periphery()
        rec["outflow"] = sol.outflow()
    rec["at"] = {"R": R, **{k: np.asarray(fields[k]) for k in AT_KEYS}}
    if units is not None:
        rec = units.to_si(rec)
    return jsonable(rec)
