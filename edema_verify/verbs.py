"""The CLI's verbs (``solve``, ``report``, ``bench``, ``convergence``, ``compare``, ``stress``, ``backends``, ...).

Each verb is a thin layer over a module of the library, imported when the verb runs.
Work longer than a few seconds reports progress on stderr.
"""
from __future__ import annotations

import json
import os
import sys
import time

import numpy as np

from .errors import ConvergenceError, ValidationError


def _verb(sub, name, help, func, out=None, quick=False, backend=False):
    v = sub.add_parser(name, help=help)
    if backend:
        v.add_argument("--backend", action="append", help="a backend name or package.module:Class (repeatable)")
    if out is not None:
        v.add_argument("--out", default=out)
    if quick:
        v.add_argument("--quick", action="store_true")
    v.add_argument("--json", action="store_true")
    v.set_defaults(func=func)
    return v


def register(sub):
    from .cliargs import add_scene_arguments
    s = sub.add_parser("solve", help="solve one scene with one backend")
    add_scene_arguments(s, required=True)
    s.add_argument("--backend", required=True, help="a backend name, or package.module:Class")
    g = s.add_mutually_exclusive_group()
    g.add_argument("--n", type=int)
    g.add_argument("--tol", type=float)
    s.add_argument("--at", help="comma-separated R (dimensionless, or m with --units si); lesion scenes: "
                                "points rho,z (or x,y,z) separated by ';'")
    s.add_argument("--times", help="comma-separated t (dimensionless, or s with --units si)")
    s.add_argument("--units", choices=("dimensionless", "si"), default="dimensionless")
    s.add_argument("--mesh", help="a gmsh mesh (.msh) in place of the scene file's (its [regions] name the volumes)")
    s.add_argument("--vtu", metavar="DIR", help="3-D answers: write DIR/<scene>.vtu (every field, for ParaView) and "
                                                "PNG slices through each lesion centre")
    s.add_argument("--xdmf", action="store_true", help="with --vtu: also DIR/<scene>.xdmf and its .h5 (the same "
                                                       "fields; needs h5py, in the mesh extra)")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=_solve)
    r = _verb(sub, "report", "paper figures, comparisons, work-precision, claims verdicts", _report,
              out="edema-report", quick=True, backend=True)
    add_scene_arguments(r)
    r.add_argument("--bench", metavar="DIR", help="show the heavy studies from a bench directory (edema-verify bench) "
                                                  "instead of computing them")
    b = _verb(sub, "bench", "the heavy studies: cost and memory per unknown to 1e6, full work-precision, stress "
                            "and map runs (machine-readable; report --bench shows them)", _bench, out="edema-bench",
              backend=True)
    b.add_argument("--only", help="comma-separated studies to run (scaling, work_precision, stress, map; default "
                                  "all); the others are kept from an existing DIR")
    b.add_argument("--tiny", action="store_true", help="tiny sizes: a dry run of the pipeline in seconds (tests)")
    c = _verb(sub, "convergence", "observed orders on manufactured solutions", _convergence,
              out="edema-convergence", backend=True)
    c.add_argument("--case", "--scene", dest="case", action="append", help="manufactured case (default: all)")
    s = _verb(sub, "stress", "stiff/extreme sweep: verified / failed loudly / silent wrong per backend", _stress,
              out="edema-stress", quick=True, backend=True)
    s.add_argument("--tol", type=float, default=None)
    m = _verb(sub, "compare", "max differences between backends in every reported quantity", _compare, backend=True)
    add_scene_arguments(m, default="fig3")
    m.add_argument("--tol", type=float, default=1e-8)
    _verb(sub, "backends", "every registered backend, what it serves and its declared orders", _backends)
    k = _verb(sub, "check", "grade a result file (CSV or JSON, from any language) against a certified reference",
              _check)
    k.add_argument("file")
    k.add_argument("--tol", type=float, default=1e-6)
    _verb(sub, "references", "write the certified benchmark set (values, error bars, forcings as code)",
          _references, out="edema-references", quick=True)
    q = _verb(sub, "conformance", "run the conformance kit on a backend (a plug-in's or a built-in)", _conformance,
              backend=True)
    q.add_argument("--full", action="store_true", help="full samples (default: quick)")
    q.add_argument("--check", action="append", help="run only this check (repeatable)")
    mp = _verb(sub, "map", "the damage map over Γ̄ × Lp̄_damaged × R_damage (resumable; any Executor or dask)",
               _map, out="edema-map", backend=False)
    add_scene_arguments(mp, default="fig3")
    mp.add_argument("--gamma", required=True, help="LO:HI:N (log-spaced) and/or values, comma-separated; inf allowed")
    mp.add_argument("--Lp-damaged", dest="lp", required=True, help="LO:HI:N (log-spaced) and/or values")
    mp.add_argument("--R-damage", dest="rd", help="V[,V...] (or LO:HI:N, linear); with --offset: the lesion "
                                                  "radius a (default: the scene file's lesion)")
    mp.add_argument("--offset", help="LO:HI:N (linear) and/or values: sweep one lesion's offset d along z "
                                     "(axisymmetric backend; --Lp-damaged is then the lesion's Lp)")
    mp.add_argument("--backend", default="spectral", help="backend (default spectral; fd is the fallback)")
    mp.add_argument("--tol", type=float, help="certified tolerance (default 1e-8; 1e-2 with --offset)")
    mp.add_argument("--n", type=int, help="with --offset: a fixed resolution at every point instead of --tol (for "
                                          "the 3-D backends fem3d, fem3d-p1: verified solves, not certified)")
    mp.add_argument("--scheduler", help="'local' (a dask LocalCluster) or a dask scheduler ADDRESS")
    mp.add_argument("--workers", type=int, help="workers (default: the machine's cores)")
    mp.add_argument("--thresholds", help="stress=S,stretch=E (dimensionless; S in Pa as '120Pa' with an SI scene)")


def _backends_arg(args):
    from .api import backend_names, get_backend
    names = args.backend or backend_names("radial")
    for b in names:
        get_backend(b)
    return names


def _report(args):
    from .cliargs import scene_from_args
    from .jsonio import jsonable
    from .report import build_report
    spec = scene_from_args(args) if (args.scene or args.scene_file or args.set) else None
    summary = build_report(args.out, quick=args.quick, spec=spec, backends=args.backend, bench=args.bench)
    if args.json:
        print(json.dumps(jsonable(summary)))
    else:
        print(f"report written to {summary['out']} in {summary['wall_time_s']:.1f} s: "
              f"{len(summary['files'])} files; sections: {', '.join(summary['sections'])}")
        for c in summary.get("claims", []):
            print(f"  claim {c['claim']:>3}: {c['verdict']:<18} {c['measured']}")
    return 0


def _bench(args):
    from .bench import parse_only, run_bench
    from .jsonio import jsonable
    index = run_bench(args.out, only=parse_only(args.only), backends=args.backend, tiny=args.tiny)
    if args.json:
        print(json.dumps(jsonable(index)))
        return 0
    print(f"bench written to {index['out']} in {index['wall_time_s']:.1f} s")
    for name, e in index["studies"].items():
        print(f"  {name:<15} {e['date']}  {e['wall_time_s']:8.1f} s  {', '.join(e['files'])}")
    return 0


def _convergence(args):
    from .jsonio import jsonable
    from .manufactured.cases import dynamic_names, names
    from .output import atomic_directory
    from .plots import convergence_plot
    from .studies import convergence_markdown, convergence_study, supported_pairs
    backends = _backends_arg(args)
    if args.case:
        bad = [c for c in args.case if c not in names() + dynamic_names()]
        if bad:
            raise ValidationError(f"manufactured case must be one of {', '.join(names() + dynamic_names())}, "
                                  f"got {bad[0]!r}")
    pairs = [(b, c) for b, c in supported_pairs(backends) if not args.case or c in args.case]
    with atomic_directory(args.out, prefix=".convergence-") as tmp:
        rows = []
        t0 = time.perf_counter()
        for i, (b, c) in enumerate(pairs):
            print(f"[convergence {time.perf_counter() - t0:6.1f} s] {i + 1}/{len(pairs)} {b} on {c}",
                  file=sys.stderr, flush=True)
            st = convergence_study(b, c)
            convergence_plot(st, os.path.join(tmp, f"conv_{b.replace(':', '_')}_{c}.png"))
            rows += st.table_rows()
        with open(os.path.join(tmp, "convergence.json"), "w") as fh:
            json.dump(jsonable(rows), fh)
        md = convergence_markdown(rows)
        with open(os.path.join(tmp, "convergence.md"), "w") as fh:
            fh.write(md)
    print(json.dumps(jsonable(rows)) if args.json else md)
    return 0


def _compare(args):
    from .benchmarks import compare_steady
    from .cliargs import scene_from_args
    from .jsonio import jsonable
    spec = scene_from_args(args)
    scene = spec.scene
    if scene.regime != "steady":
        raise ValidationError("compare takes a steady scene (dynamic comparisons are in the report)")
    rows, _unsupported, failed = compare_steady(scene, _backends_arg(args), args.tol)
    for b, msg in failed.items():                # a loud failure is reported, the others compared
        print(f"edema-verify: {b} did not converge: {msg}", file=sys.stderr)
    if len(rows) < 1:
        if failed:
            raise ConvergenceError(f"compare: fewer than two backends converged ({'; '.join(failed)} failed)")
        raise ValidationError("compare needs at least two backends that serve the scene")
    if args.json:
        print(json.dumps(jsonable({"scene": spec.label, "params": scene.params(), "tol": args.tol, "pairs": rows,
                                   "failed": failed})))
    else:
        for r in rows:
            worst = max((k for k in r if k not in ("a", "b", "max", "within_estimates")), key=lambda k: r[k])
            print(f"{r['a']:>12} vs {r['b']:<12} max rel diff {r['max']:.2e} (in {worst}); p {r['p']:.2e}  "
                  f"u {r['u']:.2e}  strain_r {r['strain_r']:.2e}")
        for b, msg in failed.items():
            print(f"{b:>12} failed loudly: {msg}")
    return 0


def _stress(args):
    import csv
    from .jsonio import jsonable
    from .output import atomic_directory
    from .parallel import process_pool
    from .stress import TOL, run_stress, stress_markdown, summarise
    backends = _backends_arg(args)
    tol = TOL if args.tol is None else args.tol
    t0 = time.perf_counter()
    print(f"[stress] sweep ({'quick' if args.quick else 'full'}) on {os.cpu_count()} processes", file=sys.stderr,
          flush=True)
    with atomic_directory(args.out, prefix=".stress-") as tmp:
        with process_pool() as ex:
            rows = run_stress(ex, quick=args.quick, backends=backends, tol=tol, progress=True)
        summary = summarise(rows)
        with open(os.path.join(tmp, "stress.json"), "w") as fh:
            json.dump(jsonable({"rows": rows, "summary": summary, "wall_time_s": time.perf_counter() - t0}), fh)
        keys = sorted({k for r in rows for k in r})
        with open(os.path.join(tmp, "stress.csv"), "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=keys)
            w.writeheader()
            w.writerows(jsonable(rows))
        with open(os.path.join(tmp, "stress.md"), "w") as fh:
            fh.write(stress_markdown(rows, summary))
    if args.json:
        print(json.dumps(jsonable(summary)))
    else:
        print(stress_markdown([], summary).split("\n\n")[0])
    wrong = sum(d["silent wrong"] for d in summary.values())
    return 1 if wrong else 0


def _backends(args):
    from .api import BUILTIN, backend_names, get_backend
    from .backends.base import served
    from .jsonio import jsonable
    rows = []
    for name in backend_names():
        be = get_backend(name)
        rows.append({"name": name, "class": f"{type(be).__module__}:{type(be).__name__}",
                     "source": "built-in" if name in BUILTIN else "plug-in (entry point)",
                     "serves": sorted(f"{r} {k}" + ("" if g == "radial" else f" {g}") for k, r, g in served(be.serves)), "convergence": be.convergence,
                     "orders": be.orders, "dynamic_orders": be.dynamic_orders or None,
                     "options": sorted(be.options)})
    if args.json:
        print(json.dumps(jsonable(rows)))
        return 0
    for r in rows:
        from .studies import order_text
        orders = ", ".join(f"{k} {order_text(v)}" for k, v in r["orders"].items()) or r["convergence"]
        print(f"{r['name']:<14} {r['source']:<22} serves {'; '.join(r['serves'])}; orders {orders}")
    return 0


def _check(args):
    import math
    from .conformance.resultfiles import grade, grade_markdown
    from .jsonio import jsonable
    if not (args.tol > 0 and math.isfinite(args.tol)):
        raise ValidationError(f"--tol must be finite and > 0, got {args.tol}")
    g = grade(args.file, args.tol)
    print(json.dumps(jsonable(g)) if args.json else grade_markdown(g))
    return 0 if g["passed"] else 1


def _references(args):
    from .conformance.references import write_references
    files = write_references(args.out, quick=args.quick, log=lambda m: print(f"[references] {m}", file=sys.stderr,
                                                                              flush=True))
    print(json.dumps(files) if args.json else "\n".join(files))
    return 0


def _conformance(args):
    from .conformance import check_backend
    from .jsonio import jsonable
    if not args.backend:
        raise ValidationError("conformance needs --backend NAME or package.module:Class")
    worst = 0
    for b in args.backend:
        rep = check_backend(b, checks=args.check, quick=not args.full,
                            log=lambda m: print(f"[conformance {b}] {m}", file=sys.stderr, flush=True))
        if args.json:
            print(json.dumps(jsonable({"backend": rep.backend, "ok": rep.ok, "counts": rep.counts(),
                                       "results": [r.__dict__ for r in rep.results]})))
        else:
            print(rep.table())
        worst = max(worst, 0 if rep.ok else 1)
    return worst


def _thresholds(text, scales):
    out = {}
    for item in (text or "").split(","):
        if not item.strip():
            continue
        if "=" not in item:
            raise ValidationError(f"--thresholds takes stress=S,stretch=E, got {item!r}")
        k, v = (x.strip() for x in item.split("=", 1))
        if k not in ("stress", "stretch"):
            raise ValidationError(f"--thresholds: key must be stress or stretch, got {k!r}")
        si = v.lower().endswith("pa")
        try:
            x = float(v[:-2] if si else v)
        except ValueError:
            raise ValidationError(f"--thresholds: {k} must be a number, got {v!r}") from None
        if si:
            if k != "stress":
                raise ValidationError("--thresholds: only stress takes a unit (Pa)")
            if scales is None:
                raise ValidationError("--thresholds in Pa needs a scene in SI units (--scene table2 or an [si] file)")
            x /= scales.pressure
        out[k] = x
    return out


def _offset_spec(args, spec):
    from .damagemap import parse_axis
    from .offsetmap import OffsetSpec
    sc = spec.scene
    if args.thresholds:
        raise ValidationError("--thresholds applies to the radial map, not to --offset")
    if getattr(sc, "geometry", "radial") != "radial":
        if len(sc.lesions) != 1 or not sc.lesions[0].is_sphere or not sc.lesions[0].on_axis:
            raise ValidationError("--offset moves one spherical lesion on the z axis: the scene file must "
                                  "hold exactly one such [[lesion]]")
        a = sc.lesions[0].radius
    else:
        a = sc.edges[0] if sc.edges else None
    if args.rd is not None:
        rd = parse_axis(args.rd, "--R-damage", log=False)
        if len(rd) != 1:
            raise ValidationError("--R-damage with --offset is the lesion radius a: give one value")
        a = rd[0]
    if a is None:
        raise ValidationError("--offset needs the lesion radius: --R-damage A, or a scene with a damaged layer "
                              "or one [[lesion]]")
    backend = args.backend if args.backend != "spectral" else "axisym"
    if args.n is not None and args.tol is not None:
        raise ValidationError("map --offset: give --n (a fixed resolution) or --tol (certified), not both")
    tol = args.tol if args.tol is not None else 1e-2
    ds = parse_axis(args.offset, "--offset", log=False)
    return OffsetSpec(sc, parse_axis(args.gamma, "--gamma", allow_inf=True), parse_axis(args.lp, "--Lp-damaged"),
                      ds, a, backend=backend, tol=tol, n=args.n), backend


def _map(args):
    from .cliargs import scene_from_args
    from .damagemap import MapSpec, parse_axis, run_map
    from .jsonio import jsonable
    spec = scene_from_args(args)
    if args.offset is not None:
        ms, backend = _offset_spec(args, spec)
        from .api import get_backend
        get_backend(backend)
        summary = run_map(ms, args.out, scheduler=args.scheduler, workers=args.workers)
        return _map_summary(args, summary)
    if args.n is not None:
        raise ValidationError("--n applies to the offset map (--offset); the radial map is certified at --tol")
    if args.rd is None:
        raise ValidationError("map needs --R-damage (or --offset for a lesion moved along z)")
    if args.tol is None:
        args.tol = 1e-8
    ms = MapSpec(spec.scene, parse_axis(args.gamma, "--gamma", allow_inf=True), parse_axis(args.lp, "--Lp-damaged"),
                 parse_axis(args.rd, "--R-damage", log=False), backend=args.backend, tol=args.tol,
                 thresholds=_thresholds(args.thresholds, spec.scales))
    from .api import get_backend
    get_backend(args.backend).check(spec.scene)
    from .scenefile import Units
    summary = run_map(ms, args.out, scheduler=args.scheduler, workers=args.workers,
                      units=None if spec.scales is None else Units(spec.scales))
    return _map_summary(args, summary)


def _map_summary(args, summary):
    from .jsonio import jsonable
    if args.json:
        print(json.dumps(jsonable(summary)))
    else:
        o = summary["outcomes"]
        print(f"map: {summary['points']} points ({o['ok']} ok, {o['no_solution']} no steady state, {o['failed']} "
              f"failed) in {summary['wall_time_s']:.1f} s on {summary['engine']}; "
              f"{summary['resumed_chunks']} chunks resumed; files in {args.out}")
    return 0


def _write_vtu(sol, out, label, xdmf=False):
    """DIR/<label>.vtu (and with ``xdmf`` DIR/<label>.xdmf + .h5) and a PNG slice through each lesion
    centre (x = const); single files replaced atomically, DIR created if missing, nothing else touched."""
    import os
    import re
    from . import vtkout
    if os.path.exists(out) and not os.path.isdir(out):
        raise ValidationError(f"--vtu {out}: not a folder")
    os.makedirs(out, exist_ok=True)
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", label) or "answer"
    files = [vtkout.write_vtu(sol, os.path.join(out, f"{stem}.vtu"))]
    if xdmf:
        files += [vtkout.write_vtu(sol, os.path.join(out, f"{stem}.xdmf")), os.path.join(out, f"{stem}.h5")]
    centres = [L.centre for L in sol.scene.lesions] or [(0.0, 0.0, 0.0)]
    for i, c in enumerate(centres):
        files.append(vtkout.slice_png(sol, os.path.join(out, f"{stem}_slice{i}.png"), point=c, normal=(1, 0, 0)))
    return [str(f) for f in files]


def _solve_lesion(args, spec, units) -> int:
    """``solve`` on a lesion scene: ``--at`` points ρ,z (or x,y,z) separated by ';'."""
    from .api import get_backend
    from .lesion_records import lesion_record, parse_points
    scene = spec.scene
    if args.times:
        raise ValidationError("--times applies to dynamic scenes only (lesion scenes are steady)")
    at = parse_points(args.at, scene.geometry) if args.at else None
    if units is not None and at is not None:
        at = units.points(at)
    be = get_backend(args.backend)
    be.check(scene)
    t0 = time.perf_counter()
    sol = be.solve(scene, n=args.n, tol=args.tol)
    wall = time.perf_counter() - t0
    rec = lesion_record(sol, spec.label, args.backend, at, wall, units=units)
    if args.vtu:
        rec["files"] = _write_vtu(sol, args.vtu, spec.label, xdmf=args.xdmf)
    if args.json:
        print(json.dumps(rec))
        return 0
    for f in rec.get("files", ()):
        print(f"wrote {f}")
    d = rec["diagnostics"]
    print(f"{spec.label} / {args.backend}: converged in {wall:.3f} s (resolution {d.get('resolution')})")
    est = d.get("error_estimate")
    if est:
        print(f"certified relative error ≤ {est['relative']:.2e} in every reported quantity ({est['method']})")
    a = rec["at"]
    cols = [c for c in ("rho", "x", "y", "z") if c in a]
    unit = lambda k: f" [{rec['units'][k]}]" if "units" in rec else ""
    print(" ".join(f"{c + unit(c):>12}" for c in cols)
          + "".join(f" {k + unit(k):>15}" for k in ("p", "u", "J", "principal_stretch")))
    for i in range(len(a["p"])):
        print(" ".join(f"{a[c][i]:12.6g}" for c in cols)
              + "".join(f" {a[k][i]:15.8g}" for k in ("p", "u", "J", "principal_stretch")))
    for k, v in rec["periphery"].items():
        where = ", ".join(f"{x:.4g}" for x in rec["periphery_at"][k])
        print(f"periphery: {k} = {v:.6g} at ({where})")
    print(f"outflow (per unit solid angle): {rec['outflow']:.8g}{unit('outflow')}")
    return 0


def _solve(args) -> int:
    import math
    from .cliargs import floats, scene_from_args
    from .api import get_backend
    from .jsonio import solution_record
    from .scenefile import Units
    spec = scene_from_args(args)
    if args.mesh:
        from .scenefile import with_mesh
        spec = with_mesh(spec, args.mesh)
    scene = spec.scene
    if args.xdmf and not args.vtu:
        raise ValidationError("--xdmf writes beside --vtu DIR: give --vtu DIR too")
    if args.vtu and getattr(scene, "geometry", "radial") != "3d":
        raise ValidationError("--vtu needs a 3-D answer (a 3-D lesion or mesh scene, backend fem3d or fem3d-p1)")
    if args.n is not None and args.n < 1:
        raise ValidationError(f"--n must be an integer >= 1, got {args.n}")
    if args.tol is not None and not (args.tol > 0 and math.isfinite(args.tol)):
        raise ValidationError(f"--tol must be finite and > 0, got {args.tol}")
    units = None
    if args.units == "si":
        if spec.scales is None:
            raise ValidationError("--units si needs a scene in SI units (--scene table2 or a --scene-file with [si])")
        units = Units(spec.scales)
    if getattr(scene, "geometry", "radial") != "radial":
        return _solve_lesion(args, spec, units)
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
