"""``edema-verify report``: a report assembled from sections, each building only what its scene needs.

Without a scene the report is the paper's (figures 3–7, comparisons, work-precision
with the peer, certified-output tables, cost per unknown, the stiff/extreme sweep,
convergence, the claims), every section at the size of a first run (about 80 s on 2
cores; ``quick``: a smoke run for the tests); ``bench`` (a directory written by
``edema-verify bench``) puts the full-size studies in place of the sections that have
them. With ``--scene`` / ``--scene-file`` every section decides
from the scene whether it applies (steady or dynamic, small or finite strain,
Γ̄ finite or not, a closed form or not) and the report lists the sections it left
out, with the reason. Sections live one per module in
:mod:`edema_verify.report.sections`; the skeleton is :mod:`edema_verify.report.core`.

Everything is written to a temporary folder first and moved into place at the
end, so an interrupted run leaves nothing half-written. Sweeps go through a
``concurrent.futures.Executor`` (a process pool sized to the machine by default);
timings are measured serially in this process (median of repeats, warm-up
excluded). Progress: one line per section on stderr with the elapsed time and an
estimate of the time left.
"""
from __future__ import annotations

import json
import os
import time
import warnings

from .core import Context, Part, Section, time_left

__all__ = ["build_report", "select_sections", "Section", "Part", "Context"]


def select_sections(ctx, only=None):
    """(sections that apply, [(section, reason) left out]); ``only``: names to build, the others
    left out as not selected."""
    from .sections import ORDER
    built, left = [], []
    for cls in ORDER:
        s = cls()
        why = "not selected" if only is not None and s.name not in only else s.leave_out(ctx)
        (left.append((s, why)) if why else built.append(s))
    return built, left


def _unserved(ctx):
    """[(backend, reason)] of the run's backends that cannot serve the scene."""
    from ..api import get_backend
    from ..errors import Unsupported
    out = []
    if ctx.paper:
        return out
    for b in ctx.backends:
        try:
            get_backend(b).check(ctx.scene)
        except Unsupported as exc:
            out.append((b, str(exc)))
    return out


def build_report(out="edema-report", quick=False, spec=None, backends=None, executor=None, bench=None,
                 sections=None) -> dict:
    """Build the report into ``out`` (atomically); returns a summary (files, sections, claims, wall time).

    ``spec``: a :class:`~edema_verify.scenefile.SceneSpec` (None: the paper report);
    ``backends``: names or specs (default: every registered backend); ``bench``: a bench
    directory (the paper report only) whose studies replace the sections' own runs;
    ``sections``: names of the sections to build (default all that apply; a section that reads
    an earlier one's data, e.g. the claims, needs that one selected too)."""
    from ..api import backend_names, get_backend
    from ..errors import ValidationError
    from ..parallel import process_pool
    from ..output import atomic_directory
    geometry = "radial" if spec is None else getattr(spec.scene, "geometry", "radial")
    backends = list(backends or backend_names(geometry))
    for b in backends:
        get_backend(b)
    if sections is not None:
        from .sections import ORDER
        bad = sorted(set(sections) - {c.name for c in ORDER})
        if bad:
            raise ValidationError(f"no report section named {bad[0]!r}; sections: {', '.join(c.name for c in ORDER)}")
    if bench is not None:
        if spec is not None:
            raise ValidationError("--bench holds studies of the paper's scenes: it applies to the report without "
                                  "--scene / --scene-file")
        from ..bench import BenchResults
        bench = BenchResults(bench)
    out = os.path.abspath(out)
    own = executor is None
    if own:
        executor = process_pool()
    try:
        with atomic_directory(out, prefix=".report-") as tmp:
            summary = _build(Context(tmp, quick, spec, backends, executor, bench), out, sections)
        summary["files"] = sorted(os.listdir(out))
        return summary
    finally:
        if own:
            executor.shutdown()


def _build(ctx, out, only=None):
    from ..jsonio import jsonable
    from .html import to_html
    warnings.simplefilter("ignore", UserWarning)
    sections, left = select_sections(ctx, only)
    unserved = _unserved(ctx)
    ctx.backends = [b for b in ctx.backends if b not in dict(unserved)]
    cost = {s.name: s.expected_cost(ctx) for s in sections}
    total, done_cost = sum(cost.values()), 0.0
    parts, timings, cpu = [], {}, {}
    for s in sections:
        left_s = time_left(total - done_cost, done_cost, time.perf_counter() - ctx.t0)
        ctx.log(f"section {s.name}: {s.title} (about {left_s:.0f} s left)")
        t0, c0 = time.perf_counter(), time.process_time()
        part = s.build(ctx)
        timings[s.name], cpu[s.name] = time.perf_counter() - t0, time.process_time() - c0
        parts.append((s, part))
        done_cost += cost[s.name]
    wall = time.perf_counter() - ctx.t0
    title = "edema-verify report" + ("" if ctx.paper else f": {ctx.spec.label}")
    run = "Quick" if ctx.quick else "Default"
    md = [f"# {title}", "", f"{run} run, {wall:.1f} s wall time, backends: {', '.join(ctx.backends)}."
          + (f" Full-size studies from the bench run {ctx.bench.path} ({ctx.bench.index['date']}): "
             f"{', '.join(s.name for s in sections if s.from_bench(ctx) is not None) or 'none that apply'}."
             if ctx.bench is not None else " The heavy studies (cost and memory per unknown to N = 1e6, the full "
             "work-precision, stress and map runs) are `edema-verify bench`; `report --bench DIR` shows them here.")]
    if not ctx.paper:
        sc = ctx.scene
        md += ["", f"Scene: {sc.regime}, {sc.kinematics} strain; parameters {json.dumps(jsonable(sc.params()))}"
               + (f"; SI scales: length {ctx.spec.scales.length:g} m, pressure {ctx.spec.scales.pressure:g} Pa, "
                  f"time {ctx.spec.scales.time:.4g} s" if ctx.spec.scales else "") + "."]
        if ctx.spec.si:
            from ..scenefile import SI_UNITS
            md += ["", "Given in SI: " + ", ".join(f"{k} = {v if not isinstance(v, list) else ', '.join(map(str, v))} "
                                                   f"{SI_UNITS[k]}" for k, v in ctx.spec.si.items()
                                                   if (k != "t_end" or sc.regime == "dynamic") and v != [])
                   + ". Figures and tables show lengths in mm, pressures and stresses in Pa, times in s or h; the "
                     "CSVs keep the dimensionless values, with SI columns beside them (suffix: the unit)."]
    for i, (s, part) in enumerate(parts, 1):
        md += ["", f"## {i}. {s.title}", "", part.markdown, ""]
        for fname, caption in part.figures:
            md += [f"![{caption}]({fname})", ""]
        for fname, what in part.tables:
            md += [f"CSV: [{fname}]({fname}) ({what})", ""]
    md += ["", "## Left out", "", "| section | why |", "|---|---|"]
    md += [f"| {s.title} | {why} |" for s, why in left] or ["| — | — |"]
    md += [f"| backend {b} | {why} |" for b, why in unserved]
    md = "\n".join(md) + "\n"
    with open(ctx.path("report.md"), "w") as fh:
        fh.write(md)
    with open(ctx.path("index.html"), "w") as fh:
        fh.write(to_html(md, title))
    data = {"sections": {s.name: part.data for s, part in parts}, "left_out": {s.name: why for s, why in left},
            "unserved": dict(unserved), "quick": ctx.quick, "wall_time_s": wall, "section_times_s": timings,
            "section_main_cpu_s": cpu, "bench": None if ctx.bench is None else ctx.bench.path,
            "scene": None if ctx.paper else ctx.scene.params(), **{k: v for k, v in ctx.data.items()
                                                                     if k in ("claims", "stress", "comparison")}}
    with open(ctx.path("data.json"), "w") as fh:
        json.dump(jsonable(data), fh)
    ctx.log(f"wrote the report in {wall:.1f} s ({len(parts)} sections, {len(left)} left out)")
    return {"out": out, "wall_time_s": wall, "sections": [s.name for s, _ in parts],
            "left_out": {s.name: why for s, why in left}, "unserved": dict(unserved), "section_times_s": timings,
            "claims": ctx.data.get("claims", []),
            "stress": ctx.data.get("stress", {}).get("summary")}
