"""Dynamics: Fig 5 (centre strain over time), Fig 6 (t_ss against Lp̄) and their analogues for a dynamic scene."""
from __future__ import annotations

import math

import numpy as np

from ..core import Part, Section
from ..figures import fig5, fig6
from ..tasks import dyn_task, tss_task


def fits_of(rows):
    """Log-log slopes of t_ss against Lp̄ for Lp̄ ≤ 0.1 and Lp̄ ≥ 100."""
    fits = {}
    for key, sel in (("low", lambda x: x <= 0.1), ("high", lambda x: x >= 100)):
        pts = [(r["Lp"], r["t_ss"]) for r in rows if sel(r["Lp"])]
        x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
        slope, icpt = np.polyfit(x, y, 1)
        fits[key] = {"slope": float(slope), "C": float(np.exp(icpt)),
                     "range": [float(np.exp(x.min())), float(np.exp(x.max()))]}
    return fits


class Dynamics(Section):
    name = "dynamics"
    title = "Dynamics (Fig 5, Fig 6, t_ss)"
    needs = "a dynamic scene (the paper report: fig5 at Lp̄ = 0.01, 1, 100 and t_ss over Lp̄)"
    cost = (5.0, 8.0)
    #: points of the t_ss sweep over Lp̄: the paper's 1e-2 … 1e3; a scene's Lp̄ × 1e-2 … 1e2
    sizes = {"quick": {"paper": 6, "scene": 5}, "default": {"paper": 11, "scene": 9}}

    regime = "dynamic"

    def build(self, ctx):
        if ctx.paper:
            dyn5 = ctx.map(dyn_task, [0.01, 1.0, 100.0], [800] * 3)
            lp6 = [float(x) for x in np.logspace(-2, 3, self.size(ctx)["paper"])]
            dyn6 = ctx.map(dyn_task, lp6, [1600] * len(lp6))
            fits = fits_of(dyn6)
            fig5(dyn5, ctx.path("fig5.png"))
            fig6(dyn6, fits, ctx.path("fig6.png"))
            ctx.data["dynamics"] = {"fig5": dyn5, "fig6": dyn6, "fits": fits}
            rows = [{"Lp": r["Lp"], "t_ss_fd": r["t_ss"], "t_ss_fem": r["t_ss_fem"], "t_ss_exact": r["t_ss_exact"]}
                    for r in dyn6]
            md = ("fd (n = 800 for Fig 5, 1600 for Fig 6) and fem P2 (100 elements) method of lines — u eliminated "
                  "exactly, scipy BDF with a sparse bordered mass matrix, consistent initial pressure — against the "
                  "Laplace-space exact solution (Talbot inversion).")
            return Part(md, figures=[("fig5.png", "Fig 5: e(0, t)/Lp̄ against t; right: early times, e = Lp̄ Ȳ t (A.5)"),
                                     ("fig6.png", "Fig 6: t_ss against Lp̄, with fits of the two regimes")],
                        tables=[(ctx.csv("fig6.csv", rows), "t_ss against Lp̄")])
        return self._scene(ctx)

    def _scene(self, ctx):
        from ...api import solve
        from ..figures import _plt, _save
        sc = ctx.scene
        units = ctx.units
        sol = solve(sc, "fd", n=800)
        t = np.logspace(math.log10(sc.t_end) - 5, math.log10(sc.t_end), 80)
        p0, e0 = sol.centre(t)
        tv = (lambda x: x) if units is None else (lambda x: units.value("t", x, span=sc.t_end))
        tl = "t" if units is None else units.label("t", "t", span=sc.t_end)
        plt = _plt()
        fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
        ax[0].semilogx(tv(t), e0, "k-")
        ax[0].set_xlabel(tl)
        ax[0].set_ylabel("e(0, t) = ∇·u at the centre")
        ax[1].semilogx(tv(t), p0 if units is None else units.value("p", p0), "b-")
        ax[1].set_xlabel(tl)
        ax[1].set_ylabel("p(0, t)" if units is None else units.label("p", "p(0, t)"))
        tss = sol.t_ss()
        if tss is not None:
            for a in ax:
                a.axvline(tv(tss), color="0.6", ls=":", label="t_ss")
                a.legend(fontsize=8)
        fig.suptitle(f"{ctx.spec.label}: centre over time (fd, n = 800)")
        _save(fig, ctx.path("dynamics.png"))
        show_t = lambda x: (f"{x:.6g}" if units is None else
                            f"{x:.6g} (= {units.value('t_ss', x, span=x):.4g} {units.unit('t_ss', span=x)})")
        md = [f"t_ss = {show_t(tss)}" if tss is not None else
              "p(0, t) does not reach the 1/e band of its steady value by t_end (no t_ss)."]
        figures = [("dynamics.png", "centre dilation and pressure over time")]
        rows_csv = [{"t": a, "p0": b, "e0": c} for a, b, c in zip(t, p0, e0)]
        tables = [(ctx.csv("dynamics.csv", rows_csv if units is None else
                           [units.columns(r, span=sc.t_end) for r in rows_csv]), "centre over time")]
        if len(sc.Lp) == 1:                               # Fig 6 analogue: t_ss against Lp̄ around the scene's
            lps = [sc.Lp[0] * f for f in np.logspace(-2, 2, self.size(ctx)["scene"])]
            scenes = [sc.replace(Lp=(x,), t_end=min(sc.t_end * 50, max(5.0, 50.0 / x))) for x in lps]
            tss_rows = ctx.map(tss_task, scenes)
            rows = [{"Lp": a, "t_ss": b} for a, b in zip(lps, tss_rows)]
            pts = [(r["Lp"], r["t_ss"]) for r in rows if r["t_ss"] is not None]
            span = max((p[1] for p in pts), default=None)
            if len(pts) >= 2:
                plt = _plt()
                fig, a = plt.subplots(figsize=(6.5, 4.5))
                x, y = (np.array(v) for v in zip(*pts))
                if units is not None:
                    x, y = units.value("Lp", x), units.value("t_ss", y, span=span)
                a.loglog(x, y, "kx-")
                a.set_xlabel("Lp̄" if units is None else units.label("Lp", "Lp"))
                a.set_ylabel("t_ss (dimensionless)" if units is None else units.label("t_ss", "t_ss", span=span))
                a.set_title(f"{ctx.spec.label}: t_ss against Lp (other parameters fixed)")
                _save(fig, ctx.path("tss_lp.png"))
                figures.append(("tss_lp.png", "Fig 6 analogue: t_ss against Lp around the scene's value"))
            fmt = lambda k, v, f: "—" if v is None else (format(v, f) if units is None else
                                                          format(units.value(k, v, span=span), f))
            md += ["", "| " + ("Lp̄ | t_ss |" if units is None else
                               f"{units.label('Lp', 'Lp')} | {units.label('t_ss', 't_ss', span=span)} |"),
                   "|---|---|"]
            md += [f"| {fmt('Lp', r['Lp'], '.4g')} | {fmt('t_ss', r['t_ss'], '.5g')} |" for r in rows]
            tables.append((ctx.csv("tss_lp.csv", rows if units is None else
                                   [units.columns(r, span=span) for r in rows]), "t_ss against Lp̄"))
        return Part("\n".join(md), figures=figures, tables=tables)
