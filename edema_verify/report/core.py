"""The report's skeleton: a :class:`Section` declares what it needs and builds a :class:`Part`.

A section's :meth:`Section.leave_out` returns None when it applies to the report's
scene (or to the paper report, when no scene is given) and otherwise the reason it
is left out; the report lists every section left out with that reason. Sections run
in order and may read what earlier ones left in ``ctx.data`` (the claims read the
figures' data). Files are written into ``ctx.out``, the report's temporary folder
(moved into place only when everything is written).
"""
from __future__ import annotations

import csv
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
    #: seconds of the paper report on 2 cores, (quick, full), for the progress estimate
    cost = (5.0, 20.0)
    #: the regime ("steady" or "dynamic") a custom scene needs for this section (None: either)
    regime: Optional[str] = None
    #: added to the reason when a custom scene has the other regime
    regime_note = ""
    #: the reason, when the section belongs to the paper report only
    paper_only: Optional[str] = None

    def leave_out(self, ctx) -> Optional[str]:
        """Why the section does not apply to the run's scene (None: it applies); the paper
        report takes every section."""
        if ctx.paper:
            return None
        if self.paper_only:
            return self.paper_only
        if self.regime and ctx.scene.regime != self.regime:
            return f"the scene is {ctx.scene.regime}" + (f" ({self.regime_note})" if self.regime_note else "")
        return self.why_not(ctx.scene)

    def why_not(self, scene) -> Optional[str]:
        """A further reason to leave a custom scene out (None: none)."""
        return None

    def build(self, ctx) -> Part:
        raise NotImplementedError


PACE_PRIOR = 60.0   # s: how much observed time it takes to outweigh the declared costs


def time_left(remaining_cost, done_cost, elapsed):
    """Seconds left: the declared cost of what remains, times the observed pace
    (elapsed ÷ declared cost of what is done) shrunk towards 1 while little has run,
    so one cheap early section cannot swing the estimate by 10×."""
    pace = (elapsed + PACE_PRIOR) / (done_cost + PACE_PRIOR)
    return remaining_cost * pace


class Context:
    """Shared state of one report run."""

    def __init__(self, out, quick, spec, backends, executor):
        self.out, self.quick, self.spec, self.executor = out, quick, spec, executor
        self.backends = backends
        self.data = {}
        self.repeats = 1 if quick else 3
        self.t0 = time.perf_counter()

    @property
    def paper(self) -> bool:
        return self.spec is None

    @property
    def scene(self):
        return None if self.spec is None else self.spec.scene

    def path(self, name):
        return os.path.join(self.out, name)

    def log(self, msg):
        print(f"[report {time.perf_counter() - self.t0:7.1f} s] {msg}", file=sys.stderr, flush=True)

    def csv(self, name, rows, fields=None):
        """Write rows (dicts) as ``name``; returns the file name."""
        from ..jsonio import jsonable
        rows = [jsonable(r) for r in rows]
        fields = fields or list(dict.fromkeys(k for r in rows for k in r))
        with open(self.path(name), "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=fields, extrasaction="ignore")
            w.writeheader()
            for r in rows:
                w.writerow({k: (v if not isinstance(v, (dict, list)) else str(v)) for k, v in r.items()})
        return name

    def map(self, fn, *iterables):
        return list(self.executor.map(fn, *iterables))
