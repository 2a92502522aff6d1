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

  A comment of the form ``# NAME = VALUE`` with NAME a single word is a scene line, and
  NAME must be one of the keys above (a misspelt key is refused, not ignored); every other
  comment is free text (``# generated with n = 60`` included). A UTF-8 byte-order mark is
  accepted. The first line that is not a comment is the header. Columns: ``resolution`` (an
  integer, the solver's own resolution; several resolutions of one scene may share
  the file), ``t`` (dynamic scenes only, and then required), ``R`` (in [0, 1]), and
  any of the fields ``p, f, u, J, strain_r, strain_t, compressive_stress_r,
  compressive_stress_t``. Every value is a finite number; every row has as many
  values as the header has names. A refusal names the line and column (CSV) or the key
  and row (JSON) and the value found.

**JSON**::

    {"format": "edema-verify-result/1", "solver": "...",
     "scene": {"preset": "fig3", "kinematics": "small", "gamma": "inf", ...},
     "results": [{"resolution": 50, "R": [...], "t": [...],
                  "fields": {"p": [...], "u": [...]}}]}

  (dynamic: each field a list over t of lists over R).

**Lesion scenes**: a file with ``rho, z`` (or ``x, y, z``) columns in place of ``R`` (CSV) or the
record of ``solve --json`` on a lesion scene (JSON) is read and graded by :mod:`.lesionfiles`
against the exact off-centre reference (small strain; anything else is refused as not gradable).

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
import re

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
    from ..scene import SCENES, Scene, check_setting
    preset = keys.pop("preset", None) or keys.pop("scene", None)
    if preset is not None and (not isinstance(preset, str) or preset not in SCENES):
        raise Malformed(f"{where}: scene preset must be one of {', '.join(SCENES)}, got {preset!r}")
    base = dict(SCENES.get(preset or "fig3"))
    if preset is None:
        base.update(edges=(), Lp=(1.0,), gamma=1.0)
    kw = dict(base)
    try:
        for key in ("kinematics", "regime"):
            if key in keys:
                kw[key] = check_setting(key, keys.pop(key))
        for key, field in (("Lp", "Lp"), ("R_damage", "edges")):
            if key in keys:
                vals = keys.pop(key)
                vals = vals if isinstance(vals, list) else [v for v in str(vals).split(",") if v.strip()]
                kw[field] = tuple(check_setting(key, v) for v in vals)
        for key in ("Y", "gamma", "lam", "mu", "t_end"):
            if key in keys:
                kw[key] = check_setting(key, keys.pop(key))
    except ValidationError as exc:
        raise Malformed(f"{where}: scene: {exc}") from None
    if kw.get("regime") == "dynamic" and kw.get("t_end") is None:
        kw["t_end"] = 5.0
    try:
        return Scene(**kw)
    except ValidationError as exc:
        raise Malformed(f"{where}: scene: {exc}") from None


_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


def _read_text(path):
    """The file's text (UTF-8; a byte-order mark is dropped)."""
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        raise Malformed(f"{path}: cannot read ({exc.strerror or exc})") from None
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise Malformed(f"{path}: not UTF-8 text (byte {exc.start}: {raw[exc.start:exc.start + 1]!r})") from None


def _comment(body, keys, path, i):
    """A comment's scene line ``NAME = VALUE`` into ``keys``; free text otherwise."""
    if "=" not in body:
        return
    k, v = (x.strip() for x in body.split("=", 1))
    if not _NAME.match(k):
        return                                        # free text that happens to contain '='
    if k not in SCENE_KEYS:
        import difflib
        near = difflib.get_close_matches(k, SCENE_KEYS, n=1)
        hint = f"; did you mean {near[0]!r}?" if near else ""
        raise Malformed(f"{path}: line {i}: unknown scene key {k!r}{hint} (allowed: {', '.join(SCENE_KEYS)}; "
                        f"a free comment must not read '# name = value')")
    keys[k] = v


def data_row(path, i, header, cells) -> dict:
    """One CSV data line (line number ``i``) as {column: value}: one finite number per column, or
    Malformed naming the line and the column."""
    if len(cells) != len(header):
        raise Malformed(f"{path}: line {i}: {len(cells)} values for {len(header)} columns")
    vals = []
    for name, c in zip(header, cells):
        try:
            v = float(c)
        except ValueError:
            raise Malformed(f"{path}: line {i}: column {name}: {c[:40]!r} is not a number") from None
        if not math.isfinite(v):
            raise Malformed(f"{path}: line {i}: {'NaN' if math.isnan(v) else c[:40]} in column {name} "
                            f"(every value must be finite)")
        vals.append(v)
    return dict(zip(header, vals))


def require_rows(path, header, rows):
    """Malformed unless the CSV had a header line and at least one data row."""
    if header is None:
        raise Malformed(f"{path}: no header line (column names)")
    if not rows:
        raise Malformed(f"{path}: no data rows")


def _csv(path):
    keys, header, rows = {}, None, []
    for i, line in enumerate(_read_text(path).splitlines(), 1):
        s = line.strip()
        if not s:
            continue
        if s.startswith("#"):
            _comment(s.lstrip("#").strip(), keys, path, i)
            continue
        cells = [c.strip() for c in s.split(",")]
        if header is None:
            header = cells
            allowed = ("resolution", "t", "R") + AT_KEYS
            bad = [c for c in header if c not in allowed]
            if bad:
                raise Malformed(f"{path}: line {i}: unknown column {bad[0][:40]!r} (allowed: {', '.join(allowed)})")
            if len(set(header)) != len(header):
                raise Malformed(f"{path}: line {i}: a column appears twice")
            for need in ("resolution", "R"):
                if need not in header:
                    raise Malformed(f"{path}: line {i}: column {need!r} missing")
            if not any(c in AT_KEYS for c in header):
                raise Malformed(f"{path}: line {i}: no field column (one of {', '.join(AT_KEYS)})")
            continue
        rows.append((i, data_row(path, i, header, cells)))
    require_rows(path, header, rows)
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
            raise Malformed(f"{path}: line {i}: resolution must be an integer >= 1, got {res!r}")
        if not 0.0 <= r["R"] <= 1.0:
            raise Malformed(f"{path}: line {i}: R = {r['R']!r} outside [0, 1]")
        if dynamic and not 0.0 <= r["t"] <= scene.t_end:
            raise Malformed(f"{path}: line {i}: t = {r['t']!r} outside [0, t_end = {scene.t_end!r}]")
        entries.setdefault(int(res), []).append(r)
    fields = [c for c in header if c in AT_KEYS]
    out = []
    for res, rs in sorted(entries.items()):
        if dynamic:
            ts = sorted({r["t"] for r in rs})
            Rs = sorted({r["R"] for r in rs})
            grid = {(r["t"], r["R"]): r for r in rs}
            if len(grid) != len(rs) or len(grid) != len(ts) * len(Rs):
                raise Malformed(f"{path}: resolution {res}: the (t, R) rows do not form a grid ({len(rs)} rows, "
                                f"{len(ts)} times × {len(Rs)} radii)")
            F = {f: np.array([[grid[(t, R)][f] for R in Rs] for t in ts]) for f in fields}
            out.append({"resolution": res, "R": np.array(Rs), "t": np.array(ts), "fields": F})
        else:
            R = np.array([r["R"] for r in rs])
            out.append({"resolution": res, "R": R, "fields": {f: np.array([r[f] for r in rs]) for f in fields}})
    return scene, keys.get("solver", ""), out


def _axis(values, where, name, hi, hi_text):
    """A JSON coordinate list (R or t): non-empty, finite, within [0, hi]; the first bad row named."""
    a = _numbers(values, where, f"key {name!r}")
    if a.ndim != 1 or a.size == 0:
        raise Malformed(f"{where}: key {name!r} must be a non-empty list of numbers, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        (i,), v = _first_bad(a)
        raise Malformed(f"{where}: {v} in {name} at row {i}")
    out = (a < 0) | (a > hi)
    if np.any(out):
        i = int(np.argmax(out))
        raise Malformed(f"{where}: {name} = {float(a[i])!r} at row {i} outside [0, {hi_text}]")
    return a


def _numbers(value, where, what):
    """A JSON number list (or list of lists) as a float array; anything else (strings, booleans,
    objects, ragged lists) is refused."""
    a = None
    if _numeric(value):
        try:
            a = np.asarray(value, dtype=float)
        except (ValueError, OverflowError):
            a = None
    if a is None:
        raise Malformed(f"{where}: {what} must be a list of numbers")
    return a


def _numeric(v, depth=0):
    if isinstance(v, bool):
        return False
    if isinstance(v, (int, float)):
        return depth > 0
    return isinstance(v, list) and depth < 2 and all(_numeric(x, depth + 1) for x in v)


def _first_bad(a):
    """Index (tuple) and text of the first non-finite value of ``a``."""
    idx = tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0])
    v = a[idx]
    return idx, "NaN" if np.isnan(v) else ("inf" if v > 0 else "-inf")


def _json(path):
    text = _read_text(path)
    try:
        d = json.loads(text)
    except json.JSONDecodeError as exc:
        raise Malformed(f"{path}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
    except RecursionError:
        raise Malformed(f"{path}: not valid JSON (nested too deeply)") from None
    if not isinstance(d, dict):
        raise Malformed(f"{path}: the top level must be an object")
    if d.get("format") != FORMAT:
        raise Malformed(f"{path}: key 'format' must be {FORMAT!r}, got {str(d.get('format'))[:40]!r}")
    for k in ("scene", "results"):
        if k not in d:
            raise Malformed(f"{path}: key {k!r} missing")
    if not isinstance(d["scene"], dict):
        raise Malformed(f"{path}: key 'scene' must be an object")
    bad = [k for k in d["scene"] if k not in SCENE_KEYS]
    if bad:
        raise Malformed(f"{path}: scene: unknown key {bad[0][:40]!r} (allowed: {', '.join(SCENE_KEYS)})")
    scene = _scene_from(dict(d["scene"]), path)
    dynamic = scene.regime == "dynamic"
    if not isinstance(d["results"], list) or not d["results"]:
        raise Malformed(f"{path}: key 'results' must be a non-empty list")
    out = []
    for j, e in enumerate(d["results"]):
        where = f"{path}: results[{j}]"
        if not isinstance(e, dict):
            raise Malformed(f"{where}: must be an object with resolution, R and fields")
        for k in ("resolution", "R", "fields"):
            if k not in e:
                raise Malformed(f"{where}: key {k!r} missing")
        res = e["resolution"]
        if isinstance(res, bool) or not isinstance(res, int) or res < 1:
            raise Malformed(f"{where}: key 'resolution' must be an integer >= 1, got {str(res)[:40]}")
        R = _axis(e["R"], where, "R", 1.0, "1")
        t = None
        if dynamic:
            if "t" not in e:
                raise Malformed(f"{where}: key 't' missing (dynamic scene)")
            t = _axis(e["t"], where, "t", scene.t_end, f"t_end = {scene.t_end!r}")
        if not isinstance(e["fields"], dict):
            raise Malformed(f"{where}: key 'fields' must be an object of field: values")
        bad = [k for k in e["fields"] if k not in AT_KEYS]
        if bad:
            raise Malformed(f"{where}: fields: unknown field {bad[0][:40]!r} (allowed: {', '.join(AT_KEYS)})")
        F = {}
        shape = (t.size, R.size) if dynamic else (R.size,)
        for k, v in e["fields"].items():
            try:
                a = _numbers(v, where, "fields")
            except Malformed:
                raise Malformed(f"{where}: fields.{k} is not numeric") from None
            if a.shape != shape:
                raise Malformed(f"{where}: fields.{k} must be {'t × R' if dynamic else 'one value per R'}, "
                                f"shape {shape}, got {a.shape}")
            if not np.all(np.isfinite(a)):
                idx, val = _first_bad(a)
                at = f"row {idx[-1]} (R = {float(R[idx[-1]])!r}" + (f", t = {float(t[idx[0]])!r})" if dynamic else ")")
                raise Malformed(f"{where}: {val} in fields.{k} at {at}")
            F[k] = a
        if not F:
            raise Malformed(f"{where}: no field")
        out.append({"resolution": res, "R": R, "t": t, "fields": F})
    return scene, str(d.get("solver", "")), sorted(out, key=lambda e: e["resolution"])


def load_result(path):
    """(scene, solver, entries) of a result file (CSV or JSON, by its extension or content);
    raises :class:`Malformed` (a ValidationError) naming the key or the line."""
    if not os.path.isfile(path):
        raise Malformed(f"{path}: no such file")
    try:
        with open(path, "rb") as fh:
            head = fh.read(64)
    except OSError as exc:
        raise Malformed(f"{path}: cannot read ({exc.strerror or exc})") from None
    head = head.removeprefix(b"\xef\xbb\xbf").lstrip()
    from . import lesionfiles
    if path.endswith(".json") or head.startswith(b"{"):
        d = _lesion_json(path)
        return lesionfiles.load_lesion_result(path, data=d) if d is not None else _json(path)
    text = _read_text(path)
    return lesionfiles.load_lesion_result(path, text=text) if lesionfiles.is_lesion_csv(text) else _csv(path)


def _lesion_json(path):
    """The parsed object of a JSON result file when it is a lesion file (points in place of R), else None."""
    from .lesionfiles import is_lesion_json
    try:
        d = json.loads(_read_text(path))
    except (json.JSONDecodeError, RecursionError):
        return None                       # _json says what is wrong
    return d if is_lesion_json(d) else None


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
    from ..norms import field_scale
    scene, solver, entries = load_result(path)
    if getattr(scene, "lesions", None) is not None:          # points (ρ, z) or (x, y, z): lesionfiles.py
        from .lesionfiles import grade_lesion
        return grade_lesion(path, scene, solver, entries, tol)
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
    finest, fails, orders = verdict(entries, rows)
    return {"file": path, "solver": solver, "scene": scene.params(), "reference": what, "tol": tol,
            "finest": finest, "rows": rows, "orders": orders, "passed": not fails,
            "failing": [f"{r['field']} at R = {r['at']['R']:g}" + (f", t = {r['at']['t']:g}" if "t" in r["at"] else "")
                        + f" (error {r['error']:.2e} > tol {tol:g})" for r in fails]}


def verdict(entries, rows):
    """(finest resolution, its failing rows, observed order per field across the resolutions) of graded rows."""
    from ..norms import fit_order
    finest = max(e["resolution"] for e in entries)
    fails = [r for r in rows if r["resolution"] == finest and not r["passed"]]
    orders = {}
    if len(entries) >= 2:
        for k in entries[-1]["fields"]:
            pts = [(r["resolution"], r["error"]) for r in rows if r["field"] == k and r["error"] > 1e-13]
            if len(pts) >= 2:
                orders[k] = -fit_order([p[0] for p in pts], [p[1] for p in pts])
    return finest, fails, orders


def grade_markdown(g) -> str:
    L = [f"{g['file']}: solver {g['solver'] or '(unnamed)'}; reference: {g['reference']}; tol {g['tol']:g}", "",
         "| resolution | field | error | worst at | reference's own error | verdict |", "|---|---|---|---|---|---|"]
    for r in g["rows"]:
        at = ", ".join(f"{k} = {v:g}" for k, v in r["at"].items())
        verdict = ("pass" if r["passed"] else "**FAIL**") if r["resolution"] == g["finest"] else "(coarser)"
        L.append(f"| {r['resolution']} | {r['field']} | {r['error']:.2e} | {at} | {r['reference_error']:.1e} | {verdict} |")
    if g["orders"]:
        L += ["", "Observed orders (h = 1/resolution): " + ", ".join(f"{k} {v:.2f}" for k, v in g["orders"].items())]
    if g.get("note"):
        L += ["", g["note"]]
    L += ["", "PASS" if g["passed"] else "FAIL: " + "; ".join(g["failing"])]
    return "\n".join(L)
