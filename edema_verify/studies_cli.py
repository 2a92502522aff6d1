"""The study verbs of the CLI: ``report``, ``convergence``, ``compare``."""
from __future__ import annotations

import json
import os
import sys

import numpy as np


def _verb(sub, name, help, func, out=None, quick=False, backend=False):
    v = sub.add_parser(name, help=help)
    if backend:
        v.add_argument("--backend", action="append")
    if out is not None:
        v.add_argument("--out", default=out)
    if quick:
        v.add_argument("--quick", action="store_true")
    v.add_argument("--json", action="store_true")
    v.set_defaults(func=func)
    return v


def register(sub):
    _verb(sub, "report", "paper figures, comparisons, work-precision, claims verdicts", _report,
          out="edema-report", quick=True)
    c = _verb(sub, "convergence", "observed orders on manufactured solutions", _convergence,
              out="edema-convergence", backend=True)
    c.add_argument("--scene", action="append", help="manufactured case (default: all)")
    _verb(sub, "stress", "stiff/extreme sweep: verified / failed loudly / silent wrong per backend", _stress,
          out="edema-stress", quick=True, backend=True)
    m = _verb(sub, "compare", "max differences between backends on a scene", _compare, backend=True)
    m.add_argument("--scene", default="fig3")
    m.add_argument("--set", action="append", metavar="KEY=VALUE")
    m.add_argument("--tol", type=float, default=1e-8)

def _report(args):
    from .report import build_report
    summary = build_report(args.out, quick=args.quick)
    if args.json:
        from .cli import jsonable
        print(json.dumps(jsonable(summary)))
    else:
        print(f"report written to {summary['out']} in {summary['wall_time_s']:.1f} s: "
              f"{', '.join(summary['files'])}")
        for c in summary["claims"]:
            print(f"  claim {c['claim']:>3}: {c['verdict']:<18} {c['measured']}")
    return 0


def _convergence(args):
    from .api import backend_names, get_backend
    from .manufactured.cases import names
    from .report import _conv_plot
    from .studies import convergence_study
    from .cli import jsonable
    from .studies import supported_pairs
    backends = args.backend or backend_names()
    for b in backends:
        get_backend(b)
    pairs = [(b, c) for b, c in supported_pairs() if b in backends and (not args.scene or c in args.scene)]
    if args.scene:
        from .manufactured.cases import dynamic_names
        from .scene import ValidationError
        bad = [c for c in args.scene if c not in names() + dynamic_names()]
        if bad:
            raise ValidationError(f"manufactured case must be one of {', '.join(names() + dynamic_names())}, got {bad[0]!r}")
    from .output import atomic_directory
    with atomic_directory(args.out, prefix=".convergence-") as tmp:
        rows = []
        for b, c in pairs:
            print(f"[convergence] {b} on {c}", file=sys.stderr, flush=True)
            st = convergence_study(b, c)
            _conv_plot(st, os.path.join(tmp, f"conv_{b}_{c}.png"))
            rows += st.table_rows()
        with open(os.path.join(tmp, "convergence.json"), "w") as fh:
            json.dump(jsonable(rows), fh)
        lines = ["| backend | case | field | norm | expected | observed | points |", "|---|---|---|---|---|---|---|"]
        for r in rows:
            obs = "—" if r["observed"] is None else f"{r['observed']:.3f}"
            exp = r["expected"] if isinstance(r["expected"], str) else f"{r['expected']:g}"
            if r["expected"] == "exponential" and r["observed"] is not None:
                obs += " decades/point"
            lines.append(f"| {r['backend']} | {r['case']} | {r['field']} | {r['norm']} | {exp} | {obs} | {r['points_used']} |")
        with open(os.path.join(tmp, "convergence.md"), "w") as fh:
            fh.write("\n".join(lines) + "\n")
    if args.json:
        print(json.dumps(jsonable(rows)))
    else:
        print("\n".join(lines))
    return 0


def _compare(args):
    from .api import backend_names, get_backend
    from .cli import jsonable
    from .norms import relative_fields
    from .scene import ValidationError, named_scene
    settings = dict(s.split("=", 1) for s in (args.set or []) if "=" in s)
    scene = named_scene(args.scene, **settings)
    probe = np.linspace(0, 1, 4001)
    from .backends.base import Unsupported
    from .newton import ConvergenceError
    sols, failed = {}, {}
    for b in args.backend or backend_names():
        be = get_backend(b)
        try:
            be.check(scene)
        except Unsupported:
            continue
        try:
            sols[b] = be.solve(scene, tol=args.tol).eval(probe)
        except ConvergenceError as exc:        # a loud failure is reported, the others compared
            failed[b] = str(exc)
            print(f"edema-verify: {b} did not converge: {exc}", file=sys.stderr)
    if scene.kinematics == "small" and scene.regime == "steady":
        from .exact import ExactSmallStrain
        sols["exact"] = ExactSmallStrain(scene).eval(probe)
    if len(sols) < 2:
        if failed:
            raise ConvergenceError(f"compare: fewer than two backends converged ({'; '.join(failed)} failed)")
        raise ValidationError("compare needs at least two backends that serve the scene")
    names = list(sols)
    rows = []
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            rows.append({"a": a, "b": b, **relative_fields(sols[a], sols[b])})
    if args.json:
        print(json.dumps(jsonable({"scene": args.scene, "params": scene.params(), "tol": args.tol, "pairs": rows,
                                  "failed": failed})))
    else:
        for r in rows:
            print(f"{r['a']:>12} vs {r['b']:<12} max rel diff p {r['p']:.2e}  u {r['u']:.2e}")
        for b, msg in failed.items():
            print(f"{b:>12} failed loudly: {msg}")
    return 0


def _stress(args):
    import csv
    import time
    from concurrent.futures import ProcessPoolExecutor
    from .api import get_backend
    from .cli import jsonable
    from .output import atomic_directory
    from .stress import run_stress, stress_markdown, summarise
    for b in args.backend or []:
        get_backend(b)
    t0 = time.perf_counter()
    print(f"[stress] sweep ({'quick' if args.quick else 'full'}) on {os.cpu_count()} processes", file=sys.stderr, flush=True)
    with atomic_directory(args.out, prefix=".stress-") as tmp:
        with ProcessPoolExecutor(max_workers=os.cpu_count() or 1) as ex:
            rows = run_stress(ex, quick=args.quick, backends=args.backend)
        summary = summarise(rows)
        with open(os.path.join(tmp, "stress.json"), "w") as fh:
            json.dump(jsonable({"rows": rows, "summary": summary, "wall_time_s": time.perf_counter() - t0}), fh)
        keys = sorted({k for r in rows for k in r})
        with open(os.path.join(tmp, "stress.csv"), "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=keys)
            w.writeheader()
            w.writerows(rows)
        with open(os.path.join(tmp, "stress.md"), "w") as fh:
            fh.write(stress_markdown(rows, summary))
    if args.json:
        print(json.dumps(jsonable(summary)))
    else:
        print(stress_markdown([], summary).split("\n\n")[0])
    wrong = sum(d["silent wrong"] for d in summary.values())
    return 1 if wrong else 0
