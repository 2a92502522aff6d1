"""The machine, the software versions and the run's own timing."""
from __future__ import annotations

from ..core import Part, Section


class Environment(Section):
    name = "environment"
    title = "Environment"
    needs = "nothing"
    cost = (0.1, 0.1)
    geometries = None

    def build(self, ctx):
        from ...machine import environment
        env = environment()
        ctx.data["environment"] = env
        md = (f"Python {env['python']} on {env['cpu']} ({env['cores']} cores), {env['platform']}, {env['date']}.\n\n"
              + ", ".join(f"{k} {v}" for k, v in env["packages"].items()))
        if ctx.bench is not None:
            md += (f"\n\nBench results read from {ctx.bench.path} ({ctx.bench.index['date']}, on "
                   f"{ctx.bench.index['machine']['cpu']}, {ctx.bench.index['machine']['cores']} cores).")
        return Part(md, data=env)
