"""``edema-verify``: a thin argparse layer over the API (shared/INTERFACE.md).

Exit codes: 0 solved; 2 bad input or a scene the backend cannot serve; 3 the
solver did not converge (or a numerical library failed under it); 1 a verb's
own verdict (``stress``: a silent wrong answer; ``check``: a failing field).
Errors are one line on stderr, never a traceback (``EDEMA_DEBUG=1`` shows it).
Output piped into a program that stops reading (``| head``) ends quietly.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np

from .errors import ConvergenceError, Unsupported, ValidationError

__all__ = ["main", "build_parser", "add_scene_arguments", "scene_from_args", "parse_settings", "floats"]


def floats(text, name):
    """A comma-separated list of finite numbers."""
    try:
        vals = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise ValidationError(f"{name} must be a comma-separated list of numbers, got {text!r}") from None
    if not vals or not all(math.isfinite(v) for v in vals):
        raise ValidationError(f"{name} must hold finite numbers, got {text!r}")
    return vals


def parse_settings(items) -> dict:
    settings = {}
    for item in items or []:
        if "=" not in item:
            raise ValidationError(f"--set takes KEY=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        settings[k.strip()] = v.strip()
    return settings


def add_scene_arguments(p, default=None, required=False):
    """--scene NAME | --scene-file FILE, --set KEY=VALUE (repeatable)."""
    g = p.add_mutually_exclusive_group(required=required)
    g.add_argument("--scene", default=None, help=f"named scene: fig3, fig5, table2{f' (default {default})' if default else ''}")
    g.add_argument("--scene-file", help="TOML scene file ([si] or [dimensionless] table)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scene key (repeatable)")
    p.set_defaults(_default_scene=default)


def scene_from_args(args):
    """The :class:`~edema_verify.scenefile.SceneSpec` the arguments name."""
    from .scenefile import resolve_scene
    name = args.scene if (args.scene or args.scene_file) else args._default_scene
    return resolve_scene(name, args.scene_file, parse_settings(args.set))


def _cmd_solve(args) -> int:
    from .api import get_backend
    from .jsonio import solution_record
    from .scenefile import Units
    spec = scene_from_args(args)
    scene = spec.scene
    if args.n is not None and args.n < 1:
        raise ValidationError(f"--n must be an integer >= 1, got {args.n}")
    if args.tol is not None and not (args.tol > 0 and math.isfinite(args.tol)):
        raise ValidationError(f"--tol must be finite and > 0, got {args.tol}")
    units = None
    if args.units == "si":
        if spec.scales is None:
            raise ValidationError("--units si needs a scene in SI units (--scene table2 or a --scene-file with [si])")
        units = Units(spec.scales)
    at = floats(args.at, "--at") if args.at else None
    times = floats(args.times, "--times") if args.times else None
    if units is not None:
        at, times = units.points(at), units.times(times)
    if times is not None and scene.regime != "dynamic":
        raise ValidationError("--times applies to dynamic scenes only")
    be = get_backend(args.backend)
    be.check(scene)
    opts = {"times": times} if (times is not None and args.tol is not None) else {}
    t0 = time.perf_counter()
    sol = be.solve(scene, n=args.n, tol=args.tol, **opts)
    wall = time.perf_counter() - t0
    rec = solution_record(sol, spec.label, args.backend, at, times, wall, units=units)
    if args.json:
        print(json.dumps(rec))
        return 0
    d = rec["diagnostics"]
    print(f"{spec.label} / {args.backend}: converged in {wall:.3f} s (resolution {d.get('resolution')})")
    est = d.get("error_estimate")
    if est:
        print(f"certified relative error ≤ {est['relative']:.2e} in every reported quantity ({est['method']})")
    a = rec["at"]
    unit = lambda k: f" [{rec['units'][k]}]" if "units" in rec else ""
    print(f"{'R' + unit('R'):>14} {'p' + unit('p'):>16} {'u' + unit('u'):>16} {'J':>12}")
    idx = range(len(a["R"])) if len(a["R"]) <= 21 else np.linspace(0, len(a["R"]) - 1, 21).astype(int)
    last = (lambda v: v[-1]) if "t" in rec else (lambda v: v)
    for i in idx:
        print(f"{a['R'][i]:14.6g} {last(a['p'])[i]:16.8g} {last(a['u'])[i]:16.8g} {last(a['J'])[i]:12.8g}")
    if "periphery" in rec:
        print("periphery:", ", ".join(f"{k} = {v:.6g}" for k, v in rec["periphery"].items()))
    if "t_ss" in rec:
        print("t_ss:", rec["t_ss"], unit("t_ss"))
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2 through :func:`main`, no usage dump)."""

    def error(self, message):
        raise ValidationError(f"{self.prog}: {message}")


def build_parser():
    ap = _Parser(prog="edema-verify", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="verb", required=True)
    s = sub.add_parser("solve", help="solve one scene with one backend")
    add_scene_arguments(s, required=True)
    s.add_argument("--backend", required=True, help="a backend name, or package.module:Class")
    g = s.add_mutually_exclusive_group()
    g.add_argument("--n", type=int)
    g.add_argument("--tol", type=float)
    s.add_argument("--at", help="comma-separated R (dimensionless, or m with --units si)")
    s.add_argument("--times", help="comma-separated t (dimensionless, or s with --units si)")
    s.add_argument("--units", choices=("dimensionless", "si"), default="dimensionless")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=_cmd_solve)
    from . import verbs           # the study verbs: import errors must surface, not drop verbs silently
    verbs.register(sub)
    return ap


_NUMERICAL = (ArithmeticError, np.linalg.LinAlgError, MemoryError)


def main(argv=None) -> int:
    import warnings
    if not os.environ.get("EDEMA_DEBUG"):
        warnings.simplefilter("ignore")      # numerical warnings are not errors: the checks decide
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as e:                  # --help
        return 2 if e.code not in (0, None) else 0
    except ValidationError as exc:
        _err(f"edema-verify: error: {exc}")
        return 2
    try:
        return int(args.func(args) or 0)
    except (ValidationError, Unsupported) as exc:
        _err(f"edema-verify: error: {exc}")
        return 2
    except ConvergenceError as exc:
        _err(f"edema-verify: not converged: {exc}")
        return 3
    except BrokenPipeError:
        # the reader went away (``| head``): stop quietly, and keep the interpreter's
        # final flush of stdout from raising again
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        _err("edema-verify: interrupted")
        return 130
    except _NUMERICAL as exc:
        if os.environ.get("EDEMA_DEBUG"):
            raise
        _err(f"edema-verify: not converged: numerical failure ({type(exc).__name__}: {_one_line(exc)})")
        return 3


def _one_line(exc):
    return " ".join(str(exc).split())[:300]


def _err(msg):
    print(" ".join(msg.split("\n")), file=sys.stderr)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
