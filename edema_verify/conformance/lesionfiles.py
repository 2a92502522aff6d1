"""Result files of lesion scenes, at points (ρ, z) or (x, y, z), and their grading against the exact
off-centre reference (``edema-verify check FILE``; :mod:`.resultfiles` hands such files here).

**JSON**: the record ``edema-verify solve --json`` writes for a lesion scene
(:func:`edema_verify.lesion_records.lesion_record`)::

    {"params": {"kinematics": "small", "geometry": "axisymmetric", "Lp_tissue": 0.1,
                "lesions": [{"centre": [0, 0, 0.3], "radius": 0.2, "Lp": 10}],
                "Y": 1, "gamma": "inf", "lam": 0.5, "mu": 0.25},
     "at": {"rho": [...], "z": [...], "p": [...], "u_rho": [...], ...},
     "periphery": {"max_stretch_r": ..., ...}, "outflow": ...}

  (``at`` with ``x, y, z`` for Cartesian points; other top-level keys are free), or the result format
  ``{"format": "edema-verify-result/1", "scene": {<params as above>}, "results": [{"resolution": 40,
  "rho": [...], "z": [...], "fields": {...}}]}`` (several resolutions: observed orders).

**CSV**: ``rho, z`` (or ``x, y, z``) columns in place of ``R``; the scene in comment lines
``# NAME = VALUE`` with NAME one of :data:`LESION_KEYS` (one lesion: ``a``, ``d`` on the z axis,
``Lp_lesion``)::

    # kinematics = small
    # a = 0.2
    # d = 0.3
    # Lp_lesion = 10
    # Lp_tissue = 0.1
    # gamma = inf
    rho,z,p,u_rho,u_z
    0.0,0.3,0.61,0.0,0.001

  a ``resolution`` column is optional (several resolutions: observed orders); ``<field>_err`` columns
  (error bars, as in the benchmark set) are read and ignored.

Fields: any of :data:`FIELDS` (the radial names along e_r, e_θ about the ball's centre, the principal
ones) and the components ``u_rho, u_z`` (meridian points) or ``u_x, u_y, u_z`` (Cartesian points),
dimensionless. Coordinates: finite, inside the closed unit ball, ρ ≥ 0; a refusal names the column
(or key) and the line (or row).

**Grading.** Small strain, steady, one spherical lesion on the z axis: every value against
:class:`~edema_verify.conformance.lesion.ExactLesion` (tail tolerance 1e-12; its certified error is
reported per row), relative to the field's scale over the ball (max|field|, floored at 1e-4 max|p|;
vector components and u_θ: the scale of |u|); the periphery maxima and the outflow when present. Finite
strain: the same scene solved by the suite's ``axisym`` backend, certified at tol/4 (``--tol`` ≥
:data:`FINITE_MIN_TOL`, so that the reference costs seconds, not hours), graded in the quantities that
certification covers (:data:`FINITE_GRADED`: p, u, f, J, strains, stretches, compressive stresses along
e_r, e_θ, the periphery maxima, the outflow) with its estimate as the reference's own error; other
columns (u_ρ, u_z, principal fields at points) are listed as not graded. Dynamic scenes and lesions off
the axis or several of them have no certified reference: such a file is refused as not gradable
(:class:`NotGradable`), never passed.
"""
from __future__ import annotations

import json
import math

import numpy as np

from ..errors import ValidationError
from .resultfiles import FORMAT, Malformed, _NAME, _first_bad, _numbers, _read_text, data_row, require_rows

__all__ = ["LESION_KEYS", "FIELDS", "NotGradable", "is_lesion_csv", "is_lesion_json", "load_lesion_result",
           "grade_lesion", "lesion_scene_from"]

#: scene lines of a lesion CSV
LESION_KEYS = ("kinematics", "regime", "geometry", "Lp_tissue", "a", "d", "Lp_lesion", "Y", "gamma", "lam", "mu",
               "solver", "name")
#: scene keys of a lesion JSON (``params`` of the record, ``scene`` of the result format)
PARAM_KEYS = ("kinematics", "regime", "geometry", "Lp_tissue", "lesions", "Y", "gamma", "lam", "mu", "t_end", "name",
              "preset", "solver")
FIELDS = ("p", "f", "u", "u_theta", "J", "strain_r", "strain_t", "stretch_r", "stretch_t", "compressive_stress_r",
          "compressive_stress_t", "principal_stretch", "principal_compressive_stress")
COORDS = {"axisymmetric": ("rho", "z"), "3d": ("x", "y", "z")}
VECTOR = {"axisymmetric": ("u_rho", "u_z"), "3d": ("u_x", "u_y", "u_z")}


class NotGradable(ValidationError):
    """A well-formed lesion result file with no certified reference to grade it against."""


def _geometry_of_columns(cols):
    """'axisymmetric' for rho (and z), '3d' for x (and y, z), None for neither."""
    if "rho" in cols:
        return "axisymmetric"
    if "x" in cols or "y" in cols:
        return "3d"
    return None


def _first_header(text):
    for line in text.splitlines():
        s = line.strip()
        if s and not s.startswith("#"):
            return [c.strip() for c in s.split(",")]
    return []


def is_lesion_csv(text) -> bool:
    h = _first_header(text)
    return "R" not in h and _geometry_of_columns(h) is not None


def is_lesion_json(d) -> bool:
    if not isinstance(d, dict):
        return False
    if d.get("format") == FORMAT:
        sc = d.get("scene")
        return isinstance(sc, dict) and any(k in sc for k in ("lesions", "Lp_tissue", "geometry"))
    at, params = d.get("at"), d.get("params")
    return isinstance(at, dict) and isinstance(params, dict) and (
        _geometry_of_columns(at) is not None or params.get("geometry") in ("axisymmetric", "3d"))


# ---- the scene ---------------------------------------------------------------------------------------
def _number(where, key, v, allow_inf=False):
    if isinstance(v, bool):
        raise Malformed(f"{where}: scene: {key} must be a number, got {v!r}")
    if isinstance(v, str) and v.strip().lower() in ("inf", "infinity", "+inf") and allow_inf:
        return math.inf
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise Malformed(f"{where}: scene: {key} must be a number, got {str(v)[:40]!r}") from None
    if math.isnan(x) or (math.isinf(x) and not allow_inf):
        raise Malformed(f"{where}: scene: {key} must be finite, got {str(v)[:40]!r}")
    return x


def lesion_scene_from(keys: dict, where):
    """A LesionScene from record params / result-format scene keys / CSV scene lines (``a``, ``d``,
    ``Lp_lesion`` for one lesion on the z axis, or ``lesions`` as in params)."""
    from ..lesions import Lesion, LesionScene
    keys = dict(keys)
    if "forcing" in keys:
        raise NotGradable(f"{where}: a manufactured forcing ({keys['forcing']!r}) cannot be graded from a file: "
                          f"grade the unforced scene")
    if "scales" in keys or "mesh" in keys:
        what = "SI values (--units si)" if "scales" in keys else "a user mesh"
        raise NotGradable(f"{where}: {what}: not gradable (grade dimensionless files of a ball with lesions)")
    bad = [k for k in keys if k not in PARAM_KEYS + LESION_KEYS]
    if bad:
        raise Malformed(f"{where}: scene: unknown key {bad[0][:40]!r} (allowed: "
                        f"{', '.join(dict.fromkeys(PARAM_KEYS + LESION_KEYS))})")
    kw = {}
    for k in ("kinematics", "regime"):
        if k in keys:
            kw[k] = str(keys[k]).strip()
    for k in ("Lp_tissue", "Y", "lam", "mu", "t_end"):
        if k in keys and keys[k] is not None:
            kw[k] = _number(where, k, keys[k])
    if "gamma" in keys:
        kw["gamma"] = _number(where, "gamma", keys["gamma"], allow_inf=True)
    if "Lp_tissue" not in kw:
        raise Malformed(f"{where}: scene: key 'Lp_tissue' missing (the tissue's Lp̄)")
    if "lesions" in keys:
        if any(k in keys for k in ("a", "d", "Lp_lesion")):
            raise Malformed(f"{where}: scene: give lesions or a, d, Lp_lesion, not both")
        L = keys["lesions"]
        if not isinstance(L, list) or not all(isinstance(x, dict) for x in L):
            raise Malformed(f"{where}: scene: lesions must be a list of objects {{centre, radius, Lp}}")
        lesions = []
        for i, x in enumerate(L):
            extra = [k for k in x if k not in ("centre", "radius", "radii", "Lp", "name")]
            if extra:
                raise Malformed(f"{where}: scene: lesions[{i}]: unknown key {extra[0][:40]!r} (allowed: centre, "
                                f"radius, radii, Lp, name)")
            try:
                lesions.append(Lesion(**x))
            except (TypeError, ValidationError) as exc:
                raise Malformed(f"{where}: scene: lesions[{i}]: {exc}") from None
    else:
        missing = [k for k in ("a", "Lp_lesion") if k not in keys]
        if missing:
            raise Malformed(f"{where}: scene: key {missing[0]!r} missing (one lesion: a, d, Lp_lesion; or lesions)")
        try:
            lesions = [Lesion(centre=(0.0, 0.0, _number(where, "d", keys.get("d", 0.0))),
                              radius=_number(where, "a", keys["a"]), Lp=_number(where, "Lp_lesion", keys["Lp_lesion"]),
                              name="lesion")]
        except ValidationError as exc:
            raise Malformed(f"{where}: scene: {exc}") from None
    try:
        sc = LesionScene(name=str(keys.get("name", "lesion")), lesions=tuple(lesions), **kw)
    except (TypeError, ValidationError) as exc:
        raise Malformed(f"{where}: scene: {exc}") from None
    geo = keys.get("geometry")
    if geo is not None and geo != sc.geometry:
        raise Malformed(f"{where}: scene: geometry {str(geo)[:40]!r} does not match its lesions ({sc.geometry!r})")
    return sc


#: finite strain: the reference is axisym certified at tol / FINITE_REF_FACTOR, which must be ≥ FINITE_MIN_TOL /
#: FINITE_REF_FACTOR (2.5e-3: about 20 s on 2 cores for one lesion, P2)
FINITE_REF_FACTOR = 4.0
FINITE_MIN_TOL = 1e-2
#: the fields and scalars the certified finite-strain reference covers (stretch = 1 + strain: the strain's bar)
FINITE_GRADED = ("p", "u", "f", "J", "strain_r", "strain_t", "stretch_r", "stretch_t",
                 "compressive_stress_r", "compressive_stress_t")
_BAR_OF = {"stretch_r": "strain_r", "stretch_t": "strain_t"}


def _check_gradable(sc, where, tol=None):
    if sc.kinematics != "small" and tol is not None and tol < FINITE_MIN_TOL:
        raise NotGradable(f"{where}: finite-strain lesion scene: the reference is the suite's axisym answer "
                          f"certified at tol/{FINITE_REF_FACTOR:g}, which grades --tol >= {FINITE_MIN_TOL:g} "
                          f"(got --tol {tol:g}); the exact off-centre reference is small strain only")
    if sc.regime != "steady":
        raise NotGradable(f"{where}: dynamic lesion scene: not gradable without a reference (the exact off-centre "
                          f"reference is steady)")
    if len(sc.lesions) != 1 or sc.geometry != "axisymmetric" or not sc.lesions[0].is_sphere:
        raise NotGradable(f"{where}: {len(sc.lesions)} lesion(s), geometry {sc.geometry!r}: not gradable without a "
                          f"reference (the exact reference is for one spherical lesion centred on the z axis)")


# ---- points ------------------------------------------------------------------------------------------
def _check_points(P, cols, where, row_text):
    """P (k, len(cols)) finite, inside the closed unit ball, ρ ≥ 0; the refusal names the column and row."""
    for j, c in enumerate(cols):
        bad = ~np.isfinite(P[:, j])
        if np.any(bad):
            i = int(np.argmax(bad))
            raise Malformed(f"{where}: {row_text(i)}: {'NaN' if np.isnan(P[i, j]) else float(P[i, j])} in column {c} "
                            f"(coordinates must be finite)")
    if cols[0] == "rho" and np.any(P[:, 0] < 0):
        i = int(np.argmax(P[:, 0] < 0))
        raise Malformed(f"{where}: {row_text(i)}: column rho: ρ = {float(P[i, 0])!r} < 0 (meridian points have ρ >= 0)")
    r = np.linalg.norm(P, axis=1)
    if np.any(r > 1.0 + 1e-12):
        i = int(np.argmax(r > 1.0 + 1e-12))
        raise Malformed(f"{where}: {row_text(i)}: point ({', '.join(cols)}) = ({', '.join(f'{v:g}' for v in P[i])}) "
                        f"outside the unit ball (distance {r[i]:.6g} > 1; lengths in units of the tissue radius)")


def _allowed_fields(geo):
    return FIELDS + VECTOR[geo]


# ---- CSV ---------------------------------------------------------------------------------------------
def _csv(path, text):
    keys, header, rows = {}, None, []
    for i, line in enumerate(text.splitlines(), 1):
        s = line.strip()
        if not s:
            continue
        if s.startswith("#"):
            body = s.lstrip("#").strip()
            if "=" in body:
                k, v = (x.strip() for x in body.split("=", 1))
                if _NAME.match(k):
                    if k not in LESION_KEYS:
                        import difflib
                        near = difflib.get_close_matches(k, LESION_KEYS, n=1)
                        hint = f"; did you mean {near[0]!r}?" if near else ""
                        raise Malformed(f"{path}: line {i}: unknown scene key {k!r}{hint} (a lesion file's keys: "
                                        f"{', '.join(LESION_KEYS)}; a free comment must not read '# name = value')")
                    keys[k] = v
            continue
        cells = [c.strip() for c in s.split(",")]
        if header is None:
            header = cells
            geo = _geometry_of_columns(header)
            cols = COORDS[geo]
            missing = [c for c in cols if c not in header]
            if missing:
                raise Malformed(f"{path}: line {i}: column {missing[0]!r} missing (points {', '.join(cols)})")
            allowed = ("resolution",) + cols + _allowed_fields(geo)
            allowed_err = tuple(f"{k}_err" for k in _allowed_fields(geo))
            bad = [c for c in header if c not in allowed + allowed_err]
            if bad:
                raise Malformed(f"{path}: line {i}: unknown column {bad[0][:40]!r} (allowed: {', '.join(allowed)}, "
                                f"and <field>_err)")
            if len(set(header)) != len(header):
                raise Malformed(f"{path}: line {i}: a column appears twice")
            if not any(c in _allowed_fields(geo) for c in header):
                raise Malformed(f"{path}: line {i}: no field column (one of {', '.join(_allowed_fields(geo))})")
            continue
        rows.append((i, data_row(path, i, header, cells)))
    require_rows(path, header, rows)
    solver = keys.pop("solver", "")
    scene = lesion_scene_from(keys, path)
    geo = _geometry_of_columns(header)
    cols = COORDS[geo]
    lines = [i for i, _ in rows]
    P = np.array([[r[c] for c in cols] for _, r in rows])
    _check_points(P, cols, path, lambda k: f"line {lines[k]}")
    entries = {}
    for k, (i, r) in enumerate(rows):
        res = r.get("resolution", 1.0)
        if res != int(res) or res < 1:
            raise Malformed(f"{path}: line {i}: resolution must be an integer >= 1, got {res!r}")
        entries.setdefault(int(res), []).append((k, r))
    fields = [c for c in header if c in _allowed_fields(geo)]
    out = []
    for res, rs in sorted(entries.items()):
        idx = [k for k, _ in rs]
        out.append({"resolution": res, "points": P[idx], "coords": cols,
                    "fields": {f: np.array([r[f] for _, r in rs]) for f in fields}})
    return scene, solver, out


# ---- JSON --------------------------------------------------------------------------------------------
def _points_fields(block, where, what):
    """(points, coordinate names, fields) of an ``at`` block / a results entry."""
    geo = _geometry_of_columns(block)
    if geo is None:
        raise Malformed(f"{where}: {what} needs point coordinates rho, z (or x, y, z)")
    cols = COORDS[geo]
    for c in cols:
        if c not in block:
            raise Malformed(f"{where}: {what}: key {c!r} missing (points {', '.join(cols)})")
    arrs = []
    for c in cols:
        a = _numbers(block[c], where, f"{what}.{c}")
        if a.ndim != 1 or a.size == 0:
            raise Malformed(f"{where}: {what}.{c} must be a non-empty list of numbers, got shape {a.shape}")
        arrs.append(a)
    if len({a.size for a in arrs}) != 1:
        raise Malformed(f"{where}: {what}: the coordinate lists {', '.join(cols)} differ in length "
                        f"({', '.join(str(a.size) for a in arrs)})")
    P = np.stack(arrs, -1)
    _check_points(P, cols, where, lambda i: f"{what} row {i}")
    return P, cols, geo


def _fields_of(F, P, cols, geo, where, what, skip=()):
    if not isinstance(F, dict):
        raise Malformed(f"{where}: {what} must be an object of field: values")
    allowed = _allowed_fields(geo)
    out = {}
    for k, v in F.items():
        if k in cols or k in skip:
            continue
        if k not in allowed:
            raise Malformed(f"{where}: {what}: unknown field {k[:40]!r} (allowed: {', '.join(allowed)})")
        try:
            a = _numbers(v, where, what)
        except Malformed:
            raise Malformed(f"{where}: {what}.{k} is not numeric") from None
        if a.shape != (P.shape[0],):
            raise Malformed(f"{where}: {what}.{k} must be one value per point, shape ({P.shape[0]},), got {a.shape}")
        if not np.all(np.isfinite(a)):
            (i,), val = _first_bad(a)
            raise Malformed(f"{where}: {val} in {what}.{k} at row {i} ({', '.join(cols)}) = "
                            f"({', '.join(f'{x:g}' for x in P[i])})")
        out[k] = a
    if not out:
        raise Malformed(f"{where}: {what}: no field (one of {', '.join(allowed)})")
    return out


def _scalars(d, where):
    """The periphery maxima and the outflow of a record, when present."""
    from .lesion import MAXIMA
    out = {}
    per = d.get("periphery")
    if per is not None:
        if not isinstance(per, dict):
            raise Malformed(f"{where}: key 'periphery' must be an object of maximum: value")
        for k, v in per.items():
            if k not in MAXIMA:
                raise Malformed(f"{where}: periphery: unknown maximum {k[:40]!r} (allowed: {', '.join(MAXIMA)})")
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise Malformed(f"{where}: periphery.{k} must be a finite number, got {str(v)[:40]}")
            out[k] = float(v)
    if "outflow" in d:
        v = d["outflow"]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise Malformed(f"{where}: key 'outflow' must be a finite number, got {str(v)[:40]}")
        out["outflow"] = float(v)
    return out


def _resolution_of(d):
    res = (d.get("diagnostics") or {}).get("resolution") if isinstance(d.get("diagnostics"), dict) else None
    if isinstance(res, dict) and isinstance(res.get("h"), (int, float)) and res["h"] > 0:
        return max(1, int(round(1.0 / res["h"])))
    return 1


def _json(path, d):
    if d.get("format") == FORMAT:
        scene = lesion_scene_from(d["scene"], path)
        if not isinstance(d.get("results"), list) or not d["results"]:
            raise Malformed(f"{path}: key 'results' must be a non-empty list")
        out = []
        for j, e in enumerate(d["results"]):
            where = f"{path}: results[{j}]"
            if not isinstance(e, dict):
                raise Malformed(f"{where}: must be an object with resolution, points and fields")
            for k in ("resolution", "fields"):
                if k not in e:
                    raise Malformed(f"{where}: key {k!r} missing")
            res = e["resolution"]
            if isinstance(res, bool) or not isinstance(res, int) or res < 1:
                raise Malformed(f"{where}: key 'resolution' must be an integer >= 1, got {str(res)[:40]}")
            P, cols, geo = _points_fields(e, where, "results")
            out.append({"resolution": res, "points": P, "coords": cols,
                        "fields": _fields_of(e["fields"], P, cols, geo, where, "fields")})
        return scene, str(d.get("solver", "")), sorted(out, key=lambda e: e["resolution"])
    params = dict(d["params"])
    scene = lesion_scene_from(params, f"{path}: params")
    P, cols, geo = _points_fields(d["at"], path, "at")
    entry = {"resolution": _resolution_of(d), "points": P, "coords": cols,
             "fields": _fields_of(d["at"], P, cols, geo, path, "at"), "scalars": _scalars(d, path)}
    return scene, str(d.get("backend", d.get("solver", ""))), [entry]


def load_lesion_result(path, text=None, data=None):
    """(scene, solver, entries) of a lesion result file; each entry: resolution, points (k, 2|3),
    coords (their names), fields, and (records) scalars."""
    if data is not None:
        return _json(path, data)
    text = _read_text(path) if text is None else text
    return _csv(path, text)


# ---- grading -----------------------------------------------------------------------------------------
def _cartesian(P, cols):
    if cols == ("rho", "z"):
        return np.stack([P[:, 0], 0.0 * P[:, 0], P[:, 1]], -1)
    return np.asarray(P, dtype=float)


def _reference_fields(ref, X):
    """Every gradable field of the exact reference at Cartesian X, with u_x, u_y."""
    F = ref.fields(X)
    e = ref.ex.eval_cartesian(X)
    F["u_x"], F["u_y"] = e["u"][:, 0], e["u"][:, 1]
    return F


def _scales(ref):
    """Scale per field over the ball (dense sample + points across the lesion), the kit's rule."""
    from ..norms import field_scale
    from .lesion import _dense_sample, fixed_points
    X = np.vstack([_dense_sample(), fixed_points(ref.scene)])
    D = _reference_fields(ref, X)
    p = D["p"]
    umag = float(np.max(np.linalg.norm(ref.ex.eval_cartesian(X)["u"], axis=1)))
    sc = {k: field_scale(D[k], p) for k in FIELDS if k != "u_theta"}
    su = max(umag, 1e-4 * float(np.max(np.abs(p))), 1e-300)
    for k in ("u_theta", "u_rho", "u_z", "u_x", "u_y"):
        sc[k] = su
    return sc


def grade_lesion(path, scene, solver, entries, tol):
    """The :func:`~.resultfiles.grade` record of a lesion result file (module docstring)."""
    from ..norms import scalar_scale
    from .lesion import MAXIMA, exact_lesion, reference_bars
    _check_gradable(scene, path, tol)
    if scene.kinematics != "small":
        return _grade_finite(path, scene, solver, entries, tol)
    ref = exact_lesion(scene, 1e-12)
    bars = reference_bars(ref.ex, scene.lam, scene.mu)
    scales = _scales(ref)
    rows = []
    for e in entries:
        X = _cartesian(e["points"], e["coords"])
        F = _reference_fields(ref, X)
        for k, vals in e["fields"].items():
            err = np.abs(vals - np.asarray(F[k])) / scales[k]
            i = int(np.argmax(err))
            rows.append({"resolution": e["resolution"], "field": k, "error": float(err[i]),
                         "at": {c: float(e["points"][i, j]) for j, c in enumerate(e["coords"])},
                         "reference_error": float(bars.get(k, bars["u"]) / scales[k]),
                         "passed": bool(err[i] <= tol)})
        sc = e.get("scalars") or {}
        if sc:
            per = ref.periphery() if any(k in MAXIMA for k in sc) else {}
            for k, v in sc.items():
                exact = ref.outflow() if k == "outflow" else per[k]
                s = scalar_scale(exact, [scales["p"]]) if k == "outflow" else scales[MAXIMA[k]]
                err = abs(v - exact) / s
                rows.append({"resolution": e["resolution"], "field": k, "error": float(err), "at": {},
                             "reference_error": float(bars[k] / s), "passed": bool(err <= tol)})
    what = (f"exact off-centre series (ExactOffCentre, degrees {ref.ex.degrees}, certified tail "
            f"{ref.ex.error_estimate['relative']:.1e})")
    return _record(path, solver, scene, entries, rows, what, tol)


def _record(path, solver, scene, entries, rows, what, tol, **more):
    """The grade record: verdict on the finest resolution, observed orders across resolutions."""
    from .resultfiles import verdict
    finest, fails, orders = verdict(entries, rows)
    where = lambda r: (" at (" + ", ".join(r["at"]) + ") = (" + ", ".join(f"{v:g}" for v in r["at"].values()) + ")"
                       if r["at"] else "")
    return {"file": path, "solver": solver, "scene": scene.params(), "reference": what, "tol": tol,
            "finest": finest, "rows": rows, "orders": orders, "passed": not fails, **more,
            "failing": [f"{r['field']}{where(r)} (error {r['error']:.2e} > tol {tol:g})" for r in fails]}


def _finite_reference(key, scene, ref_tol, _cache={}):
    """The certified axisym answer of a finite-strain lesion scene (kept for the last few scenes: one
    file after another of the same scene pays once)."""
    from ..api import solve
    if (key, ref_tol) not in _cache:
        while len(_cache) >= 4:
            _cache.pop(next(iter(_cache)))
        _cache[(key, ref_tol)] = solve(scene, "axisym", tol=ref_tol)
    return _cache[(key, ref_tol)]


def _grade_finite(path, scene, solver, entries, tol):
    """A finite-strain lesion file against the certified axisym answer (module docstring)."""
    from ..quantities import probe, steady_quantities
    ref_tol = tol / FINITE_REF_FACTOR
    sol = _finite_reference(json.dumps(scene.params(), sort_keys=True, default=str), scene, ref_tol)
    est = sol.error_estimate
    q = steady_quantities(sol, probe(sol))
    rel_bar = lambda k: float(est[_BAR_OF.get(k, k)])
    rows, skipped = [], set()
    for e in entries:
        F = sol.fields(_cartesian(e["points"], e["coords"]))
        for k, vals in e["fields"].items():
            if k not in FINITE_GRADED:
                skipped.add(k)
                continue
            err = np.abs(vals - np.asarray(F[k])) / q.scales[k]
            i = int(np.argmax(err))
            rows.append({"resolution": e["resolution"], "field": k, "error": float(err[i]),
                         "at": {c: float(e["points"][i, j]) for j, c in enumerate(e["coords"])},
                         "reference_error": rel_bar(k), "passed": bool(err[i] <= tol)})
        for k, v in (e.get("scalars") or {}).items():
            exact = sol.outflow() if k == "outflow" else sol.periphery().get(k)
            if exact is None or k not in est:
                skipped.add(k)
                continue
            err = abs(v - exact) / q.scales[k]
            rows.append({"resolution": e["resolution"], "field": k, "error": float(err), "at": {},
                         "reference_error": rel_bar(k), "passed": bool(err <= tol)})
    if not rows:
        raise NotGradable(f"{path}: finite-strain lesion file: none of its columns ({', '.join(sorted(skipped))}) is "
                          f"covered by the certified reference (gradable: {', '.join(FINITE_GRADED)}, the periphery "
                          f"maxima, outflow)")
    what = (f"axisym (P2) certified at tol {ref_tol:g} (estimate {est['relative']:.1e}; {sol.resolution['unknowns']} "
            f"unknowns, {sol.wall_time:.1f} s)")
    return _record(path, solver, scene, entries, rows, what, tol,
                   not_graded=sorted(skipped), **({"note": "not graded (no certified estimate covers them): "
                                                   + ", ".join(sorted(skipped))} if skipped else {}))
