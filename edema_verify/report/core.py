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
    the section needs), and implement :meth:`build`; :meth:`leave_out` says when it does not apply."""
    name = "section"
    title = "Section"
    needs = "nothing"
    #: rough cost, in seconds of a quick run on 2 cores, for the progress estimate
    cost = 5.0

    def leave_out(self, ctx) -> Optional[str]:
        return None

    def build(self, ctx) -> Part:
        raise NotImplementedError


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
