"""``edema-verify report``: a report assembled from sections, each building only what its scene needs.

Without a scene the report is the paper's (figures 3–7, comparisons, work-precision
with the peer, certified-output tables, cost per unknown, the stiff/extreme sweep,
convergence, the claims). With ``--scene`` / ``--scene-file`` every section decides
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


def select_sections(ctx):
    """(sections that apply, [(section, reason) left out])."""
    from .sections import ORDER
    built, left = [], []
    for cls in ORDER:
        s = cls()
        why = s.leave_out(ctx)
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


def build_report(out="edema-report", quick=False, spec=None, backends=None, executor=None) -> dict:
    """Build the report into ``out`` (atomically); returns a summary (files, sections, claims, wall time).

    ``spec``: a :class:`~edema_verify.scenefile.SceneSpec` (None: the paper report);
    ``backends``: names or specs (default: every registered backend)."""
    from ..api import backend_names, get_backend
    from ..parallel import process_pool
    from ..output import atomic_directory
    backends = list(backends or backend_names())
    for b in backends:
        get_backend(b)
    out = os.path.abspath(out)
    own = executor is None
    if own:
        executor = process_pool()
    try:
        with atomic_directory(out, prefix=".report-") as tmp:
            summary = _build(Context(tmp, quick, spec, backends, executor), out)
        summary["files"] = sorted(os.listdir(out))
        return summary
    finally:
        if own:
            executor.shutdown()


def _build(ctx, out):
    from ..jsonio import jsonable
    from .html import to_html
    warnings.simplefilter("ignore", UserWarning)
    sections, left = select_sections(ctx)
    unserved = _unserved(ctx)
    ctx.backends = [b for b in ctx.backends if b not in dict(unserved)]
    cost = {s.name: s.cost[0 if ctx.quick else 1] for s in sections}
    total, done_cost = sum(cost.values()), 0.0
    parts, timings = [], {}
    for s in sections:
        left_s = time_left(total - done_cost, done_cost, time.perf_counter() - ctx.t0)
        ctx.log(f"section {s.name}: {s.title} (about {left_s:.0f} s left)")
        t0 = time.perf_counter()
        part = s.build(ctx)
        timings[s.name] = time.perf_counter() - t0
        parts.append((s, part))
        done_cost += cost[s.name]
    wall = time.perf_counter() - ctx.t0
    title = "edema-verify report" + ("" if ctx.paper else f": {ctx.spec.label}")
    md = [f"# {title}", "", f"{'Quick' if ctx.quick else 'Full'} run, {wall:.1f} s wall time, backends: "
          f"{', '.join(ctx.backends)}."]
    if not ctx.paper:
        sc = ctx.scene
        md += ["", f"Scene: {sc.regime}, {sc.kinematics} strain; parameters {json.dumps(jsonable(sc.params()))}"
               + (f"; SI scales: length {ctx.spec.scales.length:g} m, pressure {ctx.spec.scales.pressure:g} Pa, "
                  f"time {ctx.spec.scales.time:.4g} s" if ctx.spec.scales else "") + "."]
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
            "scene": None if ctx.paper else ctx.scene.params(), **{k: v for k, v in ctx.data.items()
                                                                     if k in ("claims", "stress", "comparison")}}
    with open(ctx.path("data.json"), "w") as fh:
        json.dump(jsonable(data), fh)
    ctx.log(f"wrote the report in {wall:.1f} s ({len(parts)} sections, {len(left)} left out)")
    return {"out": out, "wall_time_s": wall, "sections": [s.name for s, _ in parts],
            "left_out": {s.name: why for s, why in left}, "unserved": dict(unserved), "section_times_s": timings,
            "claims": ctx.data.get("claims", []),
            "stress": ctx.data.get("stress", {}).get("summary")}
