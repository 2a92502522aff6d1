"""The report's skeleton: a :class:`Section` declares what it needs and builds a :class:`Part`.

A section's :meth:`Section.leave_out` returns None when it applies to the report's
scene (or to the paper report, when no scene is given) and otherwise the reason it
is left out; the report lists every section left out with that reason. Sections run
in order and may read what earlier ones left in ``ctx.data`` (the claims read the
figures' data). Files are written into ``ctx.out``, the report's temporary folder
(moved into place only when everything is written).

Sizes: a section's :attr:`Section.sizes` holds, in one place, what it computes at each
level (``quick``: the tests' smoke run; ``default``: the report a newcomer runs, about
80 s on 2 cores); ``edema-verify bench`` runs the heavy studies at full size, and a
section with a :attr:`Section.bench_study` shows those results instead when the report
is given ``--bench DIR`` (``ctx.bench``).
"""
from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass, field
from typing import Optional

__all__ = ["Section", "Part", "Context"]


@dataclass
class Part:
    """What a section adds: Markdown, figures ``(file, caption)``, tables ``(csv file, title)``, data."""
    markdown: str = ""
    figures: list = field(default_factory=list)
    tables: list = field(default_factory=list)
    data: dict = field(default_factory=dict)


class Section:
    """A report section. Subclasses set ``name``, ``title`` and ``needs`` (one line: what
    the section needs), declare which custom scenes they serve (``regime``, ``paper_only``,
    or :meth:`why_not` for anything else) and implement :meth:`build`."""
    name = "section"
    title = "Section"
    needs = "nothing"
    #: seconds of the paper report on 2 cores, (quick, default), for the progress estimate
    cost = (5.0, 20.0)
    #: what the section computes per level, {"quick": {...}, "default": {...}}: the one place to retune it
    sizes: dict = {"quick": {}, "default": {}}
    #: the ``edema-verify bench`` study the section shows from ``--bench DIR`` (None: it always computes)
    bench_study: Optional[str] = None
    #: seconds of the section when it reads its bench study instead of computing it
    bench_cost = 1.0
    #: the regime ("steady" or "dynamic") a custom scene needs for this section (None: either)
    regime: Optional[str] = None
    #: added to the reason when a custom scene has the other regime
    regime_note = ""
    #: the reason, when the section belongs to the paper report only
    paper_only: Optional[str] = None
    #: the scene geometries the section serves (None: any)
    geometries: Optional[tuple] = ("radial",)

    def leave_out(self, ctx) -> Optional[str]:
        """Why the section does not apply to the run's scene (None: it applies); the paper
        report takes every section."""
        if ctx.paper:
            return None
        if self.paper_only:
            return self.paper_only
        g = getattr(ctx.scene, "geometry", "radial")
        if self.geometries is not None and g not in self.geometries:
            return f"radial scenes only (the scene is {g})"
        if self.regime and ctx.scene.regime != self.regime:
            return f"the scene is {ctx.scene.regime}" + (f" ({self.regime_note})" if self.regime_note else "")
        return self.why_not(ctx.scene)

    def why_not(self, scene) -> Optional[str]:
        """A further reason to leave a custom scene out (None: none)."""
        return None

    def size(self, ctx) -> dict:
        """This section's sizes at the run's level."""
        return self.sizes[ctx.level]

    def from_bench(self, ctx):
        """The bench study this section shows (its JSON, :meth:`~edema_verify.bench.BenchResults.study`), or None."""
        if self.bench_study is None or ctx.bench is None or not ctx.paper:
            return None
        return ctx.bench.study(self.bench_study)

    def expected_cost(self, ctx) -> float:
        """Declared seconds of this section in this run (for the progress estimate)."""
        return self.bench_cost if self.from_bench(ctx) is not None else self.cost[0 if ctx.quick else 1]

    def build(self, ctx) -> Part:
        raise NotImplementedError


PACE_PRIOR = 60.0   # s: how much observed time it takes to outweigh the declared costs


def time_left(remaining_cost, done_cost, elapsed):
    """Seconds left: the declared cost of what remains, times the observed pace
    (elapsed ÷ declared cost of what is done) shrunk towards 1 while little has run,
    so one cheap early section cannot swing the estimate by 10×."""
    from ..progress import time_left as left
    return left(remaining_cost, done_cost, elapsed, PACE_PRIOR)


class Context:
    """Shared state of one report run."""

    def __init__(self, out, quick, spec, backends, executor, bench=None):
        self.out, self.quick, self.spec, self.executor = out, quick, spec, executor
        self.backends = backends
        self.bench = bench          # a BenchResults (``--bench DIR``) or None
        self.data = {}
        self.t0 = time.perf_counter()

    @property
    def level(self) -> str:
        """"quick" or "default": the key of every section's :attr:`Section.sizes`."""
        return "quick" if self.quick else "default"

    @property
    def units(self):
        """The scene's :class:`~edema_verify.scenefile.Units` when it was given in SI, else None."""
        if self.spec is None or self.spec.scales is None:
            return None
        from ..scenefile import Units
        return Units(self.spec.scales)

    @property
    def paper(self) -> bool:
        return self.spec is None

    @property
    def scene(self):
        return None if self.spec is None else self.spec.scene

    def show(self, key, v, fmt=".6g"):
        """A value of the quantity ``key`` as the report shows it: dimensionless, or with its SI unit."""
        u = self.units
        if u is None or u.shown(key) is None:
            return format(v, fmt)
        return f"{format(u.value(key, v), fmt)} {u.unit(key)}"

    def path(self, name):
        return os.path.join(self.out, name)

    def log(self, msg):
        print(f"[report {time.perf_counter() - self.t0:7.1f} s] {msg}", file=sys.stderr, flush=True)

    def csv(self, name, rows, fields=None):
        """Write rows (dicts) as ``name``; returns the file name."""
        from ..output import write_csv
        write_csv(self.path(name), rows, fields)
        return name

    def map(self, fn, *iterables):
        return list(self.executor.map(fn, *iterables))
