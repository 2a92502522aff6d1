"""The offset map: one spherical lesion moved along the z axis, swept over Γ̄ × Lp̄ of the
lesion × its offset d, on the damage map's engines (:func:`edema_verify.damagemap.run_map`:
process pool or dask, chunks written atomically, resume with the same arguments).

Per point (:func:`edema_verify.damage_offcentre.offcentre_row`, the axisymmetric backend's
``--tol``; d = 0 from the radial spectral twin): the largest compressive stress and the largest
stretch over the healthy tissue, each with its certified absolute error, the meridian point
(ρ, z) where it is reached and the class of that point (``*_where``: outer boundary, the
lesion's boundary side, centre side or flank); the outflow; and, against the centred lesion
of the same Γ̄ and Lp̄, S(d)/S(0), (T(d) − 1)/(T(0) − 1) and which of the two grew more
(``dominant``). A failed solve is a row with ``outcome = failed`` and its message. With a fixed
resolution ``n`` (the 3-D backends, whose ``--tol`` does not reach these tolerances) every point,
d = 0 included, is that backend's verified solve at n: the error columns are empty (not certified).

``DIR/map.csv`` holds those columns, ``DIR/map.nc`` (xarray: dims gamma × Lp_lesion × d) the
numbers, ``DIR/offsets.png`` the maxima against d.
"""
from __future__ import annotations

import math
import os
import time

import numpy as np

from .errors import ConvergenceError, ValidationError

__all__ = ["OffsetSpec", "offset_chunk", "OFFSET_COLUMNS"]

INPUTS = ("gamma", "Lp_lesion", "d")
MAXIMA = ("max_compressive_stress", "max_stretch")
_TAG = {"max_compressive_stress": "compression", "max_stretch": "stretch"}
OFFSET_COLUMNS = (list(INPUTS)
                  + [c for m in MAXIMA for c in (m, f"{m}_err", f"{m}_rho", f"{m}_z", f"{m}_where")]
                  + ["compression_vs_centred", "stretch_vs_centred", "dominant", "elements", "wall_time_s",
                     "outcome", "backend", "message"])
TEXT = ("max_compressive_stress_where", "max_stretch_where", "dominant", "outcome", "backend", "message")
VERSION = 1


class OffsetSpec:
    """The offset map's arguments: the base scene's tissue (Lp̄, Ȳ, λ̄, μ̄, kinematics), the lesion
    radius ``a``, the axes Γ̄, Lp̄ lesion and d (each d ≥ 0 with d + a < 1), the backend and tol."""

    def __init__(self, base_scene, gammas, lps, ds, a, backend="axisym", tol=1e-2, n=None):
        from .lesions import LesionScene
        if n is not None and not (isinstance(n, int) and n >= 1):
            raise ValidationError(f"--n must be an integer >= 1, got {n!r}")
        if not (isinstance(a, (int, float)) and 0.0 < a < 1.0):
            raise ValidationError(f"the lesion radius a must lie in (0, 1), got {a!r}")
        for g in gammas:
            if not (g >= 0):
                raise ValidationError(f"--gamma values must be in [0, inf], got {g}")
        for v in lps:
            if not (0 <= v < math.inf):
                raise ValidationError(f"--Lp-damaged (the lesion's Lp) values must be finite and >= 0, got {v}")
        for d in ds:
            if not (0.0 <= d and d + a < 1.0):
                raise ValidationError(f"--offset values d must satisfy 0 <= d and d + a < 1 (a = {a:g}), got {d:g}")
        if base_scene.regime != "steady":
            raise ValidationError("the offset map is of steady scenes (got a dynamic scene)")
        if not (tol > 0 and math.isfinite(tol)):
            raise ValidationError(f"--tol must be finite and > 0, got {tol}")
        if isinstance(base_scene, LesionScene):
            tissue = base_scene.Lp_tissue
        else:
            tissue = base_scene.Lp[-1]
        self.base, self.a = base_scene, float(a)
        self.gammas, self.lps, self.ds = list(gammas), list(lps), [round(float(d), 12) for d in ds]
        self.backend, self.tol, self.n = backend, float(tol), n
        self._kw = dict(kinematics=base_scene.kinematics, Lp_tissue=tissue, Y=base_scene.Y, lam=base_scene.lam,
                        mu=base_scene.mu, a=self.a)
        LesionScene.off_centre(a=self.a, d=max(ds), Lp_lesion=lps[0], Lp_tissue=tissue, Y=base_scene.Y,
                               lam=base_scene.lam, mu=base_scene.mu, kinematics=base_scene.kinematics)

    columns = OFFSET_COLUMNS
    text_columns = TEXT

    def points(self):
        """(gamma, Lp_lesion, d), d fastest (a chunk moves one lesion outwards)."""
        return [(g, lp, d) for g in self.gammas for lp in self.lps for d in self.ds]

    def manifest(self) -> dict:
        from .jsonio import jsonable
        return jsonable({"version": VERSION, "kind": "offset", "gamma": self.gammas, "Lp_lesion": self.lps,
                         "d": self.ds, "scene": self._kw, "backend": self.backend, "tol": self.tol,
                         **({} if self.n is None else {"n": self.n})})

    def scene_kwargs(self) -> dict:
        return dict(self._kw, n=self.n)

    @property
    def task(self):
        return offset_chunk

    def finalise(self, rows):
        """Adds, against the centred lesion of the same Γ̄ and Lp̄ (when the map holds d = 0),
        S(d)/S(0), (T(d) − 1)/(T(0) − 1) and ``dominant``."""
        from .damage_offcentre import dominance
        ok = [r for r in rows if r["outcome"] == "ok"]
        study = dominance([_as_study_row(r) for r in ok])
        for r, s in zip(ok, study):
            for k in ("compression_vs_centred", "stretch_vs_centred", "dominant"):
                r[k] = s[k]
        return rows

    def outputs(self, rows, out, units=None):
        from .damage_offcentre import dominance
        from .report_axisym import maxima_against_d
        ok = [_as_study_row(r) for r in rows if r["outcome"] == "ok"]
        figs = []
        if ok:
            how = f"tol {self.tol:g}" if self.n is None else f"n = {self.n}, not certified"
            maxima_against_d(dominance(ok), os.path.join(out, "offsets.png"),
                             title=f"one lesion (a = {self.a:g}) moved along z: maxima over the healthy tissue "
                                   f"({self.backend}, {how})")
            figs.append("offsets.png")
        return _write_netcdf(self, rows, os.path.join(out, "map.nc")), figs


def _as_study_row(r):
    """A map row in :func:`~edema_verify.damage_offcentre.offcentre_rows`' form (for its figure and ratios)."""
    out = {"gamma": r["gamma"], "Lp_lesion": r["Lp_lesion"], "d": r["d"], "kinematics": ""}
    for m, tag in _TAG.items():
        out[tag] = r[m]
        out[tag + "_where"] = r[m + "_where"]
        out[tag + "_rho"], out[tag + "_z"] = r[m + "_rho"], r[m + "_z"]
    return out


def offset_chunk(kw, points, backend, tol):
    """Rows of one chunk of offset points (top-level, so a process pool or dask can pickle it)."""
    import warnings
    from .api import get_backend
    from .damage_offcentre import offcentre_row
    warnings.simplefilter("ignore")
    t0 = time.perf_counter()
    kw = dict(kw)
    kin, be, n = kw.pop("kinematics"), get_backend(backend), kw.pop("n", None)
    rows = []
    for g, lp, d in points:
        row = {"gamma": g, "Lp_lesion": lp, "d": d}
        try:
            r = offcentre_row(d, g, lp, tol, kin, be, n=n, **kw)
        except ConvergenceError as exc:
            row.update({m: None for m in OFFSET_COLUMNS if m not in row})
            row.update(outcome="failed", backend="", message=" ".join(str(exc).split())[:400])
            rows.append(row)
            continue
        for m, tag in _TAG.items():
            est = r[tag + "_estimate"]
            row[m], row[m + "_err"] = r[tag], None if est is None else est * abs(r[tag])
            row[m + "_rho"], row[m + "_z"], row[m + "_where"] = r[tag + "_rho"], r[tag + "_z"], r[tag + "_where"]
        row.update(elements=r["elements"], wall_time_s=r["wall_time"], outcome="ok", backend=r["method"],
                   message="", compression_vs_centred=None, stretch_vs_centred=None, dominant=None)
        rows.append(row)
    return rows, time.perf_counter() - t0


def _write_netcdf(spec, rows, path):
    try:
        import xarray as xr
    except ImportError:
        return None
    shape = (len(spec.gammas), len(spec.lps), len(spec.ds))
    index = {(g, lp, d): (i, j, k) for i, g in enumerate(spec.gammas) for j, lp in enumerate(spec.lps)
             for k, d in enumerate(spec.ds)}
    nearest = lambda axis, v: min(axis, key=lambda a: abs(a - v))
    names = [c for c in OFFSET_COLUMNS if c not in INPUTS and c not in TEXT]
    data = {c: np.full(shape, np.nan) for c in names}
    outcome = np.full(shape, 2, dtype=np.int8)
    for r in rows:
        key = (nearest(spec.gammas, r["gamma"]), nearest(spec.lps, r["Lp_lesion"]), nearest(spec.ds, r["d"]))
        ijk = index[key]
        for c in names:
            if r.get(c) is not None:
                data[c][ijk] = r[c]
        outcome[ijk] = 0 if r["outcome"] == "ok" else 2
    dims = ("gamma", "Lp_lesion", "d")
    ds = xr.Dataset({**{c: (dims, v) for c, v in data.items()}, "outcome": (dims, outcome)},
                    coords={"gamma": np.array(spec.gammas), "Lp_lesion": np.array(spec.lps), "d": np.array(spec.ds)},
                    attrs={"title": "edema-verify offset map", "backend": spec.backend, "tol": spec.tol,
                           "lesion_radius": spec.a, **({} if spec.n is None else {"n": spec.n}),
                           "note": "errors are absolute certified estimates" if spec.n is None else
                                   f"fixed resolution n = {spec.n}: verified solves, not certified (no errors)"})
    ds["outcome"].attrs.update(flag_values=np.array([0, 2], dtype=np.int8), flag_meanings="ok failed")
    tmp = path + ".tmp"
    ds.to_netcdf(tmp, engine="scipy")
    os.replace(tmp, path)
    return os.path.basename(path)
