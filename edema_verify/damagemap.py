"""The damage map: where stress damage and strain damage dominate, swept on any Executor.

``edema-verify map`` sweeps Γ̄ × Lp̄_damaged × R_damage on a base scene (fig3, or a
scene file, ``--set`` on top). Per point: the periphery (R_damage < R ≤ 1) maxima of the
radial and circumferential compressive stress and stretch, p(0), J(0) and the outflow,
each with its certified error (absolute: the answer's relative estimate times the
quantity's scale), the backend that answered, and the outcome: ``ok``, ``no_solution``
(the scene's Ȳ lies beyond a fold of the finite-strain branch, located by
pseudo-arclength continuation: :mod:`edema_verify.fold`; ``fold`` holds Ȳ*) or
``failed`` (with the reason).

Engine: the points are cut into chunks (about 100 points, at least 4 chunks per
worker), each chunk one task; at most 2 chunks per worker are in flight, refilled as
they complete. Any ``concurrent.futures.Executor`` runs it: a local process pool by
default, ``--scheduler local`` a dask LocalCluster, ``--scheduler ADDRESS`` a
dask.distributed cluster (``Client(ADDRESS).get_executor()``).

Nothing lost: ``DIR/map.json`` holds the arguments; every finished chunk is written to
``DIR/chunks/`` atomically (temporary file, then rename) the moment it completes; a map
killed at any moment and started again with the same arguments skips the chunks on
disk and loses no finished point; other arguments in the same DIR are refused. At
the end ``DIR/map.csv`` (columns: INTERFACE.md), ``DIR/map.nc`` (xarray, dims gamma ×
Lp_damaged × R_damage; needs the optional ``map`` extra) and the figures are written.
"""
from __future__ import annotations

import csv
import json
import math
import os
import time

import numpy as np

from .errors import ConvergenceError, NoSolution, ValidationError

__all__ = ["parse_axis", "MapSpec", "square_spec", "run_map", "map_chunk", "COLUMNS", "MEASURES", "plot_map"]

MEASURES = ("max_compressive_stress_r", "max_compressive_stress_t", "max_stretch_r", "max_stretch_t", "p0", "J0",
            "outflow")
INPUTS = ("gamma", "Lp_damaged", "R_damage")
COLUMNS = [c for k in INPUTS + MEASURES for c in (k, f"{k}_err")] + ["outcome", "backend", "fold", "message"]
OUTCOMES = {"ok": 0, "no_solution": 1, "failed": 2}
VERSION = 1


def parse_axis(text, name, allow_inf=False, log=True):
    """Comma-separated items, each a number ('inf' where allowed) or LO:HI:N (N points,
    log-spaced, or linear when ``log`` is False)."""
    vals = []
    for item in str(text).split(","):
        item = item.strip()
        if not item:
            continue
        if ":" in item:
            parts = item.split(":")
            try:
                lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
            except (ValueError, IndexError):
                raise ValidationError(f"{name}: {item!r} must be LO:HI:N (N an integer)") from None
            if len(parts) != 3 or n < 1 or not (math.isfinite(lo) and math.isfinite(hi)):
                raise ValidationError(f"{name}: {item!r} must be LO:HI:N with finite LO, HI and N >= 1")
            if log and not (lo > 0 and hi > 0):
                raise ValidationError(f"{name}: log-spaced LO:HI:N needs LO, HI > 0, got {item!r}")
            vals += list(np.logspace(math.log10(lo), math.log10(hi), n) if log else np.linspace(lo, hi, n))
        else:
            t = item.lower()
            if t in ("inf", "infinity"):
                if not allow_inf:
                    raise ValidationError(f"{name}: inf is not allowed here")
                vals.append(math.inf)
                continue
            try:
                vals.append(float(t))
            except ValueError:
                raise ValidationError(f"{name}: {item!r} is not a number") from None
    if not vals:
        raise ValidationError(f"{name}: give at least one value")
    out = sorted(set(vals))
    return out


class MapSpec:
    """The map's arguments: the grid, the base scene, the backend, tol, the thresholds."""

    def __init__(self, base_scene, gammas, lps, rds, backend="spectral", tol=1e-8, thresholds=None):
        from .scene import Scene
        for g in gammas:
            if not (g >= 0):
                raise ValidationError(f"--gamma values must be in [0, inf], got {g}")
        for v in lps:
            if not (0 <= v < math.inf):
                raise ValidationError(f"--Lp-damaged values must be finite and >= 0, got {v}")
        for r in rds:
            if not (0 < r < 1):
                raise ValidationError(f"--R-damage values must lie in (0, 1), got {r}")
        if base_scene.regime != "steady":
            raise ValidationError("the damage map is of steady scenes (got a dynamic scene)")
        if not (tol > 0 and math.isfinite(tol)):
            raise ValidationError(f"--tol must be finite and > 0, got {tol}")
        self.base = base_scene
        self.gammas, self.lps, self.rds = list(gammas), list(lps), list(rds)
        self.backend, self.tol = backend, float(tol)
        self.thresholds = thresholds or {}
        healthy = base_scene.Lp[-1] if len(base_scene.Lp) > 1 else base_scene.Lp[0]
        self._kw = dict(name="map", kinematics=base_scene.kinematics, regime="steady", Y=base_scene.Y,
                        lam=base_scene.lam, mu=base_scene.mu, healthy=healthy)
        Scene(kinematics=base_scene.kinematics)          # (the base itself was validated on construction)

    def points(self):
        """(gamma, Lp_damaged, R_damage) in the map's order (R_damage slowest, gamma fastest)."""
        return [(g, lp, rd) for rd in self.rds for lp in self.lps for g in self.gammas]

    def manifest(self) -> dict:
        from .jsonio import jsonable
        return jsonable({"version": VERSION, "gamma": self.gammas, "Lp_damaged": self.lps, "R_damage": self.rds,
                         "scene": {k: v for k, v in self.base.params().items() if k not in ("R_damage", "Lp", "gamma")}
                         | {"Lp_healthy": self._kw["healthy"]}, "backend": self.backend, "tol": self.tol})

    def scene_kwargs(self) -> dict:
        return dict(self._kw)

    #: the CSV columns of a row, and those that hold text
    columns = COLUMNS
    text_columns = ("outcome", "backend", "message")

    @property
    def task(self):
        """The chunk task ``task(kw, points, backend, tol) -> (rows, seconds)`` (top-level: picklable)."""
        return map_chunk

    def finalise(self, rows):
        """The rows as map.csv holds them (here: as computed)."""
        return rows

    def outputs(self, rows, out, units=None):
        """Write what follows from the finished rows (map.nc, figures); returns (netcdf name, figures)."""
        return _write_netcdf(self, rows, os.path.join(out, "map.nc")), plot_map(self, rows, out, units)


def square_spec(base, n, rds, tol, backends):
    """The report's map of ``base``: Γ̄ from 1e-2 to 1e2 and Lp̄_damaged from 1e-1 to 1e3, ``n``
    log-spaced points each, × the damage radii ``rds``; spectral when among ``backends`` (else
    the first of them), fd the fallback."""
    return MapSpec(base, list(np.logspace(-2, 2, n)), list(np.logspace(-1, 3, n)), list(rds),
                   backend="spectral" if "spectral" in backends else backends[0], tol=tol)


def _scene_at(kw, g, lp, rd):
    from .scene import Scene
    return Scene(name=kw["name"], kinematics=kw["kinematics"], regime="steady", edges=(rd,), Lp=(lp, kw["healthy"]),
                 Y=kw["Y"], gamma=g, lam=kw["lam"], mu=kw["mu"])


def _point(kw, g, lp, rd, backend, tol, start=None):
    """One map point's row, and the answer (to warm-start the next point of the chunk)."""
    from .api import get_backend, solve
    from .fold import locate_fold
    from .quantities import probe, steady_quantities
    row = {"gamma": g, "Lp_damaged": lp, "R_damage": rd, "gamma_err": 0.0, "Lp_damaged_err": 0.0, "R_damage_err": 0.0}
    sc = _scene_at(kw, g, lp, rd)
    errors = []
    for be in dict.fromkeys([backend, "fd"]):
        opts = {"start": start} if start is not None and "start" in get_backend(be).options else {}
        try:
            sol = solve(sc, be, tol=tol, **opts)
        except ConvergenceError as exc:
            errors.append(f"{be}: {' '.join(str(exc).split())[:120]}")
            continue
        q = steady_quantities(sol, probe(sol))
        est = sol.error_estimate
        e0 = sol.fields(np.array([0.0]))
        vals = {**sol.periphery(), "p0": float(e0["p"][0]), "J0": float(e0["J"][0]), "outflow": sol.outflow()}
        scale = {**q.scales, "p0": q.scales["p"], "J0": q.scales["J"]}
        key = {"p0": "p", "J0": "J"}
        for k in MEASURES:
            row[k] = vals[k]
            row[f"{k}_err"] = est[key.get(k, k)] * scale[k]
        row.update(outcome="ok", backend=be, fold=None, message="")
        return row, sol
    for k in MEASURES:
        row[k], row[f"{k}_err"] = None, None
    fold = None
    if sc.kinematics == "finite":
        try:
            fold = locate_fold(sc).fold
        except ConvergenceError as exc:
            errors.append(f"fold search: {' '.join(str(exc).split())[:80]}")
    if fold is not None and fold < sc.Y:
        row.update(outcome="no_solution", backend="", fold=fold,
                   message=f"no steady state: Ȳ = {sc.Y:g} beyond the fold Ȳ* = {fold:.6g}")
    else:
        row.update(outcome="failed", backend="", fold=None, message="; ".join(errors)[:400])
    return row, None


def map_chunk(kw, points, backend, tol):
    """Rows of one chunk of points (a task; top-level so a process pool or dask can pickle it)."""
    import warnings
    warnings.simplefilter("ignore")
    t0 = time.perf_counter()
    rows, prev = [], None
    for g, lp, rd in points:       # the map's order: neighbours in Γ̄ follow each other, a good start
        row, sol = _point(kw, g, lp, rd, backend, tol, start=prev)
        rows.append(row)
        prev = sol if sol is not None and sol.backend == backend else None
    return rows, time.perf_counter() - t0


def _write_rows(path, rows, columns=COLUMNS):
    from .jsonio import jsonable
    tmp = os.path.join(os.path.dirname(path), "." + os.path.basename(path) + ".tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=columns)
        w.writeheader()
        for r in rows:
            r = jsonable(r)
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in columns})
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _read_rows(path, columns=COLUMNS, text=("outcome", "backend", "message")):
    rows = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            out = {}
            for k in columns:
                v = r.get(k, "")
                if k in text:
                    out[k] = v
                elif v in ("", "None"):
                    out[k] = None
                else:
                    out[k] = math.inf if v == "inf" else float(v)
            rows.append(out)
    return rows


def _executor(scheduler, workers):
    """(executor, closer): a process pool, a dask LocalCluster or a dask.distributed cluster."""
    if scheduler is None:
        from .parallel import process_pool
        ex = process_pool(workers)
        return ex, ex.shutdown, workers, "process pool (single-threaded BLAS per worker)"
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ValidationError("--scheduler needs dask.distributed: pip install 'edema-verify[map]'") from None
    if scheduler == "local":
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)

        def close():
            client.close()
            cluster.close()
        return client.get_executor(), close, workers, f"dask LocalCluster ({workers} workers)"
    client = Client(scheduler)
    n = max(1, sum(client.nthreads().values()))
    return client.get_executor(), client.close, n, f"dask cluster at {scheduler} ({n} threads)"


def run_map(spec, out, scheduler=None, workers=None, chunk=None, progress=True, executor=None, units=None):
    """Run (or resume) the map ``spec`` (a :class:`MapSpec`, or any spec with its ``points``,
    ``manifest``, ``scene_kwargs``, ``task``, ``columns``, ``text_columns``, ``outputs``,
    ``finalise``, ``backend`` and ``tol``, e.g. :class:`~edema_verify.offsetmap.OffsetSpec`) into ``out``;
    returns a summary (points, outcomes, timings).
    ``progress``: True draws the map's own bar on stderr; a callable is called as
    ``progress(points done, points)`` after each chunk; False is silent. ``units``: draw the
    figures in SI (:func:`plot_map`)."""
    from concurrent.futures import FIRST_COMPLETED, wait
    out = os.path.abspath(out)
    manifest = spec.manifest()
    mpath = os.path.join(out, "map.json")
    os.makedirs(out, exist_ok=True)
    if os.path.exists(mpath):
        with open(mpath) as fh:
            old = json.load(fh)
        diff = [k for k in manifest if old.get(k) != manifest[k]]
        if diff:
            raise ValidationError(f"{out} holds a map with other arguments (they differ in: {', '.join(diff)}); "
                                  "use another --out, or remove that folder")
    elif any(n not in ("chunks",) for n in os.listdir(out)):
        raise ValidationError(f"{out} is not empty and holds no map.json: refusing to mix a map into it")
    else:
        with open(mpath + ".tmp", "w") as fh:
            json.dump(manifest, fh, indent=1)
        os.replace(mpath + ".tmp", mpath)
    cdir = os.path.join(out, "chunks")
    os.makedirs(cdir, exist_ok=True)
    pts = spec.points()
    workers = workers or os.cpu_count() or 1
    size = chunk or max(1, min(100, math.ceil(len(pts) / (4 * workers))))
    chunks = [pts[i:i + size] for i in range(0, len(pts), size)]
    name = lambda i: os.path.join(cdir, f"{i:06d}.csv")
    todo = [i for i in range(len(chunks)) if not os.path.exists(name(i))]
    resumed = len(chunks) - len(todo)
    t0 = time.perf_counter()
    busy = 0.0
    own = executor is None
    if own:
        executor, close, nworkers, engine = _executor(scheduler, workers)
    else:
        from .parallel import engine_name
        close, nworkers, engine = (lambda: None), workers, engine_name(executor)
    kw = spec.scene_kwargs()
    done_pts = start_pts = len(pts) - sum(len(chunks[i]) for i in todo)
    bar = None
    if progress is True:
        from .progress import ProgressBar
        bar = ProgressBar("map", len(pts), "points", start=start_pts)
    try:
        pending, queue = {}, list(todo)
        while queue or pending:
            while queue and len(pending) < 2 * nworkers:
                i = queue.pop(0)
                pending[executor.submit(spec.task, kw, chunks[i], spec.backend, spec.tol)] = i
            finished, _ = wait(list(pending), return_when=FIRST_COMPLETED)
            for f in finished:
                i = pending.pop(f)
                rows, secs = f.result()
                _write_rows(name(i), rows, spec.columns)
                busy += secs
                done_pts += len(rows)
                if bar is not None:
                    el = time.perf_counter() - t0
                    bar.update(done_pts, f"{(done_pts - start_pts) / el if el > 0 else 0.0:.0f} solves/s")
                elif callable(progress):
                    progress(done_pts, len(pts))
    finally:
        if own:
            close()
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0
    rows = spec.finalise([r for i in range(len(chunks)) for r in _read_rows(name(i), spec.columns,
                                                                            spec.text_columns)])
    _write_rows(os.path.join(out, "map.csv"), rows, spec.columns)
    nc, figs = spec.outputs(rows, out, units)
    outcomes = {k: sum(r["outcome"] == k for r in rows) for k in OUTCOMES}
    computed = sum(len(chunks[i]) for i in todo)
    summary = {"points": len(rows), "outcomes": outcomes, "chunks": len(chunks), "chunk_size": size,
               "resumed_chunks": resumed, "computed_points": computed, "wall_time_s": wall, "engine": engine,
               "workers": nworkers, "throughput_solves_per_s": computed / wall if wall > 0 and computed else None,
               "scheduling_overhead": (1.0 - busy / (wall * nworkers)) if wall > 0 and computed else None,
               "netcdf": nc, "figures": figs}
    with open(os.path.join(out, "summary.json"), "w") as fh:
        json.dump(summary, fh, indent=1)
    return summary


def _grid(spec, rows, key):
    ig = {g: i for i, g in enumerate(spec.gammas)}
    il = {v: i for i, v in enumerate(spec.lps)}
    ir = {v: i for i, v in enumerate(spec.rds)}
    A = np.full((len(spec.gammas), len(spec.lps), len(spec.rds)), np.nan)
    for r in rows:
        i = (ig[_match(spec.gammas, r["gamma"])], il[_match(spec.lps, r["Lp_damaged"])], ir[_match(spec.rds, r["R_damage"])])
        v = r.get(key)
        A[i] = np.nan if v is None else (OUTCOMES[v] if key == "outcome" else v)
    return A


def _match(axis, v):
    return min(axis, key=lambda a: 0.0 if a == v else abs(a - v) / max(abs(a), 1e-300))


def _write_netcdf(spec, rows, path):
    try:
        import xarray as xr
    except ImportError:
        return None
    data = {k: (("gamma", "Lp_damaged", "R_damage"), _grid(spec, rows, k)) for k in MEASURES + tuple(f"{m}_err" for m in MEASURES)}
    data["outcome"] = (("gamma", "Lp_damaged", "R_damage"), _grid(spec, rows, "outcome").astype(np.int8))
    data["fold"] = (("gamma", "Lp_damaged", "R_damage"), _grid(spec, rows, "fold"))
    ds = xr.Dataset(data, coords={"gamma": np.array(spec.gammas), "Lp_damaged": np.array(spec.lps),
                                  "R_damage": np.array(spec.rds)},
                    attrs={"title": "edema-verify damage map", "backend": spec.backend, "tol": spec.tol,
                           "note": "errors are absolute certified estimates; gamma = inf is Γ̄ = ∞"})
    ds["outcome"].attrs.update(flag_values=np.array([0, 1, 2], dtype=np.int8), flag_meanings="ok no_solution failed")
    tmp = path + ".tmp"
    ds.to_netcdf(tmp, engine="scipy")
    os.replace(tmp, path)
    return os.path.basename(path)


def plot_map(spec, rows, out, units=None):
    """Per R_damage: the maximum compressive stress and the maximum stretch over (Γ̄, Lp̄_d), with
    the thresholds (if given) as contours and the four regions shaded; no-solution points hatched.
    ``units`` (a :class:`~edema_verify.scenefile.Units`): axes, stresses and R_damage in SI."""
    from .plots import plt as _plt, save
    plt = _plt()
    files = []
    g = np.array(spec.gammas, dtype=float)
    finite = np.isfinite(g)
    if finite.sum() < 2 or len(spec.lps) < 2:
        return files
    si = (lambda key, x: x) if units is None else units.value
    G, L = np.meshgrid(si("gamma", g[finite]), si("Lp_damaged", np.array(spec.lps)), indexing="ij")
    xlabel = r"$\bar\Gamma$" if units is None else units.label("gamma", "Γ")
    ylabel = r"$\bar L_p$ damaged" if units is None else units.label("Lp_damaged", "Lp damaged")
    stress = np.fmax(_grid(spec, rows, "max_compressive_stress_r"), _grid(spec, rows, "max_compressive_stress_t"))
    stress = si("max_compressive_stress_r", stress)
    stretch = np.fmax(_grid(spec, rows, "max_stretch_r"), _grid(spec, rows, "max_stretch_t"))
    outcome = _grid(spec, rows, "outcome")
    th = dict(spec.thresholds)
    if units is not None and "stress" in th:
        th["stress"] = si("max_compressive_stress_r", th["stress"])
    for k, rd in enumerate(spec.rds):
        fig, axes = plt.subplots(1, 3 if th else 2, figsize=(15 if th else 10.5, 4.4))
        for ax in np.atleast_1d(axes):
            ax.grid(False)
        rd_text = (f"R_d = {rd:g}" if units is None else
                   f"R_d = {units.value('R_damage', rd):.3g} {units.unit('R_damage')}")
        for ax, Z, title in ((axes[0], stress, "max compressive stress"), (axes[1], stretch, "max stretch")):
            z = Z[finite, :, k]
            m = ax.pcolormesh(G, L, z, shading="nearest", cmap="viridis")
            fig.colorbar(m, ax=ax, label=(units.label("max_compressive_stress_r", title) if units is not None and
                                          "stress" in title else title))
            bad = outcome[finite, :, k]
            for code, hatch, lab in ((1, "xx", "no steady state"), (2, "..", "failed")):
                sel = bad == code
                if np.any(sel):
                    ax.scatter(G[sel], L[sel], marker="x" if code == 1 else ".", color="r" if code == 1 else "k",
                               s=12, label=lab)
            name = "stress" if "stress" in title else "stretch"
            if name in th:
                ax.contour(G, L, z, levels=[th[name]], colors="w", linewidths=1.5)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel(xlabel)
            ax.set_ylabel(ylabel)
            ax.set_title(f"{title}, {rd_text}")
            if np.any(bad > 0):
                ax.legend(fontsize=7, loc="lower right")
        if th:
            ax = axes[2]
            s_over = stress[finite, :, k] > th.get("stress", np.inf)
            e_over = stretch[finite, :, k] > th.get("stretch", np.inf)
            region = np.where(np.isnan(stress[finite, :, k]), np.nan, s_over.astype(int) + 2 * e_over.astype(int))
            from matplotlib.colors import ListedColormap
            from matplotlib.patches import Patch
            cmap = ListedColormap(["#f2f2f2", "#f4a582", "#92c5de", "#b2abd2"])
            ax.pcolormesh(G, L, region, shading="nearest", cmap=cmap, vmin=-0.5, vmax=3.5)
            ax.legend(handles=[Patch(color=c, label=lab) for c, lab in
                               zip(cmap.colors, ("neither", "stress damage", "strain damage", "both"))],
                      fontsize=7, loc="lower right")
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel(xlabel)
            ax.set_title(f"regions: stress > {th.get('stress', '∞')}, stretch > {th.get('stretch', '∞')}")
        fname = f"map_Rd_{rd:g}.png"
        save(fig, os.path.join(out, fname))
        files.append(fname)
    return files
