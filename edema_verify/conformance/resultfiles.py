"""Result files from any language, and their grading (``edema-verify check FILE``).

**CSV** (a shell or awk script can write it)::

    # edema-verify result 1
    # kinematics = small          scene keys, one per line: kinematics, regime, Lp, R_damage, Y,
    # Lp = 4                      gamma ("inf" allowed), lam, mu, t_end (lists comma-separated,
    # gamma = inf                 innermost layer first); or "# scene = fig3" (a preset) with
    # solver = my-awk-script      the keys on top; "solver" is free text
    resolution,R,p,u,J
    50,0.0,0.123,0.0,1.0012
    50,0.02,...

  The first line that is not a comment is the header. Columns: ``resolution`` (an
  integer, the solver's own resolution; several resolutions of one scene may share
  the file), ``t`` (dynamic scenes only, and then required), ``R`` (in [0, 1]), and
  any of the fields ``p, f, u, J, strain_r, strain_t, compressive_stress_r,
  compressive_stress_t``. Every value is a finite number; every row has as many
  values as the header has names.

**JSON**::

    {"format": "edema-verify-result/1", "solver": "...",
     "scene": {"preset": "fig3", "kinematics": "small", "gamma": "inf", ...},
     "results": [{"resolution": 50, "R": [...], "t": [...],
                  "fields": {"p": [...], "u": [...]}}]}

  (dynamic: each field a list over t of lists over R).

Values are dimensionless (MODEL.md). Every field is graded against a certified
reference (exact in small strain, spectral at tol 1e-10 in finite strain, fem P2 at
tol 1e-8 for dynamic scenes) relative to the field's scale (edema_verify/norms.py):
the finest resolution passes when every field is within ``tol``; with several
resolutions the observed order of each field is fitted (h = 1/resolution).
"""
from __future__ import annotations

import json
import math
import os

import numpy as np

from ..errors import ValidationError
from ..quantities import AT_KEYS

__all__ = ["load_result", "grade", "grade_markdown", "FORMAT", "SCENE_KEYS"]

FORMAT = "edema-verify-result/1"
SCENE_KEYS = ("preset", "scene", "kinematics", "regime", "Lp", "R_damage", "Y", "gamma", "lam", "mu", "t_end",
              "solver", "name")


class Malformed(ValidationError):
    """A result file that breaks the format; the message names the key or the line."""


def _scene_from(keys: dict, where):
    from ..scene import SCENES, Scene, apply_settings, check_setting
    preset = keys.pop("preset", None) or keys.pop("scene", None)
    base = dict(SCENES.get(preset or "fig3"))
    if preset is not None and preset not in SCENES:
        raise Malformed(f"{where}: scene preset must be one of {', '.join(SCENES)}, got {preset!r}")
    if preset is None:
        base.update(edges=(), Lp=(1.0,), gamma=1.0)
    kw = dict(base)
    for key in ("kinematics", "regime"):
        if key in keys:
            kw[key] = check_setting(key, keys.pop(key))
    if "Lp" in keys:
        vals = keys.pop("Lp")
        vals = vals if isinstance(vals, list) else [v for v in str(vals).split(",") if v.strip()]
        kw["Lp"] = tuple(check_setting("Lp", v) for v in vals)
    if "R_damage" in keys:
        vals = keys.pop("R_damage")
        vals = vals if isinstance(vals, list) else [v for v in str(vals).split(",") if v.strip()]
        kw["edges"] = tuple(check_setting("R_damage", v) for v in vals)
    for key in ("Y", "gamma", "lam", "mu", "t_end"):
        if key in keys:
            kw[key] = check_setting(key, keys.pop(key))
    if kw.get("regime") == "dynamic" and kw.get("t_end") is None:
        kw["t_end"] = 5.0
    try:
        return Scene(**kw)
    except ValidationError as exc:
        raise Malformed(f"{where}: scene: {exc}") from None


def _csv(path):
    keys, header, rows = {}, None, []
    with open(path, encoding="utf-8") as fh:
        lines = fh.read().splitlines()
    for i, line in enumerate(lines, 1):
        s = line.strip()
        if not s:
            continue
        if s.startswith("#"):
            body = s.lstrip("#").strip()
            if "=" in body:
                k, v = (x.strip() for x in body.split("=", 1))
                if k not in SCENE_KEYS:
                    raise Malformed(f"{path}: line {i}: unknown key {k!r} (allowed: {', '.join(SCENE_KEYS)})")
                keys[k] = v
            continue
        cells = [c.strip() for c in s.split(",")]
        if header is None:
            header = cells
            allowed = ("resolution", "t", "R") + AT_KEYS
            bad = [c for c in header if c not in allowed]
            if bad:
                raise Malformed(f"{path}: line {i}: unknown column {bad[0]!r} (allowed: {', '.join(allowed)})")
            if len(set(header)) != len(header):
                raise Malformed(f"{path}: line {i}: a column appears twice")
            for need in ("resolution", "R"):
                if need not in header:
                    raise Malformed(f"{path}: line {i}: column {need!r} missing")
            if not any(c in AT_KEYS for c in header):
                raise Malformed(f"{path}: line {i}: no field column (one of {', '.join(AT_KEYS)})")
            continue
        if len(cells) != len(header):
            raise Malformed(f"{path}: line {i}: {len(cells)} values for {len(header)} columns")
        try:
            vals = [float(c) for c in cells]
        except ValueError:
            raise Malformed(f"{path}: line {i}: a value is not a number ({s[:60]!r})") from None
        if not all(math.isfinite(v) for v in vals):
            raise Malformed(f"{path}: line {i}: a value is not finite")
        rows.append((i, dict(zip(header, vals))))
    if header is None:
        raise Malformed(f"{path}: no header line (column names)")
    if not rows:
        raise Malformed(f"{path}: no data rows")
    scene = _scene_from(dict((k, v) for k, v in keys.items() if k not in ("solver", "name")), path)
    dynamic = scene.regime == "dynamic"
    if dynamic and "t" not in header:
        raise Malformed(f"{path}: a dynamic scene needs a 't' column")
    if not dynamic and "t" in header:
        raise Malformed(f"{path}: column 't' given for a steady scene (set '# regime = dynamic')")
    entries = {}
    for i, r in rows:
        res = r["resolution"]
        if res != int(res) or res < 1:
            raise Malformed(f"{path}: line {i}: resolution must be an integer >= 1, got {res:g}")
        if not 0.0 <= r["R"] <= 1.0:
            raise Malformed(f"{path}: line {i}: R = {r['R']:g} outside [0, 1]")
        if dynamic and not 0.0 <= r["t"] <= scene.t_end:
            raise Malformed(f"{path}: line {i}: t = {r['t']:g} outside [0, t_end = {scene.t_end:g}]")
        entries.setdefault(int(res), []).append(r)
    fields = [c for c in header if c in AT_KEYS]
    out = []
    for res, rs in sorted(entries.items()):
        if dynamic:
            ts = sorted({r["t"] for r in rs})
            Rs = sorted({r["R"] for r in rs})
            grid = {(r["t"], r["R"]): r for r in rs}
            if len(grid) != len(ts) * len(Rs):
                raise Malformed(f"{path}: resolution {res}: the (t, R) rows do not form a grid")
            F = {f: np.array([[grid[(t, R)][f] for R in Rs] for t in ts]) for f in fields}
            out.append({"resolution": res, "R": np.array(Rs), "t": np.array(ts), "fields": F})
        else:
            R = np.array([r["R"] for r in rs])
            out.append({"resolution": res, "R": R, "fields": {f: np.array([r[f] for r in rs]) for f in fields}})
    return scene, keys.get("solver", ""), out


def _json(path):
    try:
        with open(path, encoding="utf-8") as fh:
            d = json.load(fh)
    except json.JSONDecodeError as exc:
        raise Malformed(f"{path}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
    if not isinstance(d, dict):
        raise Malformed(f"{path}: the top level must be an object")
    if d.get("format") != FORMAT:
        raise Malformed(f"{path}: key 'format' must be {FORMAT!r}, got {d.get('format')!r}")
    for k in ("scene", "results"):
        if k not in d:
            raise Malformed(f"{path}: key {k!r} missing")
    if not isinstance(d["scene"], dict):
        raise Malformed(f"{path}: key 'scene' must be an object")
    bad = [k for k in d["scene"] if k not in SCENE_KEYS]
    if bad:
        raise Malformed(f"{path}: scene: unknown key {bad[0]!r} (allowed: {', '.join(SCENE_KEYS)})")
    scene = _scene_from(dict(d["scene"]), path)
    dynamic = scene.regime == "dynamic"
    if not isinstance(d["results"], list) or not d["results"]:
        raise Malformed(f"{path}: key 'results' must be a non-empty list")
    out = []
    for j, e in enumerate(d["results"]):
        where = f"{path}: results[{j}]"
        for k in ("resolution", "R", "fields"):
            if k not in e:
                raise Malformed(f"{where}: key {k!r} missing")
        try:
            R = np.asarray(e["R"], dtype=float)
        except (TypeError, ValueError):
            raise Malformed(f"{where}: key 'R' must be a list of numbers") from None
        if R.ndim != 1 or not np.all(np.isfinite(R)) or np.any(R < 0) or np.any(R > 1):
            raise Malformed(f"{where}: key 'R' must be finite numbers in [0, 1]")
        t = None
        if dynamic:
            if "t" not in e:
                raise Malformed(f"{where}: key 't' missing (dynamic scene)")
            t = np.asarray(e["t"], dtype=float)
        bad = [k for k in e["fields"] if k not in AT_KEYS]
        if bad:
            raise Malformed(f"{where}: fields: unknown field {bad[0]!r} (allowed: {', '.join(AT_KEYS)})")
        F = {}
        for k, v in e["fields"].items():
            try:
                a = np.asarray(v, dtype=float)
            except (TypeError, ValueError):
                raise Malformed(f"{where}: fields.{k} is not numeric") from None
            shape = (t.size, R.size) if dynamic else (R.size,)
            if a.shape != shape or not np.all(np.isfinite(a)):
                raise Malformed(f"{where}: fields.{k} must be {'t × R' if dynamic else 'one value per R'} "
                                f"finite numbers, shape {shape}, got {a.shape}")
            F[k] = a
        if not F:
            raise Malformed(f"{where}: no field")
        res = e["resolution"]
        if not isinstance(res, int) or res < 1:
            raise Malformed(f"{where}: key 'resolution' must be an integer >= 1")
        out.append({"resolution": res, "R": R, "t": t, "fields": F})
    return scene, str(d.get("solver", "")), sorted(out, key=lambda e: e["resolution"])


def load_result(path):
    """(scene, solver, entries) of a result file (CSV or JSON, by its extension or content);
    raises :class:`Malformed` (a ValidationError) naming the key or the line."""
    if not os.path.isfile(path):
        raise Malformed(f"{path}: no such file")
    with open(path, "rb") as fh:
        head = fh.read(64).lstrip()
    return _json(path) if path.endswith(".json") or head.startswith(b"{") else _csv(path)


def _reference(scene, times, dense):
    """(certified reference answer, its own relative error per field, description); the
    closed form's error is its measured rounding on ``dense``."""
    from ..api import solve
    if scene.regime == "dynamic":
        ref = solve(scene, "fem", tol=1e-7, times=times)
        return ref, ref.error_estimate, "fem P2, tol 1e-7 (certified over the file's times)"
    if scene.kinematics == "small":
        from ..exact import ExactSmallStrain
        ex = ExactSmallStrain(scene)
        return ex.solution(), ex.uncertainty(dense), "closed-form small-strain solution"
    from ..errors import ConvergenceError
    try:
        ref, what = solve(scene, "spectral", tol=1e-10), "spectral, tol 1e-10"
    except ConvergenceError:
        ref, what = solve(scene, "fem", tol=1e-9), "fem P2, tol 1e-9"
    return ref, ref.error_estimate, what


def grade(path, tol=1e-6):
    """Grade a result file: per resolution and field the relative max error against a certified
    reference and where it is largest; ``passed`` when every field of the finest resolution is
    within ``tol``; ``orders``: the fitted order per field when several resolutions are given."""
    from ..norms import field_scale, fit_order
    scene, solver, entries = load_result(path)
    times = None
    if scene.regime == "dynamic":
        times = np.unique(np.concatenate([e["t"] for e in entries]))
        times = times[times > 0] if np.any(times > 0) else times
    dense = np.linspace(0.0, 1.0, 2001)
    ref, est, what = _reference(scene, times, dense)
    est = est or {}
    rows = []
    for e in entries:
        dyn = e.get("t") is not None
        F = ref.fields(e["R"], e["t"]) if dyn else ref.fields(e["R"])
        D = ref.fields(dense, e["t"]) if dyn else ref.fields(dense)
        for k, vals in e["fields"].items():
            scale = field_scale(D[k], D["p"])
            err = np.abs(vals - np.asarray(F[k])) / scale
            idx = np.unravel_index(int(np.argmax(err)), err.shape)
            where = {"R": float(e["R"][idx[-1]])}
            if dyn:
                where["t"] = float(e["t"][idx[0]])
            rows.append({"resolution": e["resolution"], "field": k, "error": float(err[idx]), "at": where,
                         "reference_error": float(est.get(k, 0.0)), "passed": bool(err[idx] <= tol)})
    finest = max(e["resolution"] for e in entries)
    fails = [r for r in rows if r["resolution"] == finest and not r["passed"]]
    orders = {}
    if len(entries) >= 2:
        for k in entries[-1]["fields"]:
            pts = [(r["resolution"], r["error"]) for r in rows if r["field"] == k and r["error"] > 1e-13]
            if len(pts) >= 2:
                orders[k] = -fit_order([p[0] for p in pts], [p[1] for p in pts])
    return {"file": path, "solver": solver, "scene": scene.params(), "reference": what, "tol": tol,
            "finest": finest, "rows": rows, "orders": orders, "passed": not fails,
            "failing": [f"{r['field']} at R = {r['at']['R']:g}" + (f", t = {r['at']['t']:g}" if "t" in r["at"] else "")
                        + f" (error {r['error']:.2e} > tol {tol:g})" for r in fails]}


def grade_markdown(g) -> str:
    L = [f"{g['file']}: solver {g['solver'] or '(unnamed)'}; reference: {g['reference']}; tol {g['tol']:g}", "",
         "| resolution | field | error | worst at | reference's own error | verdict |", "|---|---|---|---|---|---|"]
    for r in g["rows"]:
        at = ", ".join(f"{k} = {v:g}" for k, v in r["at"].items())
        verdict = ("pass" if r["passed"] else "**FAIL**") if r["resolution"] == g["finest"] else "(coarser)"
        L.append(f"| {r['resolution']} | {r['field']} | {r['error']:.2e} | {at} | {r['reference_error']:.1e} | {verdict} |")
    if g["orders"]:
        L += ["", "Observed orders (h = 1/resolution): " + ", ".join(f"{k} {v:.2f}" for k, v in g["orders"].items())]
    L += ["", "PASS" if g["passed"] else "FAIL: " + "; ".join(g["failing"])]
    return "\n".join(L)
