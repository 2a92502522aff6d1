"""Studies on the 3-D backend: cost per unknown (for the ``bench`` verb) and the two-lesion finding.

* :func:`fem3d_scaling` — one small-strain solve per requested size (unknowns, approximately: the
  mesh is the coarse gmsh ball with a central lesion, refined to the closest count), each in a
  fresh process so that its peak resident memory is its own; rows with ``unknowns``, ``time_s``
  (mesh + assembly + verified solves), ``setup_s``, ``solve_s``, ``peak_rss_MB``, the per-unknown
  figures, the linear solvers and their iterations, and the backward errors.
* :func:`two_lesions` — the healthy-tissue maxima (principal compressive stress and stretch,
  radial/hoop ones) and where they sit, for one lesion against two, with a two-level estimate of
  their discretisation error; PNG slices through the lesion centres and ParaView files on request.
"""
from __future__ import annotations

import math
import time

import numpy as np

__all__ = ["fem3d_scaling", "scaling_config", "two_lesions"]


def _scene(kinematics="small"):
    from .lesions import LesionScene
    return LesionScene.off_centre(a=0.3, d=0.0, Lp_lesion=10.0, Lp_tissue=0.1, kinematics=kinematics, gamma=1.0)


def scaling_config(target, degree=1, ns=(2, 3, 4, 5, 6, 8, 10, 12)):
    """(n, level) whose mesh of the scaling scene has about ``target`` unknowns (4 per scalar dof).
    Counts on refined levels follow from the eight-child split: vertices + edges become vertices;
    every edge gives 2 edges, every face 3 and every tetrahedron 1 (its diagonal); faces ×4 plus
    8 per tetrahedron; tetrahedra ×8."""
    from .meshing3d import ball_mesh
    sc = _scene()
    best = None
    for n in ns:
        m = ball_mesh(sc.lesions, n, 0)
        nv, ne, nf, nel = m.nv, m.ne, m.topo.facets.shape[1], m.nel
        for level in range(0, 5):
            nd = nv if degree == 1 else nv + ne
            err = abs(math.log(4 * nd / target))
            if best is None or err < best[0]:
                best = (err, n, level)
            if 4 * nd > 4 * target:
                break
            nv, ne, nf, nel = nv + ne, 2 * ne + 3 * nf + nel, 4 * nf + 8 * nel, 8 * nel
    return best[1], best[2]


def _one(args):
    """Child process: one timed solve, its peak RSS."""
    import resource
    n, level, degree, solver = args
    from .backends.fem3d import Fem3DBackend
    t0 = time.perf_counter()
    s = Fem3DBackend(degree).solve(_scene(), n=n, level=level, solver=solver)
    wall = time.perf_counter() - t0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    lin = s.diagnostics["linear"]
    return {"degree": degree, "n": n, "level": level, "elements": s.resolution["elements"],
            "unknowns": s.resolution["unknowns"], "time_s": wall, "setup_s": s.setup_time, "solve_s": s.solve_time,
            "peak_rss_MB": rss, "solver_p": lin["p"]["solver"], "solver_u": lin["u"]["solver"],
            "iterations_p": lin["p"].get("iterations"), "iterations_u": lin["u"].get("iterations"),
            "backward_error": s.backward_error}


def fem3d_scaling(sizes=(1e4, 1e5, 1e6), degree=1, solver="auto", configs=None) -> list:
    """Time and peak memory per unknown of small-strain solves of about ``sizes`` unknowns (module
    docstring); ``configs`` [(n, level), ...] overrides the choice of meshes. Each solve runs in its
    own spawned process, one after the other."""
    import multiprocessing as mp
    configs = list(configs) if configs is not None else [scaling_config(s, degree) for s in sizes]
    rows = []
    ctx = mp.get_context("spawn")
    for n, level in configs:
        with ctx.Pool(1) as pool:
            r = pool.apply(_one, ((n, level, degree, solver),))
        r["time_per_unknown_us"] = 1e6 * r["time_s"] / r["unknowns"]
        r["rss_per_unknown_kB"] = 1024.0 * r["peak_rss_MB"] / r["unknowns"]
        rows.append(r)
    return rows


def two_lesions(kinematics="finite", degree=2, n=2, levels=(0, 1), a=0.2, d=0.4, Lp_lesion=10.0, Lp_tissue=0.1,
                gamma=1.0, out=None) -> dict:
    """One lesion at (0, 0, d) against two at (0, 0, ±d) (radius a): the healthy-tissue maxima and
    their locations on the finest of ``levels``, each with the change from the previous level as its
    error estimate (the Richardson pair 1.5 |S_ℓ − S_{ℓ−1}|/(2^k − 1) at the gradients' order k);
    with ``out`` a directory for PNG slices (plane x = 0, through both centres) and VTU files."""
    import os
    from .backends.fem3d import Fem3DBackend
    from .lesions import Lesion, LesionScene
    B = Fem3DBackend(degree)
    cases = {"one lesion": (Lesion(centre=(0.0, 0.0, d), radius=a, Lp=Lp_lesion, name="upper"),),
             "two lesions": (Lesion(centre=(0.0, 0.0, d), radius=a, Lp=Lp_lesion, name="upper"),
                             Lesion(centre=(0.0, 0.0, -d), radius=a, Lp=Lp_lesion, name="lower"))}
    result = {}
    for name, les in cases.items():
        sc = LesionScene(name=name, kinematics=kinematics, Lp_tissue=Lp_tissue, lesions=les, gamma=gamma)
        sols, guess = [], None
        for lev in levels:
            t0 = time.perf_counter()
            s = B.solve(sc, n=n, level=lev, guess=guess)
            s.diagnostics["wall_s"] = time.perf_counter() - t0
            sols.append(s)
            guess = s
        fine = sols[-1]
        per, loc = fine.periphery(), fine.periphery_locations()
        est = {}
        if len(sols) > 1:
            prev = sols[-2].periphery()
            est = {k: 1.5 * abs(per[k] - prev[k]) / (2.0 ** degree - 1.0) for k in per}
        row = {"unknowns": fine.resolution["unknowns"], "wall_s": sum(s.diagnostics["wall_s"] for s in sols),
               "maxima": {k: {"value": per[k], "estimate": est.get(k), "at": loc[k].tolist()} for k in per},
               "centre": {k: float(v[0]) for k, v in fine.fields(np.zeros((1, 3))).items()
                          if k in ("p", "J", "principal_stretch", "principal_compressive_stress")},
               "outflow": fine.outflow()}
        if out is not None:
            from .vtkout import slice_png, write_vtu
            tag = name.replace(" ", "_")
            row["png"] = slice_png(fine, os.path.join(out, f"{tag}_{kinematics}.png"), normal=(1, 0, 0),
                                   title=f"{name}, {kinematics} strain ({B.name}, {fine.resolution['unknowns']} "
                                         f"unknowns); plane x = 0")
            row["vtu"] = write_vtu(fine, os.path.join(out, f"{tag}_{kinematics}.vtu"))
        result[name] = row
    return result
