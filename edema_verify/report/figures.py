"""The report's figures (the shared style is :mod:`edema_verify.plots`)."""
from __future__ import annotations

import numpy as np

from ..plots import plt as _plt, save as _save

R_PLOT = np.linspace(0.0, 1.0, 801)


def _axes_units(units):
    """(R values to plot, x label, y-scale of a quantity, its unit suffix) for SI or dimensionless figures."""
    if units is None:
        return R_PLOT, "$R$", (lambda k: 1.0), (lambda k: "")
    f = lambda k: (units.shown(k) or (1.0, ""))[0]
    u = lambda k: f" [{units.unit(k)}]" if units.unit(k) else ""
    return R_PLOT * f("R"), units.label("R", "R"), f, u


def _gamma_label(g, units, prefix=""):
    if units is None:
        return rf"{prefix}$\bar\Gamma={g:g}$"
    return f"{prefix}Γ = {units.value('gamma', float(g)):.3g} {units.unit('gamma')}"


def fig3(data, path, title, damage=0.2, units=None):
    """The Fig 3 layout: J, strains, p, compressive stresses against R; ``units``: in SI (R in mm, Pa)."""
    plt = _plt()
    R, xlabel, scale, unit = _axes_units(units)
    panels = [("J", "dilation $J$"), ("strain_r", "radial strain $f'-1$"),
              ("strain_t", "circumferential strain $f/R-1$"), ("p", "pore pressure $p$"),
              ("compressive_stress_r", r"$-\mathbf{e}_r\cdot\boldsymbol{\sigma}\cdot\mathbf{e}_r$"),
              ("compressive_stress_t", r"$-\mathbf{e}_\theta\cdot\boldsymbol{\sigma}\cdot\mathbf{e}_\theta$")]
    fig, axes = plt.subplots(2, 3, figsize=(13, 7.5))
    cmap = plt.get_cmap("viridis")
    for ax, (key, label) in zip(axes.ravel(), panels):
        for j, d in enumerate(data):
            ax.plot(R, np.asarray(d["fields"][key]) * scale(key), color=cmap(j / max(1, len(data) - 1)),
                    label=_gamma_label(d["gamma"], units))
        if damage:
            ax.axvspan(0, damage * scale("R"), color="0.85", zorder=0)
        if key.startswith("compressive"):
            lo, hi = ax.get_ylim()
            ax.axhspan(0, max(hi, 0), color="#cfe3f5", zorder=-1)
            ax.axhspan(min(lo, 0), 0, color="#f0dcc4", zorder=-1)
            ax.set_ylim(lo, hi)
        ax.set_xlabel(xlabel)
        ax.set_title(label + unit(key))
        ax.set_xlim(0, R[-1])
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(title)
    _save(fig, path, 110)


def fig4(rows, path, title="Fig 4: periphery maxima against $\\bar\\Gamma$", ylabel="max compressive stress, $0.2<R\\leq 1$",
         units=None):
    """Periphery maxima against Γ̄; ``units``: Γ in m Pa⁻¹ s⁻¹ and stresses in Pa."""
    plt = _plt()
    g = np.array([r["gamma"] for r in rows], dtype=float)
    ps = 1.0 if units is None else units.shown("max_compressive_stress_r")[0]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    x = g if units is None else units.value("gamma", g)
    ax.semilogx(x, [r["max_compressive_stress_r"] * ps for r in rows], "k-", label="max radial compressive stress")
    ax.semilogx(x, [r["max_compressive_stress_t"] * ps for r in rows], "k:", label="max hoop compressive stress")
    ax.set_xlabel(r"$\bar\Gamma$" if units is None else units.label("gamma", "Γ"))
    ax.set_ylabel(ylabel if units is None else ylabel + " [Pa]")
    ax2 = ax.twinx()
    ax2.semilogx(x, [r["max_stretch_r"] for r in rows], "b--", label="max radial stretch")
    ax2.semilogx(x, [r["max_stretch_t"] for r in rows], "b-.", label="max circumferential stretch")
    ax2.set_ylabel("max stretch", color="b")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=8, loc="center left")
    ax.set_title(title)
    _save(fig, path, 110)


def fig7(fin, small, path, damage=0.2, units=None):
    """Stretches and compressive stresses, finite (solid) against small strain (dashed); ``units``: in SI."""
    plt = _plt()
    R, xlabel, scale, unit = _axes_units(units)
    panels = [("stretch_r", "radial stretch"), ("stretch_t", "circumferential stretch"),
              ("compressive_stress_r", "radial compressive stress"),
              ("compressive_stress_t", "circumferential compressive stress")]
    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    cmap = plt.get_cmap("viridis")
    for ax, (key, label) in zip(axes.ravel(), panels):
        for j, (a, b) in enumerate(zip(fin, small)):
            c = cmap(j / max(1, len(fin) - 1))
            ax.plot(R, np.asarray(a["fields"][key]) * scale(key), "-", color=c,
                    label=_gamma_label(a["gamma"], units, "finite, "))
            ax.plot(R, np.asarray(b["fields"][key]) * scale(key), "--", color=c,
                    label=_gamma_label(b["gamma"], units, "small, "))
        if damage:
            ax.axvspan(0, damage * scale("R"), color="0.85", zorder=0)
        ax.set_xlabel(xlabel)
        ax.set_title(label + unit(key))
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Fig 7: finite (solid) against small-strain (dashed) models")
    _save(fig, path, 110)


def fig5(rows, path):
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


def fig6(rows, fits, path):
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


def spectral_plot(rows, path):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for r in rows:
        ax.semilogy(r["N"], r["error"], "o-", label=rf"$\bar\Gamma$ = {r['gamma']:g}")
    ax.set_xlabel("N (Chebyshev points per layer)")
    ax.set_ylabel("worst relative error, every reported quantity")
    ax.set_title("spectral against the exact small-strain fig3 solution")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    _save(fig, path)


# ---- dynamics: comparison, work-precision, time error ---------------------------
DYN_TIMES = np.array([1e-3, 1e-2, 0.1, 1.0])
DYN_SETTINGS = {"fd": [100, 200, 400, 800, 1600, 3200], "fem-p1": [50, 100, 200, 400, 800, 1600],
                "fem": [12, 25, 50, 100, 200, 400]}


def work_precision_plot(rows, path, title, timing="median of repeats, warm-up excluded",
                        ylabel="true relative error, worst over every reported quantity"):
    """Error against run time, one curve per backend and kind; ``timing`` says how the times were taken."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 5.2))
    for name in dict.fromkeys(r["backend"] for r in rows):
        pts = sorted((r["time_s"], r["error"]) for r in rows
                     if r["backend"] == name and r.get("error") and r.get("resolved", True))
        if pts:
            t, e = zip(*pts)
            style = "k--" if name.startswith("peer") else "o-"
            ax.loglog(t, e, style, marker="s" if name.startswith("peer") else "o", label=name)
    ax.set_xlabel(f"run time [s] ({timing})")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    _save(fig, path, 110)


def scaling_plot(rows, path):
    """Seconds per unknown against cells, steady and dynamic; beside it the peak memory per unknown
    when the rows carry it (open markers: upper bounds)."""
    plt = _plt()
    mem = all("memory_bytes" in r for r in rows)
    fig, axes = plt.subplots(1, 2 if mem else 1, figsize=(12.5 if mem else 7, 4.8), squeeze=False)
    ax, axm = axes[0, 0], (axes[0, 1] if mem else None)
    for (name, regime) in dict.fromkeys((r["backend"], r["regime"]) for r in rows):
        sel = sorted((r for r in rows if r["backend"] == name and r["regime"] == regime), key=lambda r: r["cells"])
        style = "o-" if regime == "steady" else "s--"
        line, = ax.loglog([r["cells"] for r in sel], [r["per_unknown_s"] for r in sel], style, label=f"{name} {regime}")
        if mem:
            n, b = [r["cells"] for r in sel], [r["memory_per_unknown_bytes"] for r in sel]
            axm.loglog(n, b, style, color=line.get_color(), mfc="none", label=f"{name} {regime}")
            axm.loglog([x for x, r in zip(n, sel) if not r["memory_bound"]],
                       [y for y, r in zip(b, sel) if not r["memory_bound"]], style[0], color=line.get_color())
    ax.set_xlabel("cells (elements)")
    ax.set_ylabel("run time per unknown [s]")
    ax.set_title("cost per unknown (flat = linear scaling)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    if mem:
        axm.set_xlabel("cells (elements)")
        axm.set_ylabel("peak memory of the solve per unknown [bytes]")
        axm.set_title("memory per unknown (fresh process per size; open: upper bound)")
        axm.grid(True, which="both", alpha=0.3)
        axm.legend(fontsize=8)
    _save(fig, path, 110)


def effectivity_plot(rows, path, title):
    """Effectivity (estimate ÷ true error) of every quantity of every --tol row, per backend."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    names = [b for b in dict.fromkeys(r["backend"] for r in rows if r.get("effectivity"))]
    for i, b in enumerate(names):
        v = [e for r in rows if r["backend"] == b for e in (r.get("effectivity") or {}).values()]
        ax.semilogy(np.full(len(v), i) + np.linspace(-0.25, 0.25, len(v)), v, "o", ms=3, alpha=0.6)
    ax.axhspan(1, 10, color="#d9f0d3", zorder=-1, label="[1, 10]")
    ax.set_xticks(range(len(names)))
    ax.set_xticklabels(names)
    ax.set_ylabel("effectivity = estimate / true error")
    ax.set_title(title)
    ax.legend(fontsize=8)
    _save(fig, path, 110)
