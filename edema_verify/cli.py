"""``edema-verify``: a thin argparse layer over the API (shared/INTERFACE.md).

Exit codes: 0 solved; 2 bad input or a scene the backend cannot serve; 3 the
solver did not converge. Errors are one line on stderr, never a traceback.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

__all__ = ["main", "solution_record", "jsonable"]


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
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        if math.isnan(v):
            return None
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return v
    return obj


def _floats(text, name):
    from .scene import ValidationError
    try:
        vals = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise ValidationError(f"{name} must be a comma-separated list of numbers, got {text!r}") from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise ValidationError(f"{name} must hold finite numbers, got {text!r}")
    return vals


def solution_record(sol, scene_name, backend, at=None, times=None, wall=None) -> dict:
    """The INTERFACE.md JSON object for a solution."""
    from .scene import ValidationError
    diag = {"error_estimate": sol.error_estimate, "resolution": sol.resolution,
            "iterations": sol.iterations, "residual": sol.residual, "message": sol.message,
            "setup_time_s": sol.setup_time, "solve_time_s": sol.solve_time}
    diag.update(sol.diagnostics)
    rec = {"scene": scene_name, "backend": backend, "params": sol.scene.params(),
           "converged": bool(sol.converged), "wall_time_s": wall if wall is not None else sol.wall_time,
           "diagnostics": diag}
    R = np.asarray(at if at is not None else np.sort(sol.R), dtype=float)
    if np.any(R < 0) or np.any(R > 1):
        raise ValidationError("--at points must lie in [0, 1]")
    keys = ("p", "f", "u", "J", "strain_r", "strain_t", "compressive_stress_r", "compressive_stress_t")
    if sol.scene.regime == "dynamic":
        t = np.asarray(times if times is not None else sol.default_times(), dtype=float)
        if np.any(t < 0) or np.any(t > sol.scene.t_end):
            raise ValidationError(f"--times must lie in [0, t_end = {sol.scene.t_end}]")
        fields = sol.fields(R, t)
        rec["t"] = t.tolist()
        rec["t_ss"] = sol.t_ss()
    else:
        fields = sol.fields(R)
        rec["periphery"] = sol.periphery()
    rec["at"] = {"R": R.tolist(), **{k: np.asarray(fields[k]).tolist() for k in keys}}
    return jsonable(rec)


def _cmd_solve(args) -> int:
    from .api import get_backend
    from .scene import ValidationError, named_scene
    settings = {}
    for item in args.set or []:
        if "=" not in item:
            raise ValidationError(f"--set takes KEY=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        settings[k.strip()] = v.strip()
    scene = named_scene(args.scene, **settings)
    if args.n is not None and args.n < 1:
        raise ValidationError(f"--n must be >= 1, got {args.n}")
    if args.tol is not None and not (args.tol > 0 and math.isfinite(args.tol)):
        raise ValidationError(f"--tol must be finite and > 0, got {args.tol}")
    at = _floats(args.at, "--at") if args.at else None
    times = _floats(args.times, "--times") if args.times else None
    be = get_backend(args.backend)
    be.check(scene)
    t0 = time.perf_counter()
    sol = be.solve(scene, n=args.n, tol=args.tol)
    wall = time.perf_counter() - t0
    rec = solution_record(sol, args.scene, args.backend, at, times, wall)
    if args.json:
        print(json.dumps(rec))
    else:
        d = rec["diagnostics"]
        print(f"{args.scene} / {args.backend}: converged in {wall:.3f} s "
              f"({d.get('iterations')} iterations, resolution {d.get('resolution')})")
        print(f"error estimate: {d.get('error_estimate')}")
        a = rec["at"]
        print(f"{'R':>10} {'p':>14} {'u':>14} {'J':>12}")
        idx = range(len(a["R"])) if len(a["R"]) <= 21 else np.linspace(0, len(a["R"]) - 1, 21).astype(int)
        for i in idx:
            if "t" in rec:
                print(f"{a['R'][i]:10.5f} {a['p'][-1][i]:14.8g} {a['u'][-1][i]:14.8g} {a['J'][-1][i]:12.8g}")
            else:
                print(f"{a['R'][i]:10.5f} {a['p'][i]:14.8g} {a['u'][i]:14.8g} {a['J'][i]:12.8g}")
        if "periphery" in rec:
            print("periphery:", rec["periphery"])
        if "t_ss" in rec:
            print("t_ss:", rec["t_ss"])
    return 0


def build_parser():
    ap = argparse.ArgumentParser(prog="edema-verify", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="verb", required=True)
    s = sub.add_parser("solve", help="solve one scene with one backend")
    s.add_argument("--scene", required=True)
    s.add_argument("--backend", required=True)
    s.add_argument("--set", action="append", metavar="KEY=VALUE")
    g = s.add_mutually_exclusive_group()
    g.add_argument("--n", type=int)
    g.add_argument("--tol", type=float)
    s.add_argument("--at")
    s.add_argument("--times")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=_cmd_solve)
    _add_study_verbs(sub)
    return ap


def _add_study_verbs(sub):
    try:
        from . import studies_cli
    except ImportError:  # pragma: no cover
        return
    studies_cli.register(sub)


def main(argv=None) -> int:
    from .backends.base import Unsupported
    from .newton import ConvergenceError
    from .scene import ValidationError
    ap = build_parser()
    try:
        args = ap.parse_args(argv)
    except SystemExit as e:
        return 2 if e.code not in (0, None) else 0
    try:
        return int(args.func(args) or 0)
    except (ValidationError, Unsupported) as exc:
        print(f"edema-verify: error: {exc}", file=sys.stderr)
        return 2
    except ConvergenceError as exc:
        print(f"edema-verify: not converged: {exc}", file=sys.stderr)
        return 3


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
