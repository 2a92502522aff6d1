"""Meridian-plane figures of axisymmetric lesion answers (issue 23).

:func:`meridian_maps` draws, for a few scenes side by side (typically the lesion at d = 0, 0.3,
0.6), colour maps over the reference meridian half-disc {(ρ, z): ρ ≥ 0, ρ² + z² ≤ 1} of the pore
pressure p, the largest compressive stress λ_max(pI − σ_e) and the largest stretch
√λ_max(FᵀF) (small strain 1 + λ_max(ε)), one shared colour scale per row, the lesion circle
outlined and each row's maximum over the healthy tissue marked (the certified periphery maximum,
its value in the legend). :func:`maxima_against_d` draws both maxima against the lesion offset
d, and their ratios to the centred lesion, from the rows of
:func:`edema_verify.damage_offcentre.offcentre_rows`, with the class of each maximum's location
as the marker. Units: lengths in H (the ball's radius), p and stresses in λ_s + 2μ_s (the
paper's scaling), stretches dimensionless.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["meridian_maps", "maxima_against_d", "sample_half_disc"]

FIELDS = (("p", "pore pressure p  [λ_s + 2μ_s]", "viridis"),
          ("principal_compressive_stress", "largest compressive stress  [λ_s + 2μ_s]", "magma"),
          ("principal_stretch", "largest stretch  [-]", "cividis"))
MAXIMA = {"principal_compressive_stress": "max_compressive_stress", "principal_stretch": "max_stretch"}
MARKERS = {"outer boundary": "s", "lesion, boundary side": "^", "lesion, centre side": "v", "lesion, flank": "D",
           "lesion (symmetric)": "o"}


def sample_half_disc(solution, m=3):
    """The fields of an AxisymSolution on a sub-lattice of every element (m + 1 points per edge, in
    the element's own reference coordinates, so the picture follows the curved mesh and never
    interpolates across the lesion circle): ((ρ, z) (2, k), a matplotlib Triangulation, the fields)."""
    import matplotlib.tri as mtri
    ij = [(i, j) for j in range(m + 1) for i in range(m + 1 - j)]
    index = {p: n for n, p in enumerate(ij)}
    ref = np.array(ij, dtype=float).T / m                                   # (2, nl)
    sub = []
    for j in range(m):
        for i in range(m - j):
            sub.append((index[(i, j)], index[(i + 1, j)], index[(i, j + 1)]))
            if i + j + 1 < m:
                sub.append((index[(i + 1, j)], index[(i + 1, j + 1)], index[(i, j + 1)]))
    nel, nl = solution.mesh.nel, ref.shape[1]
    elem = np.repeat(np.arange(nel), nl)
    F, X = solution._fields_ref(elem, np.tile(ref, nel))
    tris = (np.arange(nel)[:, None, None] * nl + np.array(sub)[None]).reshape(-1, 3)
    return np.vstack([X[:, 0], X[:, 2]]), mtri.Triangulation(X[:, 0], X[:, 2], tris), F


def meridian_maps(solutions, path, titles=None, suptitle=None, dpi=130):
    """PNG at ``path``: rows p, largest compressive stress, largest stretch; one column per
    AxisymSolution in ``solutions`` (module docstring). Returns the path."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    n = len(solutions)
    fig, axes = plt.subplots(len(FIELDS), n, figsize=(2.3 * n + 1.6, 3 * 3.3), squeeze=False,
                             constrained_layout=True)
    samples = []
    for s in solutions:
        P, tri, F = sample_half_disc(s)
        samples.append((P, tri, F, [(L.centre[2], L.radius) for L in s.scene.lesions]))
    for i, (key, label, cmap) in enumerate(FIELDS):
        vals = np.concatenate([F[key] for _, _, F, _ in samples])
        lo, hi = float(np.min(vals)), float(np.max(vals))
        for j, (s, (P, tri, F, les)) in enumerate(zip(solutions, samples)):
            ax = axes[i, j]
            im = ax.tripcolor(tri, F[key], shading="gouraud", cmap=cmap, vmin=lo, vmax=hi)
            th = np.linspace(0, math.pi, 200)
            ax.plot(np.sin(th), np.cos(th), "k-", lw=0.8)
            for zc, a in les:
                ax.plot(a * np.sin(th), zc + a * np.cos(th), "w-", lw=1.6)
                ax.plot(a * np.sin(th), zc + a * np.cos(th), "k--", lw=0.8)
            if key in MAXIMA:
                m = MAXIMA[key]
                x = s.periphery_locations()[m]
                v = s.periphery()[m]
                ax.plot([np.hypot(x[0], x[1])], [x[2]], marker="*", ms=14, mec="k", mfc="r", ls="none",
                        label=f"max in tissue {v:.4g}\nat (ρ, z) = ({np.hypot(x[0], x[1]):.2f}, {x[2]:.2f})")
                ax.legend(loc="lower left", fontsize=6.5, framealpha=0.85, handletextpad=0.3, borderpad=0.3)
            ax.set_aspect("equal")
            ax.set_xlim(-0.02, 1.02)
            ax.set_ylim(-1.02, 1.02)
            ax.set_xlabel("ρ  [H]")
            if j == 0:
                ax.set_ylabel("z  [H]")
            if i == 0:
                ax.set_title(titles[j] if titles else s.scene.name, fontsize=9)
        fig.colorbar(im, ax=list(axes[i]), shrink=0.9, label=label)
    if suptitle:
        import textwrap
        width = int(fig.get_figwidth() * 11)          # characters of a 10 pt title per inch, about
        fig.suptitle("\n".join(textwrap.fill(line, width) for line in suptitle.split("\n")), fontsize=10)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def maxima_against_d(rows, path, title=None, dpi=130):
    """PNG at ``path``: the largest compressive stress and the largest strain (stretch − 1) over the
    healthy tissue against d (top), and each relative to its centred-lesion value (bottom), one
    line per (Γ̄, Lp̄ lesion); the marker is where the maximum lies (damage_offcentre.classify)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    fig, axes = plt.subplots(2, 2, figsize=(11, 8), constrained_layout=True)
    combos = sorted({(r["gamma"], r["Lp_lesion"]) for r in rows})
    colours = plt.cm.tab10(np.linspace(0, 1, 10))
    for c, (G, L) in enumerate(combos):
        sel = sorted((r for r in rows if r["gamma"] == G and r["Lp_lesion"] == L), key=lambda r: r["d"])
        d = np.array([r["d"] for r in sel])
        series = (("compression", lambda r: r["compression"], lambda r: r["compression_vs_centred"]),
                  ("stretch", lambda r: r["stretch"] - 1.0, lambda r: r["stretch_vs_centred"]))
        for k, (tag, value, ratio) in enumerate(series):
            ls = "-" if L == min(l for _, l in combos) else "--"
            for row_ax, fn in ((axes[0, k], value), (axes[1, k], ratio)):
                y = np.array([np.nan if fn(r) is None else fn(r) for r in sel], dtype=float)
                row_ax.plot(d, y, ls=ls, color=colours[c % 10], lw=1.2, label=f"Γ̄ = {G:g}, Lp̄ = {L:g}")
                for di, yi, r in zip(d, y, sel):
                    row_ax.plot(di, yi, marker=MARKERS.get(r[tag + "_where"], "x"), color=colours[c % 10], ms=6,
                                ls="none", mec="k", mew=0.4)
    axes[0, 0].set_ylabel("largest compressive stress in tissue  [λ_s + 2μ_s]")
    axes[0, 1].set_ylabel("largest strain in tissue (stretch − 1)  [-]")
    axes[1, 0].set_ylabel("S(d) / S(0)")
    axes[1, 1].set_ylabel("(T(d) − 1) / (T(0) − 1)")
    for ax in axes[0]:
        ax.set_yscale("log")
    for ax in axes.ravel():
        ax.set_xlabel("lesion offset d  [H]")
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.axhline(1.0, color="k", lw=0.6)
    handles = [Line2D([], [], marker=m, ls="none", color="grey", mec="k", label=k) for k, m in MARKERS.items()]
    axes[0, 0].legend(fontsize=7, loc="best")
    axes[0, 1].legend(handles=handles, fontsize=7, loc="best", title="where the maximum lies", title_fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
