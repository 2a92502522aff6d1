"""``edema-verify report``: paper figures, cross-backend comparison, work-precision
diagrams, convergence tables and a verdict on each claim of the paper.

Everything is written to a temporary folder first and moved into place at the
end, so an interrupted run leaves nothing half-written. Parameter sweeps go
through a ``concurrent.futures.Executor`` (a process pool sized to the machine
by default; any Executor, e.g. dask.distributed's, runs them unchanged);
timings are measured serially in this process (median of repeats, warm-up
excluded) so that sweeps do not disturb them.
"""
from __future__ import annotations

import csv
import datetime
import json
import math
import os
import platform
import statistics
import sys
import time
import warnings

import numpy as np

from .norms import relative_fields
from .scene import named_scene

__all__ = ["build_report"]

GAMMAS_FIG3 = [0.01, 0.1, 1.0, 10.0, 100.0]
BACKEND_TOLS = {"fd": [1e-4, 1e-5, 1e-6, 1e-7, 1e-8], "fem": [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9],
                "fem-p1": [1e-4, 1e-5, 1e-6, 1e-7], "collocation": [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9],
                "spectral": [1e-4, 1e-6, 1e-8, 1e-10, 1e-12]}
#: fixed-resolution families (spectral's --tol lands far below tol: its estimate is conservative)
BACKEND_NS = {"spectral": [6, 8, 10, 12, 16, 20]}
R_PLOT = np.linspace(0.0, 1.0, 801)


_T0 = [time.perf_counter()]


def _log(msg):
    print(f"[report {time.perf_counter() - _T0[0]:6.1f} s] {msg}", file=sys.stderr, flush=True)


def _reference(scene):
    """Reference: spectral at tol 1e-13 (the accuracy anchor), confirmed by two
    independent backends — collocation at tol 1e-10 and fem P2 on 2560/5120
    elements, Richardson-extrapolated (order 3) — and, in small strain, by the
    exact solution. ``agreement`` (the closest independent answer, the exact one
    when it exists) bounds the reference's error; plotted points with an error
    below 100× that are marked as not resolved by it."""
    from .api import solve
    from .exact import ExactSmallStrain
    ref = solve(scene, "spectral", tol=1e-13)
    probe = np.linspace(0, 1, 4001)
    a = ref.eval(probe)
    c, f = solve(scene, "fem", n=2560).eval(probe), solve(scene, "fem", n=5120).eval(probe)
    ext = {k: (8 * f[k] - c[k]) / 7 for k in ("p", "u")}
    col = solve(scene, "collocation", tol=1e-10).eval(probe)
    info = {"reference": f"spectral tol=1e-13 ({ref.resolution['points_per_piece']} points on "
                         f"{ref.resolution['pieces']} pieces, estimate {ref.error_estimate['relative']:.1e})",
            "confirmed_by": "collocation tol=1e-10; fem P2 on 2560/5120 elements, Richardson-extrapolated",
            "agreement_collocation": max(relative_fields(a, col).values()),
            "agreement_fem": max(relative_fields(a, ext).values())}
    info["agreement"] = min(info["agreement_collocation"], info["agreement_fem"])
    if scene.kinematics == "small":
        e = ExactSmallStrain(scene).eval(probe)
        info["exact_error"] = max(relative_fields(a, e).values())
        info["agreement"] = info["exact_error"]
    return ref, info


# ---- sweep tasks (top-level so a process pool can pickle them) -------------
def _fig3_task(gamma, kinematics):
    from .api import solve
    sc = named_scene("fig3", gamma=gamma, kinematics=kinematics)
    sol = solve(sc, "collocation", tol=1e-9)
    F = sol.fields(R_PLOT)
    return {"gamma": gamma, "kinematics": kinematics,
            "fields": {k: np.asarray(v).tolist() for k, v in F.items()},
            "periphery": sol.periphery(), "p0": float(F["p"][0]), "p1": float(F["p"][-1])}


def _dyn_task(Lp, n):
    """fd and fem (P2, 100 elements) method of lines and the Laplace reference for one
    constant Lp̄ (Γ̄ = ∞)."""
    from .api import solve
    from .exact import LaplaceReference
    t_end = min(5.0, 50.0 / Lp)
    sol = solve(named_scene("fig5", Lp=Lp, t_end=t_end), "fd", n=n)
    ref = LaplaceReference(Lp)
    t = np.concatenate([np.logspace(-5, np.log10(t_end), 60)])
    p0, e0 = sol.centre(t)
    tc = np.logspace(-4, np.log10(min(1.0, t_end)), 6)
    fem = solve(named_scene("fig5", Lp=Lp, t_end=t_end), "fem", n=100)
    return {"Lp": Lp, "t": t.tolist(), "e0": e0.tolist(), "p0": p0.tolist(), "t_ss": sol.t_ss(),
            "t_ss_fem": fem.t_ss(), "e0_fem": fem.centre(t)[1].tolist(),
            "t_ss_exact": ref.t_ss(), "t_check": tc.tolist(), "e0_exact": ref.e0(tc).tolist(),
            "e0_check": sol.centre(tc)[1].tolist(), "steps": sol.diagnostics["steps"],
            "early_exact": (ref.e0(np.array([1e-7, 1e-6, 1e-5])) / (Lp * np.array([1e-7, 1e-6, 1e-5]))).tolist()}


def _fig4_task(gamma):
    from .api import solve
    sol = solve(named_scene("fig3", gamma=gamma), "fd", tol=1e-6)
    return {"gamma": gamma, **sol.periphery()}


def _claims_task(kind, value):
    """Small sweeps behind the claims table."""
    from .api import solve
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
        p = sol.eval(np.linspace(0, 1, 2001))["p"]
        return {"Lp": Lp, "gamma": G, "Y": Y, "max_p_minus_Y": float(p.max() - Y), "min_p": float(p.min())}
    raise ValueError(kind)


def _map(executor, fn, *iterables):
    return list(executor.map(fn, *iterables))


# ---- spectral against the exact solution -----------------------------------------
SPECTRAL_N = (4, 8, 12, 16, 20, 24, 32, 48, 64)


def _spectral_exact():
    """Error of spectral at N points per piece against the exact small-strain fig3 solution."""
    from .api import solve
    from .exact import ExactSmallStrain
    probe = np.sort(np.concatenate([np.linspace(0, 1, 4001), 0.2 + np.linspace(-2e-3, 2e-3, 401)]))
    rows = []
    for g in GAMMAS_FIG3[::2] + [math.inf]:
        sc = named_scene("fig3", kinematics="small", gamma=g)
        ex = ExactSmallStrain(sc).eval(probe)
        rows.append({"gamma": g, "N": list(SPECTRAL_N),
                     "error": [max(relative_fields(solve(sc, "spectral", n=N).eval(probe), ex).values()) for N in SPECTRAL_N]})
    return rows


def _spectral_plot(rows, path):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for r in rows:
        ax.semilogy(r["N"], r["error"], "o-", label=rf"$\bar\Gamma$ = {r['gamma']:g}")
    ax.set_xlabel("N (Chebyshev points per layer)")
    ax.set_ylabel("max relative error in p and u")
    ax.set_title("spectral against the exact small-strain fig3 solution")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    _save(fig, path)


# ---- dynamics: comparison, work-precision, time error ---------------------------
DYN_TIMES = np.array([1e-3, 1e-2, 0.1, 1.0])
DYN_SETTINGS = {"fd": [100, 200, 400, 800, 1600, 3200], "fem-p1": [50, 100, 200, 400, 800, 1600],
                "fem": [12, 25, 50, 100, 200, 400]}


def _dynamic_comparison():
    """fd, fem and (Γ̄ = ∞, constant Lp̄) the Laplace reference, at matched fine settings."""
    from .api import solve
    from .exact import LaplaceReference
    rows = []
    sc = named_scene("fig5", Lp=1.0, t_end=1.0)
    ref = LaplaceReference(1.0)
    cen = {"exact": (ref.p0(DYN_TIMES), ref.e0(DYN_TIMES))}
    sols = {"fd": solve(sc, "fd", n=3200, rtol=1e-10), "fem": solve(sc, "fem", n=200, rtol=1e-10)}
    for k, v in sols.items():
        cen[k] = v.centre(DYN_TIMES)
    names_ = list(cen)
    for i, a in enumerate(names_):
        for b in names_[i + 1:]:
            rows.append({"scene": "fig5, Lp̄=1, Γ̄=∞: p(0,t), e(0,t)", "a": a, "b": b,
                         "rel_diff_p": float(np.max(np.abs(cen[a][0] - cen[b][0]) / np.abs(cen[b][0]))),
                         "rel_diff_u": float(np.max(np.abs(cen[a][1] - cen[b][1]) / np.abs(cen[b][1])))})
    sc2 = named_scene("fig5").replace(gamma=2.0, edges=(0.2,), Lp=(10.0, 0.1), t_end=1.0)
    R = np.linspace(0, 1, 401)
    a, b = solve(sc2, "fd", n=3200, rtol=1e-10).eval(R, DYN_TIMES), solve(sc2, "fem", n=200, rtol=1e-10).eval(R, DYN_TIMES)
    d = {k: float(np.max(np.abs(a[k] - b[k]))) / float(np.max(np.abs(b[k]))) for k in ("p", "u")}
    rows.append({"scene": "layered Lp̄ = 10 / 0.1, Γ̄ = 2: p(r,t), u(r,t)", "a": "fd", "b": "fem",
                 "rel_diff_p": d["p"], "rel_diff_u": d["u"]})
    return rows


def _dynamic_work_precision(repeats, quick):
    """Error in p(0,t), e(0,t) against the Laplace reference (fig5, Lp̄ = 1) vs run time;
    rtol 1e-10 so that the spatial error dominates."""
    from .api import get_backend
    from .exact import LaplaceReference
    ref = LaplaceReference(1.0)
    pe, ee = ref.p0(DYN_TIMES), ref.e0(DYN_TIMES)
    sc = named_scene("fig5", Lp=1.0, t_end=1.0)
    rows = []
    for name, ns in DYN_SETTINGS.items():
        be = get_backend(name)
        for n in (ns[::2] if quick else ns):
            sol, wall = _timed(lambda: be.solve(sc, n=n, rtol=1e-10), repeats)
            p, e = sol.centre(DYN_TIMES)
            err = max(float(np.max(np.abs(p - pe) / np.abs(pe))), float(np.max(np.abs(e - ee) / np.abs(ee))))
            rows.append({"backend": name, "n": n, "error": err, "time_s": wall, "setup_s": sol.setup_time,
                         "solve_s": sol.solve_time, "steps": sol.diagnostics["steps"], "resolved": True,
                         "tol": float("nan")})
    return rows


def _time_table(quick):
    from .studies import time_convergence_study
    rtols = (1e-4, 1e-6, 1e-8) if quick else (1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10)
    return {b: time_convergence_study(b, "dynamic-robin-jump", n=40 if b == "fem" else 160, rtols=rtols).rows
            for b in ("fd", "fem")}


# ---- timings ----------------------------------------------------------------
def _timed(fn, repeats):
    fn()   # warm-up
    ts, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return out, statistics.median(ts)


def _work_precision(scene, ref, floor, repeats, quick):
    """Rows per backend setting: --tol families, then fixed-resolution families."""
    from .api import get_backend
    probe = np.linspace(0, 1, 4001)
    r = ref.eval(probe)

    def row(label, tol, sol, wall, estimate):
        err = relative_fields(sol.eval(probe), r)
        return {"backend": label, "tol": tol, "error_p": err["p"], "error_u": err["u"],
                "resolved": max(err.values()) >= 100 * floor, "error": max(err.values()), "estimate": estimate,
                "time_s": wall, "setup_s": sol.setup_time, "solve_s": sol.solve_time, "resolution": sol.resolution}
    rows = []
    for name, tols in BACKEND_TOLS.items():
        be = get_backend(name)
        for tol in (tols[::2] if quick else tols):
            try:
                sol, wall = _timed(lambda: be.solve(scene, tol=tol), repeats)
            except Exception as exc:  # a loud failure is a row, not a crash
                rows.append({"backend": name, "tol": tol, "error": None, "failed": str(exc)})
                continue
            rows.append(row(name, tol, sol, wall, sol.error_estimate["relative"]))
    for name, ns in BACKEND_NS.items():       # fixed resolutions: curves that --tol over-resolves
        be = get_backend(name)
        for n in (ns[::2] if quick else ns):
            sol, wall = _timed(lambda: be.solve(scene, n=n), repeats)
            tail = sol.diagnostics.get("coefficient_tail", {})
            rows.append(row(f"{name} (fixed N)", float("nan"), sol, wall,
                            max(tail.get("u_rel", np.nan), tail.get("p_rel", np.nan))))
    return rows


# ---- figures ----------------------------------------------------------------
def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _fig3(data, path, title):
    plt = _plt()
    panels = [("J", "dilation $J$"), ("strain_r", "radial strain $f'-1$"),
              ("strain_t", "circumferential strain $f/R-1$"), ("p", "pore pressure $p$"),
              ("compressive_stress_r", r"$-\mathbf{e}_r\cdot\boldsymbol{\sigma}\cdot\mathbf{e}_r$"),
              ("compressive_stress_t", r"$-\mathbf{e}_\theta\cdot\boldsymbol{\sigma}\cdot\mathbf{e}_\theta$")]
    fig, axes = plt.subplots(2, 3, figsize=(13, 7.5))
    cmap = plt.get_cmap("viridis")
    for ax, (key, label) in zip(axes.ravel(), panels):
        for j, d in enumerate(data):
            ax.plot(R_PLOT, d["fields"][key], color=cmap(j / max(1, len(data) - 1)),
                    label=rf"$\bar\Gamma={d['gamma']:g}$")
        ax.axvspan(0, 0.2, color="0.85", zorder=0)
        if key.startswith("compressive"):
            lo, hi = ax.get_ylim()
            ax.axhspan(0, max(hi, 0), color="#cfe3f5", zorder=-1)
            ax.axhspan(min(lo, 0), 0, color="#f0dcc4", zorder=-1)
            ax.set_ylim(lo, hi)
        ax.set_xlabel("$R$")
        ax.set_title(label)
        ax.set_xlim(0, 1)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(title)
    _save(fig, path, 110)


def _fig4(rows, path):
    plt = _plt()
    g = [r["gamma"] for r in rows]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.semilogx(g, [r["max_compressive_stress_r"] for r in rows], "k-", label="max radial compressive stress")
    ax.semilogx(g, [r["max_compressive_stress_t"] for r in rows], "k:", label="max hoop compressive stress")
    ax.set_xlabel(r"$\bar\Gamma$")
    ax.set_ylabel("max compressive stress, $0.2<R\\leq 1$")
    ax2 = ax.twinx()
    ax2.semilogx(g, [r["max_stretch_r"] for r in rows], "b--", label="max radial stretch")
    ax2.semilogx(g, [r["max_stretch_t"] for r in rows], "b-.", label="max circumferential stretch")
    ax2.set_ylabel("max stretch", color="b")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=8, loc="center left")
    ax.set_title("Fig 4: periphery maxima against $\\bar\\Gamma$")
    _save(fig, path, 110)


def _fig7(fin, small, path):
    plt = _plt()
    panels = [("stretch_r", "radial stretch"), ("stretch_t", "circumferential stretch"),
              ("compressive_stress_r", "radial compressive stress"),
              ("compressive_stress_t", "circumferential compressive stress")]
    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    cmap = plt.get_cmap("viridis")
    for ax, (key, label) in zip(axes.ravel(), panels):
        for j, (a, b) in enumerate(zip(fin, small)):
            c = cmap(j / max(1, len(fin) - 1))
            ax.plot(R_PLOT, a["fields"][key], "-", color=c, label=rf"finite, $\bar\Gamma={a['gamma']:g}$")
            ax.plot(R_PLOT, b["fields"][key], "--", color=c, label=rf"small, $\bar\Gamma={b['gamma']:g}$")
        ax.axvspan(0, 0.2, color="0.85", zorder=0)
        ax.set_xlabel("$R$")
        ax.set_title(label)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Fig 7: finite (solid) against small-strain (dashed) models")
    _save(fig, path, 110)


def _save(fig, path, dpi=110):
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    _plt().close(fig)


def _fig5(rows, path):
    plt = _plt()
    fig, (ax, axi) = plt.subplots(1, 2, figsize=(12, 4.5))
    styles = {0.01: "-", 1.0: "--", 100.0: "-."}
    for r in rows:
        t, e = np.asarray(r["t"]), np.asarray(r["e0"]) / r["Lp"]
        ax.plot(t, e, "k" + styles.get(r["Lp"], ":"), label=rf"$\bar L_p={r['Lp']:g}$ (fd)")
        ax.plot(t[::4], (np.asarray(r["e0_fem"]) / r["Lp"])[::4], "b+", ms=5)
        ax.plot(r["t_check"], np.asarray(r["e0_exact"]) / r["Lp"], "ro", ms=4)
        axi.loglog(t, e, "k" + styles.get(r["Lp"], ":"))
    tt = np.logspace(-5, 0, 50)
    ax.plot(tt, tt, color="0.6", lw=1, label=r"$\bar Y t$")
    axi.loglog(tt, tt, color="0.6", lw=1)
    ax.plot([], [], "b+", ms=5, label="fem P2 (every 4th output)")
    ax.plot([], [], "ro", ms=4, label="Laplace-space exact")
    ax.set_xlim(0, 1.0)
    ax.set_ylim(0, 0.2)
    ax.set_xlabel(r"$\bar t$")
    ax.set_ylabel(r"$\nabla\cdot\mathbf{u}(0,t)/\bar L_p$")
    ax.legend(fontsize=8)
    axi.set_xlabel(r"$\bar t$")
    axi.set_title(r"early times: $e = \bar L_p \bar Y t$ (A.5)")
    fig.suptitle("Fig 5: strain at the centre over $\\bar L_p$ ($\\bar\\Gamma=\\infty$)")
    _save(fig, path, 110)


def _fig6(rows, fits, path):
    plt = _plt()
    L = np.array([r["Lp"] for r in rows])
    fig, ax = plt.subplots(figsize=(7, 5))
    ax.loglog(L, [r["t_ss"] for r in rows], "kx", ms=8, label="fd method of lines")
    ax.loglog(L, [r["t_ss_fem"] for r in rows], "b+", ms=10, label="fem P2 method of lines")
    ax.loglog(L, [r["t_ss_exact"] for r in rows], "o", mfc="none", color="r", label="Laplace-space exact")
    big = L[L >= 10]
    ax.loglog(big, 1.25 / big, "b--", label=r"paper's fit $1.25/\bar L_p$")
    for key, lab in (("low", "fit $\\bar L_p\\leq 0.1$"), ("high", "fit $\\bar L_p\\geq 100$")):
        f = fits[key]
        x = np.array(f["range"])
        ax.loglog(x, f["C"] * x ** f["slope"], "g:", label=f"{lab}: slope {f['slope']:.2f}")
    ax.set_xlabel(r"$\bar L_p$")
    ax.set_ylabel(r"$t_{ss}$")
    ax.set_title("Fig 6: time to reach within 1/e of the steady centre pressure")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    _save(fig, path, 110)


def _wp_plot(rows, path, title):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 5))
    for name in dict.fromkeys(r["backend"] for r in rows):
        pts = [(r["time_s"], r["error"]) for r in rows
               if r["backend"] == name and r.get("error") and r.get("resolved")]
        if pts:
            t, e = zip(*pts)
            ax.loglog(t, e, "o-", label=name)
    ax.set_xlabel("run time [s] (median of repeats, warm-up excluded)")
    ax.set_ylabel("max relative error in p and u")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    _save(fig, path, 110)


def _conv_plot(st, path):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4.5))
    expo = st.kind == "exponential"
    for (fld, norm), errs in st.errors.items():
        o = st.orders[(fld, norm)]
        if expo:
            ax.semilogy([1.0 / h for h in st.h], errs, "o-",
                        label=f"{fld} {norm}: {o:.2f} decades/point" if o is not None else f"{fld} {norm}")
        else:
            ax.loglog(st.h, errs, "o-", label=f"{fld} {norm}: {o:.2f} (expect {st.expected[norm]:g})"
                      if o is not None else f"{fld} {norm}")
    ax.set_xlabel("N (Chebyshev points per piece)" if expo else "h (base cells / interval per unit length)")
    ax.set_ylabel("error")
    ax.set_title(f"{st.backend} on {st.case}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    _save(fig, path, 100)


# ---- claims -----------------------------------------------------------------
def _claims(fig3_fin, fig3_small, fig4_rows, lp_rows, g_rows, stiff_rows, dyn5, dyn6, fits):
    C = []

    def add(num, words, measured, verdict, evidence):
        C.append({"claim": num, "paper": words, "measured": measured, "verdict": verdict, "evidence": evidence})

    maxp = max(max(r["max_p_minus_Y"] for r in stiff_rows),
               max(max(d["fields"]["p"]) - 1.0 for d in fig3_fin + fig3_small))
    minp = min(min(r["min_p"] for r in stiff_rows), min(min(d["fields"]["p"]) for d in fig3_fin + fig3_small))
    add("1", "Steady p ≤ Ȳ everywhere; p ≥ 0 for Ȳ ≥ 0",
        f"max(p − Ȳ) = {maxp:.2e}, min p = {minp:.2e} over fig3 (Γ̄ = 0.01…100, both kinematics) "
        f"and {len(stiff_rows)} stiff cases (Lp̄ up to 1e6, Γ̄ 0…∞, Ȳ up to 3)",
        "holds" if maxp <= 1e-10 and minp >= -1e-10 else "does not hold", "claims.csv, fig3.png")
    small = [r for r in lp_rows if r["Lp"] <= 1e-2]
    big = [r for r in lp_rows if r["Lp"] >= 1e2]
    ratio = max(r["max_p"] / r["Lp"] for r in small)
    gap = max(1.0 - r["p0"] for r in big)
    add("2", "Lp̄ ≪ 1: p stays O(Lp̄ Ȳ); Lp̄ ≫ 1: p approaches Ȳ",
        f"max p/(Lp̄ Ȳ) = {ratio:.4f} for Lp̄ ≤ 1e-2 (1/6 is the small-Lp̄ limit with p(1)=0); "
        f"1 − p(0)/Ȳ ≤ {gap:.2e} for Lp̄ ≥ 1e2 (constant Lp̄, Γ̄ = ∞)",
        "holds" if ratio < 0.2 and gap < 0.25 else "holds only in part", "claims.csv")
    g_rows = sorted(g_rows, key=lambda r: r["gamma"])
    add("3", "Γ̄ → ∞ reduces (3.7) to p(1) = 0",
        "; ".join(f"Γ̄={r['gamma']:g}: p(1)={r['p1']:.3e}" for r in g_rows),
        "holds" if all(a["p1"] > b["p1"] for a, b in zip(g_rows, g_rows[1:])) and g_rows[-1]["p1"] < 1e-6
        else "does not hold", "claims.csv")
    fin = sorted(fig3_fin, key=lambda d: d["gamma"])
    strain = [max(np.max(np.abs(d["fields"]["strain_r"])), np.max(np.abs(d["fields"]["strain_t"]))) for d in fin]
    comp = [r["max_compressive_stress_r"] for r in sorted(fig4_rows, key=lambda r: r["gamma"])]
    J0 = [d["fields"]["J"][0] for d in fin]
    J1 = [d["fields"]["J"][-1] for d in fin]
    st_min = [min(d["fields"]["strain_t"][1:-1]) for d in fin]
    p0 = [d["p0"] for d in fin]
    mono_s = all(a < b for a, b in zip(strain, strain[1:]))
    mono_c = all(a >= b for a, b in zip(comp, comp[1:]))
    add("4a", "Fig 3: larger Γ̄ gives larger strains",
        "max |strain| over Γ̄ = " + ", ".join(f"{s:.4f}" for s in strain), "holds" if mono_s else "does not hold",
        "fig3.png")
    add("4b", "Fig 3/4: larger Γ̄ gives smaller compressive stress",
        f"periphery max radial compressive stress from {comp[0]:.4f} (Γ̄={fig4_rows[0]['gamma']:g}) to "
        f"{comp[-1]:.4f} (Γ̄={fig4_rows[-1]['gamma']:g}), monotone: {mono_c}",
        "holds" if mono_c else "holds only in part", "fig4.png")
    swell = all(j > 1 for j in J0) and all(j < 1 for j in J1)
    add("4c", "the centre swells (J > 1), the outer region is compressed (J < 1)",
        "J(0) = " + ", ".join(f"{j:.4f}" for j in J0) + "; J(1) = " + ", ".join(f"{j:.4f}" for j in J1),
        "holds" if swell else ("holds only in part" if all(j > 1 for j in J0) else "does not hold"), "fig3.png")
    add("4d", "the whole tissue is stretched circumferentially",
        "min over 0<R<1 of f/R − 1: " + ", ".join(f"{s:.2e}" for s in st_min),
        "holds" if all(s > 0 for s in st_min) else "does not hold", "fig3.png")
    add("4e", "regardless of Γ̄, p approaches Ȳ in the centre",
        "p(0)/Ȳ = " + ", ".join(f"{p:.4f}" for p in p0) + " for Γ̄ = " + ", ".join(f"{d['gamma']:g}" for d in fin),
        "holds" if min(p0) > 0.9 else ("holds only in part" if max(p0) > 0.9 else "does not hold"),
        "fig3.png (the damaged core R < 0.2 with Lp̄ = 10 has √Lp̄·0.2 ≈ 0.63, too small for p to reach Ȳ)")
    early = []
    for r in dyn5:
        t, ratio = np.asarray(r["t"]), np.asarray(r["e0"]) / (r["Lp"] * np.asarray(r["t"]))
        below = t[ratio < 0.9]
        early.append((r["Lp"], r["early_exact"], float(below[0]) if below.size else float("nan")))
    add("5", "Early times: e = Lp̄ Ȳ t (A.5)",
        "; ".join(f"Lp̄={L:g}: exact e(0,t)/(Lp̄Ȳt) = {q[0]:.4f}, {q[1]:.4f}, {q[2]:.4f} at t = 1e-7, 1e-6, 1e-5; "
                  f"below 0.9 from t ≈ {tb:.2g}" for L, q, tb in early),
        "holds" if all(abs(q[0] - 1) < 0.01 for _, q, _ in early) else "does not hold",
        "fig5.png: the linear regime holds as t → 0 but shrinks as Lp̄ grows (to t ≲ 1e-5 at Lp̄ = 100)")
    lo, hi = fits["low"], fits["high"]
    tl = [r["t_ss"] * r["Lp"] for r in dyn6 if r["Lp"] >= 100]
    agree = max(abs(r["t_ss"] - r["t_ss_exact"]) / r["t_ss_exact"] for r in dyn6)
    const_ok = abs(lo["slope"]) < 0.05
    scal_ok = abs(hi["slope"] + 1) < 0.2 and all(abs(x - 1.25) < 0.25 for x in tl)
    add("6", "t_ss is constant for Lp̄ ≪ 1 and t_ss ≈ 1.25/Lp̄ for Lp̄ ≫ 1",
        f"slope of log t_ss over Lp̄ ≤ 0.1: {lo['slope']:.3f} (t_ss ≈ {dyn6[0]['t_ss']:.4f}); over Lp̄ ≥ 100: "
        f"{hi['slope']:.2f}, with t_ss·Lp̄ = " + ", ".join(f"{x:.3g}" for x in tl) +
        f"; fd and the exact reference agree to {agree:.1e}",
        "holds" if const_ok and scal_ok else ("holds only in part" if const_ok else "does not hold"),
        "fig6.png: for Lp̄ ≫ 1 the model gives t_ss falling faster than 1/Lp̄ (the confined sphere barely "
        "dilates, so p equilibrates on a faster scale); the paper's 1.25/Lp̄ fit is not reproduced")
    diffs = []
    for a, b in zip(fig3_fin, fig3_small):
        if a["gamma"] in (0.01, 1.0, 100.0):
            for k in ("stretch_r", "stretch_t", "compressive_stress_r", "compressive_stress_t"):
                x, y = np.asarray(a["fields"][k]), np.asarray(b["fields"][k])
                diffs.append(float(np.max(np.abs(x - y)) / np.max(np.abs(y - (1.0 if "stretch" in k else 0.0)))))
    smax = max(max(np.max(np.abs(d["fields"]["strain_r"])), np.max(np.abs(d["fields"]["strain_t"]))) for d in fig3_fin)
    add("7", "Fig 7: finite and small-strain models agree qualitatively at strains above 5 %",
        f"max strain {smax:.3f}; max relative difference of stretch−1 / compressive stress between the "
        f"models {max(diffs):.2f} (Γ̄ = 0.01, 1, 100)",
        "holds" if max(diffs) < 0.5 else "holds only in part", "fig7.png")
    return C


def _environment():
    import importlib.metadata as md
    vers = {}
    for pkg in ("numpy", "scipy", "scikit-fem", "sympy", "matplotlib", "mpmath"):
        try:
            vers[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            vers[pkg] = "not installed"
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {"python": platform.python_version(), "packages": vers, "cpu": cpu, "cores": os.cpu_count(),
            "platform": platform.platform(), "date": datetime.datetime.now().isoformat(timespec="seconds")}


def build_report(out="edema-report", quick=False, executor=None) -> dict:
    """Build the report into ``out`` (atomically); returns a summary (files, wall time, claims)."""
    from concurrent.futures import ProcessPoolExecutor
    from .output import atomic_directory

    t_start = _T0[0] = time.perf_counter()
    out = os.path.abspath(out)
    own_pool = executor is None
    if own_pool:
        executor = ProcessPoolExecutor(max_workers=os.cpu_count() or 1)
    try:
        with atomic_directory(out, prefix=".report-") as tmp:
            summary = _build(tmp, out, quick, executor, t_start)
        summary["files"] = sorted(os.listdir(out))
        _log(f"wrote {len(summary['files'])} files to {out} in {summary['wall_time_s']:.1f} s")
        return summary
    finally:
        if own_pool:
            executor.shutdown()


def _build(tmp, out, quick, executor, t_start):
    """All sections, written into ``tmp``; returns the summary."""
    from .api import solve
    from .manufactured.cases import names
    from .stress import run_stress, summarise
    from .studies import convergence_study, supported_pairs
    warnings.simplefilter("ignore", UserWarning)
    _log("Fig 3 / Fig 7 profiles (collocation, tol 1e-9)")
    fig3_fin = _map(executor, _fig3_task, GAMMAS_FIG3, ["finite"] * 5)
    fig3_small = _map(executor, _fig3_task, GAMMAS_FIG3, ["small"] * 5)
    _fig3(fig3_fin, os.path.join(tmp, "fig3.png"), "Fig 3: finite strain, $\\bar L_p$ = 10 (R < 0.2), 0.1 (R > 0.2)")
    _fig7([d for d in fig3_fin if d["gamma"] in (0.01, 1.0, 100.0)],
          [d for d in fig3_small if d["gamma"] in (0.01, 1.0, 100.0)], os.path.join(tmp, "fig7.png"))
    _log("Fig 4 sweep over Γ̄ (fd, tol 1e-6)")
    g4 = list(np.logspace(-2, 2, 9 if quick else 41))
    fig4_rows = _map(executor, _fig4_task, g4)
    _fig4(fig4_rows, os.path.join(tmp, "fig4.png"))

    _log("dynamics: Fig 5 and Fig 6 (fd and fem method of lines against the Laplace-space reference)")
    dyn5 = _map(executor, _dyn_task, [0.01, 1.0, 100.0], [800] * 3)
    lp6 = [float(x) for x in np.logspace(-2, 3, 6 if quick else 11)]
    dyn6 = _map(executor, _dyn_task, lp6, [1600] * len(lp6))
    fits = {}
    for key, sel in (("low", lambda x: x <= 0.1), ("high", lambda x: x >= 100)):
        pts = [(r["Lp"], r["t_ss"]) for r in dyn6 if sel(r["Lp"])]
        x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
        slope, icpt = np.polyfit(x, y, 1)
        fits[key] = {"slope": float(slope), "C": float(np.exp(icpt)),
                     "range": [float(np.exp(x.min())), float(np.exp(x.max()))]}
    _fig5(dyn5, os.path.join(tmp, "fig5.png"))
    _fig6(dyn6, fits, os.path.join(tmp, "fig6.png"))

    _log("claims sweeps")
    lp_rows = _map(executor, _claims_task, ["lp"] * 6, [1e-4, 1e-3, 1e-2, 1e2, 1e3, 1e4])
    g_rows = _map(executor, _claims_task, ["gamma"] * 5, [1.0, 1e2, 1e4, 1e6, 1e8])
    stiff = [(Lp, G, Y) for Lp in (1e-6, 1e4, 1e6) for G in (0.0, 1.0, math.inf) for Y in (1.0, 3.0)]
    if quick:
        stiff = stiff[::3]
    stiff_rows = _map(executor, _claims_task, ["stiff"] * len(stiff), stiff)

    _log("cross-backend comparison and work-precision (timed serially)")
    comparison, wp = [], {}
    repeats = 1 if quick else 3
    for label, sc in (("fig3 finite, Γ̄=1", named_scene("fig3")),
                      ("fig3 small strain, Γ̄=1", named_scene("fig3", kinematics="small"))):
        ref, info = _reference(sc)
        rows = _work_precision(sc, ref, info["agreement"], repeats, quick)
        wp[label] = {"reference": info, "rows": rows}
        fname = "wp_finite.png" if "finite" in label else "wp_small.png"
        _wp_plot(rows, os.path.join(tmp, fname), f"error against run time: {label}")
        probe = np.linspace(0, 1, 4001)
        finest = {}
        for name, tols in BACKEND_TOLS.items():
            finest[name] = solve(sc, name, tol=tols[-1]).eval(probe)
        if sc.kinematics == "small":
            from .exact import ExactSmallStrain
            finest["exact"] = ExactSmallStrain(sc).eval(probe)
        names_ = list(finest)
        for i, a in enumerate(names_):
            for b in names_[i + 1:]:
                d = relative_fields(finest[a], finest[b])
                comparison.append({"scene": label, "a": a, "b": b, "rel_diff_p": d["p"], "rel_diff_u": d["u"]})

    spectral_rows = _spectral_exact()
    _spectral_plot(spectral_rows, os.path.join(tmp, "spectral_exact.png"))

    _log("dynamics: cross-backend comparison, work-precision, integrator tolerance (timed serially)")
    comparison += _dynamic_comparison()
    wp_dyn = _dynamic_work_precision(repeats, quick)
    _wp_plot(wp_dyn, os.path.join(tmp, "wp_dynamic.png"),
             "error against run time: fig5 dynamics, p(0,t) and e(0,t) vs Laplace")
    time_rows = _time_table(quick)

    _log(f"stiff/extreme sweep ({'quick' if quick else 'full'} grid, every backend)")
    stress_rows = run_stress(executor, quick=quick)
    stress_summary = summarise(stress_rows)
    from .stress import stress_markdown
    with open(os.path.join(tmp, "stress.md"), "w") as fh:
        fh.write(stress_markdown(stress_rows, stress_summary))

    _log("convergence studies on manufactured solutions")
    studies = []
    keep = set(names()[:3] + ["dynamic-robin-jump"]) if quick else None
    for be, cname in supported_pairs():
        if keep is not None and cname not in keep:
            continue
        st = convergence_study(be, cname)
        studies.append(st)
        _conv_plot(st, os.path.join(tmp, f"conv_{be}_{cname}.png"))

    claims = _claims(fig3_fin, fig3_small, fig4_rows, lp_rows, g_rows, stiff_rows, dyn5, dyn6, fits)
    env = _environment()
    wall = time.perf_counter() - t_start
    data = {"fig3": fig3_fin, "fig3_small": fig3_small, "fig4": fig4_rows, "claims_sweeps":
            {"lp": lp_rows, "gamma": g_rows, "stiff": stiff_rows}, "work_precision": wp,
            "comparison": comparison, "convergence": [r for st in studies for r in st.table_rows()],
            "work_precision_dynamic": wp_dyn, "time_convergence": time_rows, "spectral_exact": spectral_rows,
            "stress": {"rows": stress_rows, "summary": stress_summary},
            "claims": claims, "environment": env, "wall_time_s": wall, "quick": quick}
    from .cli import jsonable
    with open(os.path.join(tmp, "data.json"), "w") as fh:
        json.dump(jsonable(data), fh)
    with open(os.path.join(tmp, "claims.csv"), "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["claim", "paper", "measured", "verdict", "evidence"])
        w.writeheader()
        w.writerows(claims)
    with open(os.path.join(tmp, "comparison.csv"), "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["scene", "a", "b", "rel_diff_p", "rel_diff_u"])
        w.writeheader()
        w.writerows(comparison)
    md = _markdown(claims, comparison, wp, studies, stiff_rows, env, wall, quick,
                   wp_dyn=wp_dyn, time_rows=time_rows, stress_summary=stress_summary,
                   spectral_rows=spectral_rows)
    with open(os.path.join(tmp, "report.md"), "w") as fh:
        fh.write(md)
    with open(os.path.join(tmp, "index.html"), "w") as fh:
        fh.write(_html(md))
    return {"out": out, "wall_time_s": wall, "claims": claims, "stress": stress_summary}


def _fmt(x):
    return "—" if x is None else (f"{x:.3g}" if isinstance(x, float) else str(x))


def _markdown(claims, comparison, wp, studies, stiff_rows, env, wall, quick, wp_dyn=(), time_rows=None,
              stress_summary=None, spectral_rows=()):
    L = ["# edema-verify report", "",
         f"{'Quick' if quick else 'Full'} run, {wall:.1f} s wall time.", "",
         "## 1. Paper figures", "", "![Fig 3](fig3.png)", "", "![Fig 4](fig4.png)", "", "![Fig 7](fig7.png)", "",
         "![Fig 5](fig5.png)", "", "![Fig 6](fig6.png)", "",
         "Dynamics: fd and fem (P2) method of lines — u eliminated exactly, scipy BDF with a sparse bordered "
         "mass matrix (O(n) per step), consistent initial pressure; see `backends/fd_dynamic.py`, `backends/fem_dynamic.py` — against "
         "the Laplace-space exact solution (Talbot inversion).", "",
         "## 2. Cross-backend comparison (each backend at its finest tolerance)", "",
         "| scene | a | b | max rel. diff p | max rel. diff u |", "|---|---|---|---|---|"]
    L += [f"| {c['scene']} | {c['a']} | {c['b']} | {c['rel_diff_p']:.2e} | {c['rel_diff_u']:.2e} |" for c in comparison]
    L += ["", "## 3. Error against run time", ""]
    for label, d in wp.items():
        ref = d["reference"]
        L += [f"### {label}", "", f"Reference: {ref['reference']}, confirmed by {ref['confirmed_by']} to "
              f"{ref['agreement']:.1e}" + (f"; its error against the exact solution {ref['exact_error']:.1e}"
                                            if "exact_error" in ref else "") + ".", "",
              f"![work-precision]({'wp_finite.png' if 'finite' in label else 'wp_small.png'})", "",
              "Rows marked * have an error below 100× the reference's own accuracy and are not plotted.", "",
              "| backend | tol | error | own estimate | time [s] | setup [s] | solve [s] | resolution |",
              "|---|---|---|---|---|---|---|---|"]
        for r in d["rows"]:
            if r.get("error") is None:
                L.append(f"| {r['backend']} | {r['tol']:g} | failed: {r.get('failed', '')} | | | | | |")
            else:
                L.append(f"| {r['backend']} | {r['tol']:g} | {r['error']:.2e}{'' if r['resolved'] else ' *'} | {r['estimate']:.2e} | "
                         f"{r['time_s']:.4f} | {r['setup_s']:.4f} | {r['solve_s']:.4f} | {r['resolution']} |")
        L.append("")
    if spectral_rows:
        L += ["### spectral against the exact solution (fig3, small strain)", "", "![spectral](spectral_exact.png)", "",
              "| Γ̄ | " + " | ".join(f"N={n}" for n in spectral_rows[0]["N"]) + " |",
              "|---|" + "---|" * len(spectral_rows[0]["N"])]
        L += [f"| {r['gamma']:g} | " + " | ".join(f"{e:.1e}" for e in r["error"]) + " |" for r in spectral_rows]
        L.append("")
    L += ["### fig5 dynamics (Lp̄ = 1, Γ̄ = ∞), rtol 1e-10: error in p(0,t), e(0,t) against the Laplace "
          "reference at t = 1e-3 … 1", "", "![work-precision dynamic](wp_dynamic.png)", "",
          "| backend | n | error | time [s] | setup [s] | solve [s] | BDF steps |", "|---|---|---|---|---|---|---|"]
    L += [f"| {r['backend']} | {r['n']} | {r['error']:.2e} | {r['time_s']:.3f} | {r['setup_s']:.3f} | "
          f"{r['solve_s']:.3f} | {r['steps']} |" for r in wp_dyn]
    if time_rows:
        L += ["", "### Integrator tolerance on a fixed grid (manufactured `dynamic-robin-jump`)", "",
              "Time error: against the same grid at rtol 1e-12 (the space error cancels); total: against the "
              "manufactured solution.", "",
              "| backend | rtol | time error | total error | time [s] | BDF steps |", "|---|---|---|---|---|---|"]
        for b, rows in time_rows.items():
            L += [f"| {b} | {r['rtol']:g} | {r['time_error']:.2e} | {r['total_error']:.2e} | {r['wall_s']:.3f} | "
                  f"{r['steps']} |" for r in rows]
    L.append("")
    if stress_summary is not None:
        from .stress import stress_markdown
        L += ["## 4. Stiff and extreme sweep (every backend, tol 1e-6)", "",
              "Outcome per case: verified (the backend's own checks passed, compared with the best independent "
              "answer), failed loudly (a ConvergenceError), or unsupported. A verified answer off by more than "
              "max(10 tol, 3 × its own estimate) is a silent wrong answer. Full table: [stress.md](stress.md).", "",
              stress_markdown([], stress_summary).split("\n\n")[0], ""]
    L += ["### Claims sweep (fd, tol 1e-6)", "",
          "| Lp̄ damaged | Γ̄ | Ȳ | max(p − Ȳ) | min p |", "|---|---|---|---|---|"]
    L += [f"| {r['Lp']:g} | {r['gamma']:g} | {r['Y']:g} | {r['max_p_minus_Y']:.2e} | {r['min_p']:.2e} |"
          for r in stiff_rows]
    L += ["", "## 5. Convergence on manufactured solutions", "",
          "| backend | case | field | norm | expected | observed | points | pairwise rates |",
          "|---|---|---|---|---|---|---|---|"]
    for st in studies:
        for r in st.table_rows():
            L.append(f"| {r['backend']} | {r['case']} | {r['field']} | {r['norm']} | {_fmt(r['expected'])} | "
                     f"{_fmt(r['observed'])} | {r['points_used']} | "
                     f"{', '.join(f'{x:.2f}' for x in r['pairwise'])} |")
    L += ["", "Plots: " + ", ".join(f"[{st.backend}/{st.case}](conv_{st.backend}_{st.case}.png)" for st in studies), "",
          "## 6. Claims of the paper", "", "| # | the paper says | measured | verdict | evidence |",
          "|---|---|---|---|---|"]
    L += [f"| {c['claim']} | {c['paper']} | {c['measured']} | **{c['verdict']}** | {c['evidence']} |" for c in claims]
    L += ["", "## 7. Environment", "", f"Python {env['python']} on {env['cpu']} ({env['cores']} cores), "
          f"{env['platform']}, {env['date']}.", "",
          ", ".join(f"{k} {v}" for k, v in env["packages"].items()), ""]
    return "\n".join(L)


def _html(md):
    """Minimal Markdown → HTML (headings, tables, images, paragraphs) for index.html."""
    import html
    import re
    out, in_table = ["<!doctype html><html><head><meta charset='utf-8'><title>edema-verify report</title>"
                     "<style>body{font-family:sans-serif;max-width:1200px;margin:auto}table{border-collapse:collapse;"
                     "font-size:12px}td,th{border:1px solid #ccc;padding:2px 6px}img{max-width:100%}</style>"
                     "</head><body>"], False

    def inline(t):
        t = html.escape(t)
        t = re.sub(r"!\[([^\]]*)\]\(([^)]+)\)", r"<img alt='\1' src='\2'>", t)
        t = re.sub(r"\[([^\]]*)\]\(([^)]+)\)", r"<a href='\2'>\1</a>", t)
        return re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", t)
    for line in md.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            if all(set(c) <= set("-") for c in cells):
                continue
            if not in_table:
                out.append("<table>")
                in_table = True
                out.append("<tr>" + "".join(f"<th>{inline(c)}</th>" for c in cells) + "</tr>")
            else:
                out.append("<tr>" + "".join(f"<td>{inline(c)}</td>" for c in cells) + "</tr>")
            continue
        if in_table:
            out.append("</table>")
            in_table = False
        m = re.match(r"(#+) (.*)", line)
        if m:
            n = len(m.group(1))
            out.append(f"<h{n}>{inline(m.group(2))}</h{n}>")
        elif line.strip():
            out.append(f"<p>{inline(line)}</p>")
    if in_table:
        out.append("</table>")
    out.append("</body></html>")
    return "\n".join(out)
