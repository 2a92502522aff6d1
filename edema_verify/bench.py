"""``edema-verify bench``: the heavy studies a first run leaves out, as machine-readable results.

Studies (``--only NAME,...``; default all of :data:`STUDIES`):

* ``scaling``: time and memory per unknown of fd and fem, steady (fig3) to N = 1e6 cells and
  dynamic (fig5, t_end = 1) to 1e5. Each size runs in a fresh spawned worker process
  (single-threaded BLAS, nothing else in it): a warm-up solve at N = :data:`WARMUP_CELLS`
  (imports, caches), then **memory**: the worker's peak resident set
  (``getrusage(RUSAGE_SELF).ru_maxrss``) after the first solve at N minus its resident set
  just before that solve (``/proc/self/statm``); then **time**: the median of ``repeats``
  further solves at N, the first one being the warm-up (:func:`~edema_verify.benchmarks.timed`).
* ``work_precision``: the two steady fig3 cases, every backend's ``--tol`` path and fixed grids
  and the peer, 3 repeats each after a warm-up per setting, median, in this process; with the
  peer ratios (true error in p and u; in every quantity) and the effectivities.
* ``stress``: the full stiff/extreme grid (300 cases × every backend) on a process pool.
* ``map``: the damage map, 41 Γ̄ × 41 Lp̄_damaged × 5 R_damage at tol 1e-8.
* ``lesion``: the axisymmetric backend's time and memory per unknown (one off-centre lesion,
  small strain: a pressure and an elasticity solve on directly assembled matrices, SuperLU up to
  1.5e4 unknowns per block and geometric-multigrid CG above; finite strain: Newton),
  nested levels to about 1e6 unknowns, each level in a fresh worker measured as ``scaling``;
  and the offset map (``map --offset``) of 3 Γ̄ × 2 Lp̄ lesion × 15 d, finite strain, tol 1e-2.

Layout of DIR: ``index.json`` (format, date, machine, versions; per study: date, wall time,
sizes, backends, files) and per study ``<study>.json`` (everything, with how it was measured)
and ``<study>.csv`` (a row per measurement); the map adds ``map/`` (its own files: ``map.csv``
with the INTERFACE columns, ``map.nc``, the figures). Written atomically: into a hidden sibling
that replaces DIR only when every selected study has finished; studies not selected are carried
over unchanged from an existing DIR (each keeps its own date), so ``--only`` refreshes part of
a bench directory. ``edema-verify report --bench DIR`` shows the results (:class:`BenchResults`).
"""
from __future__ import annotations

import datetime
import json
import os
import shutil
import time

from .errors import ValidationError

__all__ = ["STUDIES", "SIZES", "run_bench", "parse_only", "scaling_point", "BenchResults", "MEMORY_METHOD"]

STUDIES = ("scaling", "work_precision", "stress", "map", "lesion")
FORMAT = 1
WARMUP_CELLS = 100

#: what each study runs: ``full`` (``bench``) and ``tiny`` (``bench --tiny``: a dry run of the
#: pipeline in seconds, for tests; its results are marked as such wherever they are shown)
SIZES = {
    "full": {"scaling": {"steady": (1e3, 1e4, 1e5, 1e6), "dynamic": (1e3, 1e4, 1e5), "repeats": 1},
             "work_precision": {"repeats": 3, "every": 1},
             "stress": {"every": 1},
             "map": {"n": 41, "R_damage": (0.1, 0.2, 0.3, 0.5, 0.7), "tol": 1e-8},
             "lesion": {"levels": {"small": (0, 1, 2, 3, 4, 5), "finite": (0, 1, 2, 3)}, "repeats": 1,
                        "offset_d": tuple(round(0.05 * i, 10) for i in range(15)), "offset_tol": 1e-2,
                        "gammas": (0.01, 1.0, 100.0), "Lp_lesions": (10.0, 1000.0)}},
    "tiny": {"scaling": {"steady": (100,), "dynamic": (100,), "repeats": 1},
             "work_precision": {"repeats": 1, "every": 3},
             "stress": {"every": 97},
             "map": {"n": 3, "R_damage": (0.2,), "tol": 1e-6},
             "lesion": {"levels": {"small": (0, 1), "finite": (0,)}, "repeats": 1, "offset_d": (0.0, 0.3),
                        "offset_tol": 3e-2, "gammas": (1.0,), "Lp_lesions": (10.0,)}},
}

MEMORY_METHOD = (f"peak resident set of a fresh worker process after the first solve at N "
                 f"(getrusage(RUSAGE_SELF).ru_maxrss) minus its resident set just before it (/proc/self/statm), "
                 f"after a warm-up solve at N = {WARMUP_CELLS}; 'bound': the peak did not rise above the worker's "
                 f"earlier peak, so the value is an upper bound")
TIMING_METHOD = ("median of {repeats} solve(s) at N after the memory-measured first one (the warm-up), in the "
                 "same worker (single-threaded BLAS)")

# declared seconds on 2 cores, for the progress estimate (the observed pace corrects them)
_SPAWN_S = 2.0
_PER_CELL_S = {("fd", "steady"): 2e-5, ("fem", "steady"): 6e-5, ("fd", "dynamic"): 4e-4, ("fem", "dynamic"): 2e-3}
_WP_CASE_S = 12.0            # one steady case, every backend, at 3 repeats (4 solves per setting)
_STRESS_CASE_S = 0.8
_MAP_POINT_S = 0.006
_LESION_UNKNOWN_S = {"small": 5e-6, "finite": 1e-4}
_OFFSET_POINT_S = 8.0


def _rss_now():
    """This process's resident set [bytes] now (None where /proc is missing)."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return None


def _peak_rss():
    """This process's peak resident set so far [bytes]."""
    import resource
    import sys
    r = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return r if sys.platform == "darwin" else r * 1024


def _measure(warm, solve, repeats):
    """(answer, median seconds, memory record) of ``solve()`` in this (fresh) process after ``warm()``
    (module docstring: memory of the first solve, then the median of ``repeats``)."""
    import gc
    from .benchmarks import timed
    warm()
    gc.collect()
    peak0, rss0 = _peak_rss(), _rss_now()
    first = {}

    def measured():
        solve()
        first["peak"] = _peak_rss()

    sol, wall = timed(solve, repeats, warmup=measured)
    base = peak0 if rss0 is None else rss0
    mem = {"memory_bytes": max(first["peak"] - base, 0), "memory_bound": bool(first["peak"] <= peak0 or rss0 is None),
           "rss_before_bytes": base, "peak_bytes": first["peak"]}
    return sol, wall, mem


def lesion_scaling_point(backend, kinematics, level, repeats=1):
    """One level of the lesion scaling study (one lesion a = 0.2 at d = 0.3, Γ̄ = 1, Lp̄ 10 / 0.1,
    n = 4 base cells), in a fresh worker: a row like :func:`scaling_point`'s, with the solver."""
    from .api import get_backend
    from .lesions import LesionScene
    be = get_backend(backend)
    sc = LesionScene.off_centre(a=0.2, d=0.3, Lp_lesion=10.0, Lp_tissue=0.1, kinematics=kinematics, gamma=1.0)
    sol, wall, mem = _measure(lambda: be.solve(sc, n=4, level=0), lambda: be.solve(sc, n=4, level=level), repeats)
    k = sol.resolution["unknowns"]
    return {"backend": backend, "kinematics": kinematics, "level": level, "elements": sol.resolution["elements"],
            "unknowns": k, "time_s": wall, "per_unknown_s": wall / k, **mem,
            "memory_per_unknown_bytes": mem["memory_bytes"] / k, "solver": sol.diagnostics.get("solver"),
            "newton_iterations": sol.iterations, "repeats": repeats}


def scaling_point(backend, regime, n, repeats=1):
    """One size of the scaling study, run in a fresh worker process (module docstring): a row
    {backend, regime, cells, unknowns, time_s, per_unknown_s, memory_bytes, memory_per_unknown_bytes,
    memory_bound, rss_before_bytes, peak_bytes, steps, repeats}."""
    from .api import get_backend
    from .benchmarks import scaling_scene, unknowns
    be = get_backend(backend)
    sc = scaling_scene(regime)
    sol, wall, mem = _measure(lambda: be.solve(sc, n=min(WARMUP_CELLS, n)), lambda: be.solve(sc, n=n), repeats)
    k = unknowns(sol, n, regime)
    return {"backend": backend, "regime": regime, "cells": n, "unknowns": k, "time_s": wall,
            "per_unknown_s": wall / k, "memory_bytes": mem["memory_bytes"],
            "memory_per_unknown_bytes": mem["memory_bytes"] / k, "memory_bound": mem["memory_bound"],
            "rss_before_bytes": mem["rss_before_bytes"], "peak_bytes": mem["peak_bytes"],
            "steps": sol.diagnostics.get("steps"), "repeats": repeats}


def _in_fresh_process(fn, *args):
    from .parallel import process_pool
    with process_pool(1) as ex:
        return ex.submit(fn, *args).result()


class _Tracker:
    """The bench's progress bar over declared seconds."""

    def __init__(self, total, show):
        from .progress import ProgressBar
        from .report.core import PACE_PRIOR
        self.bar = ProgressBar("bench", total, prior=PACE_PRIOR, every=0.02) if show else None
        self.done, self.label = 0.0, ""

    def step(self, label):
        self.label = label
        if self.bar:
            self.bar.update(self.done, label, step=label)

    def part(self, seconds, note):
        if self.bar:
            self.bar.update(self.done + seconds, note, step=self.label)

    def finish(self, seconds):
        self.done += seconds

    def close(self):
        if self.bar:
            self.bar.close()


def _scaling_plan(size, backends):
    return [(b, regime, int(N)) for regime in ("steady", "dynamic") for b in ("fd", "fem") if b in backends
            for N in size[regime]]


def _point_cost(backend, regime, n, repeats):
    return _SPAWN_S + (1 + repeats) * _PER_CELL_S.get((backend, regime), 1e-3) * n


def _cost(name, size, backends):
    """Declared seconds of a study."""
    if name == "scaling":
        return sum(_point_cost(b, r, n, size["repeats"]) for b, r, n in _scaling_plan(size, backends))
    if name == "work_precision":
        return 2 * _WP_CASE_S * (size["repeats"] + 1) / 4 / size["every"] * len(backends) / 5
    if name == "stress":
        from .stress import stress_cases
        return _STRESS_CASE_S * len(stress_cases(every=size["every"])) * len(backends) / 5
    if name == "lesion":
        return (sum(_lesion_level_cost(k, L, size["repeats"]) for k, levels in size["levels"].items() for L in levels)
                + _OFFSET_POINT_S * len(size["offset_d"]) * len(size["gammas"]) * len(size["Lp_lesions"]))
    return _MAP_POINT_S * size["n"] ** 2 * len(size["R_damage"]) + _SPAWN_S


def _lesion_level_cost(kinematics, level, repeats):
    return _SPAWN_S + (1 + repeats) * _LESION_UNKNOWN_S[kinematics] * 15000 * 4.0 ** (level - 2)


def _scaling(tmp, size, backends, track):
    from .output import write_csv, write_json
    rows = []
    for b, regime, n in _scaling_plan(size, backends):
        track.step(f"scaling: {b} {regime} N = {n}")
        rows.append(_in_fresh_process(scaling_point, b, regime, n, size["repeats"]))
        track.finish(_point_cost(b, regime, n, size["repeats"]))
    write_json(os.path.join(tmp, "scaling.json"),
               {"study": "scaling", "rows": rows, "memory_method": MEMORY_METHOD,
                "timing_method": TIMING_METHOD.format(repeats=size["repeats"]),
                "scenes": {"steady": "fig3", "dynamic": "fig5, t_end = 1"}})
    write_csv(os.path.join(tmp, "scaling.csv"), rows)
    return ["scaling.json", "scaling.csv"]


def _work_precision(tmp, size, backends, track):
    from .benchmarks import all_peer_ratios, effectivity_summary, paper_steady_cases, work_precision
    from .output import write_csv, write_json
    cases, flat = {}, []
    per_case = _cost("work_precision", size, backends) / 2
    for label, key, sc in paper_steady_cases():
        track.step(f"work-precision: {label}")
        steps = [0]

        def log(msg):
            steps[0] += 1
            track.part(min(steps[0] / 40, 0.95) * per_case, msg)
        wp = work_precision(sc, backends, repeats=size["repeats"], every=size["every"], log=log, warmup="each")
        cases[key] = {"label": label, **wp, "peer_ratios": all_peer_ratios(wp["rows"]),
                      "effectivity": effectivity_summary(wp["rows"])}
        for r in wp["rows"]:
            row = {"case": key, **{k: v for k, v in r.items() if k not in ("true", "estimates", "effectivity")}}
            row.update({f"true_{q}": v for q, v in (r.get("true") or {}).items()})
            row.update({f"estimate_{q}": v for q, v in (r.get("estimates") or {}).items()})
            flat.append(row)
        track.finish(per_case)
    write_json(os.path.join(tmp, "work_precision.json"),
               {"study": "work_precision", "repeats": size["repeats"], "every": size["every"], "warmup": "each",
                "cases": cases,
                "timing_method": f"median of {size['repeats']} runs after one warm-up, serially in one process"})
    write_csv(os.path.join(tmp, "work_precision.csv"), flat)
    return ["work_precision.json", "work_precision.csv"]


def _stress(tmp, size, backends, track):
    from .output import write_csv, write_json
    from .parallel import process_pool
    from .stress import TOL, run_stress, stress_cases, stress_markdown, summarise
    n = len(stress_cases(every=size["every"]))
    track.step(f"stress: {n} cases")
    per = _cost("stress", size, backends) / max(n, 1)
    with process_pool() as ex:
        rows = run_stress(ex, backends=backends, every=size["every"],
                          progress=lambda i, m: track.part(i * per, f"stress: {i}/{m} cases"))
    summary = summarise(rows)
    write_json(os.path.join(tmp, "stress.json"), {"study": "stress", "tol": TOL, "cases": n, "every": size["every"],
                                                  "rows": rows, "summary": summary})
    write_csv(os.path.join(tmp, "stress.csv"), [{k: v for k, v in r.items() if k != "effectivities"} for r in rows])
    with open(os.path.join(tmp, "stress.md"), "w") as fh:
        fh.write(stress_markdown(rows, summary))
    track.finish(per * n)
    return ["stress.json", "stress.csv", "stress.md"]


def _map(tmp, size, backends, track):
    from .damagemap import run_map, square_spec
    from .output import write_json
    from .scene import named_scene
    spec = square_spec(named_scene("fig3"), size["n"], size["R_damage"], size["tol"], backends)
    track.step(f"map: {len(spec.points())} points")
    cost = _cost("map", size, backends)
    s = run_map(spec, os.path.join(tmp, "map"), progress=lambda d, m: track.part(cost * d / m, f"map: {d}/{m} points"))
    write_json(os.path.join(tmp, "map.json"), {"study": "map", "summary": s, "grid": spec.manifest(),
                                               "csv": "map/map.csv"})
    track.finish(cost)
    return ["map.json", "map"]


def _lesion(tmp, size, backends, track):
    from .damagemap import run_map
    from .lesions import LesionScene
    from .offsetmap import OffsetSpec
    from .output import write_csv, write_json
    rows = []
    for kin, levels in size["levels"].items():
        for L in levels:
            track.step(f"lesion scaling: axisym {kin} level {L}")
            rows.append(_in_fresh_process(lesion_scaling_point, "axisym", kin, L, size["repeats"]))
            track.finish(_lesion_level_cost(kin, L, size["repeats"]))
    base = LesionScene.off_centre(a=0.2, d=0.0, Lp_lesion=10.0, Lp_tissue=0.1, kinematics="finite")
    spec = OffsetSpec(base, size["gammas"], size["Lp_lesions"], size["offset_d"], 0.2, backend="axisym",
                      tol=size["offset_tol"])
    n = len(spec.points())
    track.step(f"offset map: {n} points")
    cost = _OFFSET_POINT_S * n
    s = run_map(spec, os.path.join(tmp, "offset_map"),
                progress=lambda d, m: track.part(cost * d / m, f"offset map: {d}/{m} points"))
    track.finish(cost)
    write_json(os.path.join(tmp, "lesion.json"),
               {"study": "lesion", "rows": rows, "memory_method": MEMORY_METHOD,
                "timing_method": TIMING_METHOD.format(repeats=size["repeats"]),
                "scene": "one lesion a = 0.2 at d = 0.3, Γ̄ = 1, Lp̄ 10 inside / 0.1 outside, n = 4 base cells",
                "offset_map": {"summary": s, "grid": spec.manifest(), "csv": "offset_map/map.csv"}})
    write_csv(os.path.join(tmp, "lesion.csv"), rows)
    return ["lesion.json", "lesion.csv", "offset_map"]


_RUN = {"scaling": _scaling, "work_precision": _work_precision, "stress": _stress, "map": _map, "lesion": _lesion}


def parse_only(text):
    """The studies of ``--only A,B`` (None: every study), in :data:`STUDIES` order."""
    if not text:
        return list(STUDIES)
    names = [t.strip() for t in text.split(",") if t.strip()]
    bad = [n for n in names if n not in STUDIES]
    if bad or not names:
        raise ValidationError(f"--only takes study names from {', '.join(STUDIES)}, got {text!r}")
    return [s for s in STUDIES if s in names]


def _existing_index(out):
    """The index of a bench directory at ``out`` (None when there is none); refuses a non-empty
    folder that is not a bench directory."""
    if not os.path.exists(out):
        return None
    if not os.path.isdir(out):
        raise ValidationError(f"--out {out} is a file, not a folder")
    if not os.path.exists(os.path.join(out, "index.json")):
        if os.listdir(out):
            raise ValidationError(f"--out {out} is not empty and holds no bench index.json: refusing to replace it")
        return None
    return BenchResults(out).index


def run_bench(out="edema-bench", only=None, backends=None, tiny=False, progress=True) -> dict:
    """Run the studies ``only`` (default all) into ``out`` atomically; returns the index (and ``out``)."""
    from .api import backend_names, get_backend
    from .machine import environment
    from .output import atomic_directory, write_json
    if not str(out).strip():
        raise ValidationError("--out must name a folder (got an empty name)")
    studies = list(only or STUDIES)
    backends = list(backends or backend_names("radial"))
    for b in backends:
        get_backend(b)
    out = os.path.abspath(out)
    old = _existing_index(out)
    level = "tiny" if tiny else "full"
    sizes = SIZES[level]
    env = environment()
    machine = {k: env[k] for k in ("cpu", "cores", "platform", "python")}
    track = _Tracker(sum(_cost(s, sizes[s], backends) for s in studies), progress)
    t_all = time.perf_counter()
    try:
        with atomic_directory(out, prefix=".bench-") as tmp:
            entries = {}
            for name, entry in (old or {}).get("studies", {}).items():
                if name in studies:
                    continue
                for f in entry["files"]:
                    src = os.path.join(out, f)
                    if not os.path.exists(src):
                        raise ValidationError(f"{out}: index.json lists {f} for the study {name}, but it is missing; "
                                              f"rerun that study (--only {name}) or use another --out")
                    (shutil.copytree if os.path.isdir(src) else shutil.copy2)(src, os.path.join(tmp, f))
                entries[name] = entry
            for name in studies:
                t0 = time.perf_counter()
                files = _RUN[name](tmp, sizes[name], backends, track)
                entries[name] = {"date": datetime.datetime.now().isoformat(timespec="seconds"),
                                 "wall_time_s": time.perf_counter() - t0, "sizes": sizes[name], "level": level,
                                 "backends": backends, "machine": machine, "files": files}
            index = {"format": FORMAT, "tool": "edema-verify bench", "date": env["date"], "machine": machine,
                     "versions": env["packages"], "wall_time_s": time.perf_counter() - t_all,
                     "studies": {s: entries[s] for s in STUDIES if s in entries}}
            write_json(os.path.join(tmp, "index.json"), index)
    finally:
        track.close()
    return {"out": out, **index}


class BenchResults:
    """A bench directory read back (``report --bench DIR``): ``index`` and :meth:`study`."""

    def __init__(self, path):
        self.path = os.path.abspath(path)
        ipath = os.path.join(self.path, "index.json")
        if not os.path.isfile(ipath):
            raise ValidationError(f"--bench {path}: no index.json there (write one with edema-verify bench --out {path})")
        try:
            with open(ipath) as fh:
                self.index = json.load(fh)
        except (OSError, ValueError) as exc:
            raise ValidationError(f"--bench {path}: cannot read index.json ({exc})") from None
        if self.index.get("format") != FORMAT or not isinstance(self.index.get("studies"), dict):
            raise ValidationError(f"--bench {path}: index.json is not a bench index of format {FORMAT}")
        self._cache = {}

    def study(self, name):
        """The study's JSON (None when the run has not got it), with its index entry under ``"bench"``."""
        entry = self.index["studies"].get(name)
        if entry is None:
            return None
        if name not in self._cache:
            try:
                with open(os.path.join(self.path, f"{name}.json")) as fh:
                    self._cache[name] = {**json.load(fh), "bench": entry}
            except (OSError, ValueError) as exc:
                raise ValidationError(f"--bench {self.path}: cannot read {name}.json ({exc})") from None
        return self._cache[name]

    def caption(self, name):
        """"from bench run DIR, <date>" (and a warning for a tiny dry run)."""
        entry = self.index["studies"][name]
        tiny = " — tiny sizes (bench --tiny), a dry run, not a measurement" if entry.get("level") == "tiny" else ""
        return f"from bench run {self.path}, {entry['date']}{tiny}"
