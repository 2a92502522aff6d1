"""The shared plotting style and the figures more than one verb draws (matplotlib imports here only)."""
from __future__ import annotations

__all__ = ["plt", "save", "convergence_plot", "STYLE"]

#: one look for every figure of the suite
STYLE = {"figure.dpi": 100, "axes.grid": True, "grid.alpha": 0.3, "axes.spines.top": False,
         "axes.spines.right": False, "legend.fontsize": 8, "font.size": 10}


def plt():
    """matplotlib.pyplot on the Agg backend with the suite's style."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as pyplot
    pyplot.rcParams.update(STYLE)
    return pyplot


def save(fig, path, dpi=110):
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt().close(fig)


def convergence_plot(st, path):
    """Error against h (or N for exponential methods) of a convergence study, fitted orders in the legend."""
    p = plt()
    fig, ax = p.subplots(figsize=(6, 4.5))
    expo = st.kind == "exponential"
    for (fld, norm), errs in st.errors.items():
        o = st.orders[(fld, norm)]
        if expo:
            ax.semilogy([1.0 / h for h in st.h], errs, "o-",
                        label=f"{fld} {norm}: {o:.2f} decades/point" if o is not None else f"{fld} {norm}")
        else:
            from .studies import order_text
            exp = st.expected_order(fld, norm)
            ax.loglog(st.h, errs, "o-", label=f"{fld} {norm}: {o:.2f} (expect {order_text(exp)})"
                      if o is not None and exp is not None else f"{fld} {norm}")
    ax.set_xlabel("N (Chebyshev points per piece)" if expo else "h (1 / cells per unit length)")
    ax.set_ylabel("error")
    ax.set_title(f"{st.backend} on {st.case}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    save(fig, path, 100)
