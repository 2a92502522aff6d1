"""Sweep tasks of the report (top-level functions, so a process pool can pickle them)."""
from __future__ import annotations

import numpy as np

from ..scene import Scene, named_scene
from .figures import R_PLOT

__all__ = ["profile_task", "periphery_task", "dyn_task", "claims_task", "tss_task", "fold_free_periphery",
           "convergence_task", "conv_figure", "fold_task"]


def profile_task(scene: Scene, backend="collocation", tol=1e-9):
    """Fields on the plotting grid, periphery maxima, centre and edge pressure of one steady scene."""
    from ..api import solve
    sol = solve(scene, backend, tol=tol)
    F = sol.fields(R_PLOT)
    return {"gamma": scene.gamma, "kinematics": scene.kinematics,
            "fields": {k: np.asarray(v).tolist() for k, v in F.items()},
            "periphery": sol.periphery(), "estimate": sol.error_estimate["relative"],
            "p0": float(F["p"][0]), "p1": float(F["p"][-1])}


def periphery_task(scene: Scene, backend="fd", tol=1e-6):
    from ..api import solve
    sol = solve(scene, backend, tol=tol)
    est = sol.error_estimate
    return {"gamma": scene.gamma, **sol.periphery(), "estimate": est["relative"]}


def dyn_task(Lp, n):
    """fd and fem (P2, 100 elements) method of lines and the Laplace reference for one
    constant Lp̄ (Γ̄ = ∞)."""
    from ..api import solve
    from ..exact import LaplaceReference
    t_end = min(5.0, 50.0 / Lp)
    sc = named_scene("fig5", Lp=Lp, t_end=t_end)
    sol = solve(sc, "fd", n=n)
    ref = LaplaceReference(Lp)
    t = np.logspace(-5, np.log10(t_end), 60)
    p0, e0 = sol.centre(t)
    tc = np.logspace(-4, np.log10(min(1.0, t_end)), 6)
    fem = solve(sc, "fem", n=100)
    return {"Lp": Lp, "t": t.tolist(), "e0": e0.tolist(), "p0": p0.tolist(), "t_ss": sol.t_ss(),
            "t_ss_fem": fem.t_ss(), "e0_fem": fem.centre(t)[1].tolist(),
            "t_ss_exact": ref.t_ss(), "t_check": tc.tolist(), "e0_exact": ref.e0(tc).tolist(),
            "e0_check": sol.centre(tc)[1].tolist(), "steps": sol.steps,
            "early_exact": (ref.e0(np.array([1e-7, 1e-6, 1e-5])) / (Lp * np.array([1e-7, 1e-6, 1e-5]))).tolist()}


def claims_task(kind, value):
    """Small sweeps behind the claims table."""
    from ..api import solve
    if kind == "lp":   # constant Lp, Γ = ∞, finite strain
        sol = solve(named_scene("fig3", Lp=value, gamma="inf"), "fd", tol=1e-6)
        pts = np.linspace(0, 1, 401)
        p = sol.eval(pts)["p"]
        return {"Lp": value, "max_p": float(p.max()), "p0": float(p[0]), "min_p": float(p.min())}
    if kind == "gamma":
        sol = solve(named_scene("fig3", gamma=value), "fd", tol=1e-7)
        return {"gamma": value, "p1": float(sol.eval(np.array([1.0]))["p"][0])}
    if kind == "stiff":
        Lp, G, Y = value
        sol = solve(named_scene("fig3", Lp_damaged=Lp, gamma=G, Y=Y), "fd", tol=1e-6)
        p = sol.p
        return {"Lp": Lp, "gamma": G, "Y": Y, "max_p_minus_Y": float(p.max() - Y), "min_p": float(p.min())}
    raise ValueError(kind)


def tss_task(scene: Scene, n=800):
    """t_ss (dimensionless) of a dynamic scene by the fd method of lines."""
    from ..api import solve
    return solve(scene, "fd", n=n).t_ss()


def fold_free_periphery(scene: Scene, tol=1e-6):
    """Periphery maxima of a steady scene (fd, certified), or None when it has no solution."""
    from ..api import solve
    from ..errors import ConvergenceError
    try:
        return solve(scene, "fd", tol=tol).periphery()
    except ConvergenceError:
        return None


def convergence_task(backends, case, out):
    """The convergence studies of ``backends`` on one manufactured case (by name), each with its
    figure written into the folder ``out`` as :func:`conv_figure`: one task per case, so a worker
    builds each case's sympy forcing once, and the figures are drawn in parallel too."""
    import os
    import warnings
    from ..plots import convergence_plot
    from ..studies import convergence_study
    warnings.simplefilter("ignore")
    studies = []
    for b in backends:
        st = convergence_study(b, case)
        convergence_plot(st, os.path.join(out, conv_figure(b, case)))
        studies.append(st)
    return studies


def conv_figure(backend, tag):
    """The file name of a convergence figure."""
    return f"conv_{backend.replace(':', '_')}_{tag}.png"


def fold_task(scene: Scene, N):
    """The finite-strain branch of a scene in Ȳ, continued to its fold (spectral, N points per piece)."""
    from ..fold import locate_fold
    return locate_fold(scene, N=N, ds0=0.01)
