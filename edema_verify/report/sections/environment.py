"""The machine, the software versions and the run's own timing."""
from __future__ import annotations

import datetime
import os
import platform

from ..core import Part, Section


def environment() -> dict:
    import importlib.metadata as md
    vers = {}
    for pkg in ("numpy", "scipy", "scikit-fem", "sympy", "matplotlib", "mpmath", "dask", "distributed", "xarray"):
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


class Environment(Section):
    name = "environment"
    title = "Environment"
    needs = "nothing"
    cost = (0.1, 0.1)

    def build(self, ctx):
        env = environment()
        ctx.data["environment"] = env
        md = (f"Python {env['python']} on {env['cpu']} ({env['cores']} cores), {env['platform']}, {env['date']}.\n\n"
              + ", ".join(f"{k} {v}" for k, v in env["packages"].items()))
        return Part(md, data=env)
