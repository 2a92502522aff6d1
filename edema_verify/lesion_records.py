"""Points and JSON records of lesion scenes (the axisymmetric and 3-D counterparts of
:func:`edema_verify.jsonio.solution_record`).

``solve --at`` takes points ``ρ,z`` (axisymmetric) or ``x,y,z`` (3-D) separated by ``;``
(INTERFACE.md). The record's ``at`` block keeps the radial field names (``p``, ``u`` =
the radial displacement about the ball's centre, ``J``, ``strain_r``, ...) and adds the
point coordinates and the vector components; ``periphery`` holds the maxima over the
healthy tissue, ``periphery_at`` the Cartesian point (φ = 0) where each is reached.
"""
from __future__ import annotations

import math

import numpy as np

from .errors import ValidationError
from .jsonio import jsonable
from .quantities import AT_KEYS

__all__ = ["parse_points", "lesion_record", "POINT_COLUMNS", "LESION_AT_KEYS"]

#: coordinate names of a point, per geometry
POINT_COLUMNS = {"axisymmetric": ("rho", "z"), "3d": ("x", "y", "z")}
#: fields a lesion record holds at each point beyond the radial AT_KEYS
LESION_AT_KEYS = AT_KEYS + ("u_theta", "stretch_r", "stretch_t", "principal_stretch",
                            "principal_compressive_stress")


def parse_points(text, geometry, name="--at"):
    """Points from ``"a,b;c,d"`` (ρ, z) or ``"x,y,z;..."``: an array (k, 2) or (k, 3) of finite
    numbers, each inside the closed unit ball (ρ ≥ 0 for meridian points)."""
    cols = POINT_COLUMNS.get(geometry)
    if cols is None:
        raise ValidationError(f"{name}: no point form for geometry {geometry!r}")
    pts = []
    for item in str(text).split(";"):
        if not item.strip():
            continue
        try:
            v = [float(t) for t in item.split(",")]
        except ValueError:
            raise ValidationError(f"{name} takes points {','.join(cols)} separated by ';', got {item!r}") from None
        if len(v) != len(cols) or not all(math.isfinite(x) for x in v):
            raise ValidationError(f"{name} takes points {','.join(cols)} (finite numbers) separated by ';', "
                                  f"got {item.strip()!r}")
        pts.append(v)
    if not pts:
        raise ValidationError(f"{name} takes points {','.join(cols)} separated by ';', got {text!r}")
    P = np.array(pts, dtype=float)
    return check_points(P, geometry, name)


def check_points(P, geometry, name="points"):
    """``P`` (k, 2) meridian or (k, 3) Cartesian points inside the closed unit ball."""
    P = np.asarray(P, dtype=float)
    if geometry == "axisymmetric" and np.any(P[:, 0] < 0):
        raise ValidationError(f"{name}: ρ must be >= 0 (meridian points), got {P[P[:, 0] < 0][0, 0]!r}")
    r = np.linalg.norm(P, axis=1)
    if np.any(r > 1.0 + 1e-12):
        i = int(np.argmax(r))
        raise ValidationError(f"{name}: every point must lie in the unit ball (|point| <= 1, in units of the "
                              f"tissue radius), got {tuple(P[i])} at distance {r[i]:.6g}")
    return P


def cartesian(P, geometry):
    """Cartesian (k, 3) points (φ = 0 for meridian points)."""
    P = np.asarray(P, dtype=float)
    if geometry == "axisymmetric":
        return np.stack([P[:, 0], 0.0 * P[:, 0], P[:, 1]], -1)
    return P


def default_points(geometry, k=11):
    """The record's points when ``--at`` is not given: the z axis from the south to the north pole,
    then a ray along the equator (meridian points for axisymmetric scenes)."""
    z = np.linspace(-1.0, 1.0, 2 * k - 1)
    s = np.linspace(0.0, 1.0, k)[1:]
    if geometry == "axisymmetric":
        return np.vstack([np.stack([0 * z, z], -1), np.stack([s, 0 * s], -1)])
    return np.vstack([np.stack([0 * z, 0 * z, z], -1), np.stack([s, 0 * s, 0 * s], -1)])


def _mesh_points(sol, k=21):
    """Default points of a user-mesh answer: the centroids of k of its elements, evenly spread in x
    (strictly inside the mesh)."""
    m = sol.mesh
    C = np.asarray(m.p, dtype=float)[:, m.t[:4]].mean(axis=1).T
    idx = np.argsort(C[:, 0], kind="stable")
    return C[idx[np.linspace(0, len(idx) - 1, min(k, len(idx))).astype(int)]]


def lesion_record(sol, scene_name, backend, at=None, wall=None, units=None) -> dict:
    """The INTERFACE.md JSON object of a verified lesion-scene answer. ``at``: points (k, 2)
    (ρ, z) or (k, 3) (x, y, z), dimensionless; ``units`` converts to SI as for radial records."""
    geometry = sol.scene.geometry
    if sol.scene.mesh is not None:                 # a user mesh: it decides what is inside (the solution raises)
        P = _mesh_points(sol) if at is None else np.asarray(at, dtype=float)
    else:
        P = default_points(geometry) if at is None else check_points(at, geometry, "--at")
    diag = {"error_estimate": sol.error_estimate, "resolution": sol.resolution, "message": sol.message,
            "setup_time_s": sol.setup_time, "solve_time_s": sol.solve_time, "iterations": sol.iterations,
            "backward_error": sol.backward_error}
    diag.update(sol.diagnostics)
    rec = {"scene": scene_name, "backend": backend, "params": sol.scene.params(), "converged": True,
           "wall_time_s": wall if wall is not None else sol.wall_time, "diagnostics": diag}
    X = cartesian(P, geometry)
    F, E = sol.fields(X), sol.eval(X)
    u = np.asarray(E["u"])
    vec = {"u_rho": np.asarray(E["u_rho"]), "u_z": np.asarray(E["u_z"])} if geometry == "axisymmetric" \
        else {"u_x": u[:, 0], "u_y": u[:, 1], "u_z": u[:, 2]}
    rec["at"] = {**{c: P[:, i] for i, c in enumerate(POINT_COLUMNS[geometry])},
                 **{k: np.asarray(F[k]) for k in LESION_AT_KEYS if k in F}, **vec}
    rec["periphery"] = sol.periphery()
    rec["periphery_at"] = sol.periphery_locations()
    rec["outflow"] = sol.outflow()
    if units is not None:
        rec = units.to_si(rec)
    return jsonable(rec)
