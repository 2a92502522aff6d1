"""The machine and the software versions a run's timings belong to (the report's Environment
section and every bench run record them)."""
from __future__ import annotations

import datetime
import os
import platform

__all__ = ["environment"]

PACKAGES = ("edema-verify", "numpy", "scipy", "scikit-fem", "sympy", "matplotlib", "mpmath", "dask", "distributed",
            "xarray")


def environment() -> dict:
    """{python, packages: {name: version}, cpu, cores, platform, date (ISO, local time)}."""
    import importlib.metadata as md
    vers = {}
    for pkg in PACKAGES:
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
