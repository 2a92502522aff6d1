"""One entry point: ``solve(scene, backend, n=..., tol=...)`` over a registry of backends."""
from __future__ import annotations

import importlib

from .scene import Scene, ValidationError, named_scene

__all__ = ["solve", "BACKENDS", "get_backend", "backend_names"]

#: name -> "module:Class"; modules import lazily so a steady fd solve pays for nothing else.
BACKENDS = {
    "fd": "edema_verify.backends.fd:FDBackend",
    "collocation": "edema_verify.backends.collocation:CollocationBackend",
    "fem": "edema_verify.backends.fem:FEMBackend",
    "fem-p1": "edema_verify.backends.fem:FEMBackend",
    "spectral": "edema_verify.backends.spectral:SpectralBackend",
}
#: constructor arguments of registry entries that share a class
CONFIG = {"fem": {"degree": 2}, "fem-p1": {"degree": 1}}

_cache = {}


def backend_names():
    return list(BACKENDS)


def get_backend(name: str, **config):
    if name not in BACKENDS:
        raise ValidationError(f"backend must be one of {', '.join(BACKENDS)}, got {name!r}")
    key = (name, tuple(sorted(config.items())))
    if key not in _cache:
        mod, cls = BACKENDS[name].split(":")
        _cache[key] = getattr(importlib.import_module(mod), cls)(**{**CONFIG.get(name, {}), **config})
    return _cache[key]


def solve(scene, backend: str = "fd", *, n=None, tol=None, **options):
    """Solve ``scene`` (a Scene or a named scene) with ``backend`` at resolution ``n``
    or to relative accuracy ``tol``. Returns a verified Solution or raises
    ConvergenceError / Unsupported / ValidationError."""
    if isinstance(scene, str):
        scene = named_scene(scene)
    if not isinstance(scene, Scene):
        raise ValidationError(f"scene must be a Scene or a scene name, got {type(scene).__name__}")
    return get_backend(backend).solve(scene, n=n, tol=tol, **options)
