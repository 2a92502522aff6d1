"""One entry point, ``solve(scene, backend, n=..., tol=...)``, over a registry of backends.

A backend is named by

* a built-in name (:data:`BUILTIN`),
* a name registered by an installed distribution under the entry-point group
  ``edema_verify.backends`` (``name = "package.module:Class"``), or
* a spec ``package.module:Class`` (any importable Backend subclass, or an instance).

Modules import lazily, so a steady fd solve pays for nothing else. One instance
is cached per name; backends keep no per-call state (backends/base.py).

>>> from edema_verify.api import solve
>>> sol = solve("fig3", "fd", n=200)
>>> round(float(sol.eval([0.0])["p"][0]), 3)
0.219
>>> sol = solve("fig3", "collocation", tol=1e-6)
>>> sol.error_estimate["relative"] <= 1e-6
True
"""
from __future__ import annotations

import importlib
import threading

from .errors import ValidationError
from .scene import Scene, named_scene

__all__ = ["solve", "BUILTIN", "get_backend", "backend_names", "backend_class"]

#: name -> "module:Class"
BUILTIN = {
    "fd": "edema_verify.backends.fd:FDBackend",
    "collocation": "edema_verify.backends.collocation:CollocationBackend",
    "fem": "edema_verify.backends.fem:FEMBackend",
    "fem-p1": "edema_verify.backends.fem:FEMBackend",
    "spectral": "edema_verify.backends.spectral:SpectralBackend",
    "axisym": "edema_verify.backends.axisym:AxisymBackend",
    "axisym-p1": "edema_verify.backends.axisym:AxisymBackend",
    "axisym-p3": "edema_verify.backends.axisym:AxisymBackend",
    "axisym-p4": "edema_verify.backends.axisym:AxisymBackend",
    "fem3d": "edema_verify.backends.fem3d:Fem3DBackend",
    "fem3d-p1": "edema_verify.backends.fem3d:Fem3DBackend",
}
BACKENDS = BUILTIN          # the name the first wave used
#: constructor arguments of registry entries that share a class
CONFIG = {"fem": {"degree": 2}, "fem-p1": {"degree": 1}, "axisym": {"degree": 2}, "axisym-p1": {"degree": 1},
          "axisym-p3": {"degree": 3}, "axisym-p4": {"degree": 4}, "fem3d": {"degree": 2}, "fem3d-p1": {"degree": 1}}
#: geometry of the built-ins that are not radial (known without importing them)
GEOMETRY = {"axisym": "axisymmetric", "axisym-p1": "axisymmetric", "axisym-p3": "axisymmetric",
            "axisym-p4": "axisymmetric", "fem3d": "3d", "fem3d-p1": "3d"}

_cache: dict = {}
_lock = threading.Lock()
GROUP = "edema_verify.backends"


def _entry_points() -> dict:
    from importlib.metadata import entry_points
    try:
        return {ep.name: ep for ep in entry_points(group=GROUP)}
    except Exception:         # pragma: no cover - a broken environment must not break the built-ins
        return {}


def backend_names(geometry=None) -> list:
    """Built-in names, then installed plug-ins (entry points), in that order; with ``geometry``
    ("radial", "axisymmetric", "3d") only those that serve it (a plug-in is loaded to ask)."""
    names = list(BUILTIN) + sorted(n for n in _entry_points() if n not in BUILTIN)
    if geometry is None:
        return names
    from .backends.base import served
    return [n for n in names if (GEOMETRY.get(n, "radial") == geometry if n in BUILTIN
                                 else any(g == geometry for _, _, g in served(get_backend(n).serves)))]


def _load(spec: str):
    mod, _, attr = spec.partition(":")
    if not mod or not attr:
        raise ValidationError(f"backend spec must be 'package.module:Class', got {spec!r}")
    try:
        module = importlib.import_module(mod)
    except ImportError as exc:
        raise ValidationError(f"backend {spec!r}: cannot import {mod!r} ({exc})") from None
    obj = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValidationError(f"backend {spec!r}: {mod!r} has no attribute {attr!r}")
        obj = getattr(obj, part)
    return obj


def _instantiate(obj, spec, config):
    from .backends.base import Backend
    if isinstance(obj, type):
        if not issubclass(obj, Backend):
            raise ValidationError(f"backend {spec!r} is not a subclass of edema_verify.backends.base.Backend")
        obj = obj(**config)
    if not isinstance(obj, Backend):
        raise ValidationError(f"backend {spec!r} is not an edema_verify Backend (got {type(obj).__name__})")
    return obj


def backend_class(name: str):
    """The class behind a backend name or spec (for listing without instantiating twice)."""
    return type(get_backend(name))


def get_backend(name, **config):
    """The (cached) backend instance for a built-in name, an entry-point name or a spec (a
    Backend instance is returned as it is)."""
    from .backends.base import Backend
    if isinstance(name, Backend):
        return name
    if not isinstance(name, str) or not name:
        raise ValidationError(f"backend must be a name or 'package.module:Class', got {name!r}")
    key = (name, tuple(sorted(config.items())))
    with _lock:
        if key in _cache:
            return _cache[key]
    if name in BUILTIN:
        obj = _instantiate(_load(BUILTIN[name]), name, {**CONFIG.get(name, {}), **config})
    elif ":" in name:
        obj = _instantiate(_load(name), name, config)
    else:
        eps = _entry_points()
        if name not in eps:
            raise ValidationError(f"backend must be one of {', '.join(backend_names())} or "
                                  f"'package.module:Class', got {name!r}")
        try:
            loaded = eps[name].load()
        except Exception as exc:
            raise ValidationError(f"backend {name!r}: its entry point failed to load ({exc})") from None
        obj = _instantiate(loaded, name, config)
    with _lock:
        return _cache.setdefault(key, obj)


def solve(scene, backend: str = "fd", *, n=None, tol=None, **options):
    """Solve ``scene`` with ``backend``.

    Parameters
    ----------
    scene : Scene or str
        The problem (a :class:`~edema_verify.scene.Scene`, or a named scene such as ``"fig3"``).
    backend : str
        A backend name or ``package.module:Class`` spec (module docstring).
    n : int, optional
        Fixed resolution (grid cells, elements, mesh intervals or points per piece).
    tol : float, optional
        Target relative accuracy of every reported quantity (the backend adapts; the
        answer's ``error_estimate`` certifies it). Give ``n`` or ``tol``, not both.
    **options
        ``level``/``guess`` (fixed resolution), ``times`` (dynamic ``--tol``), and the
        options the backend declares (``Backend.options``); anything else is refused.

    Returns
    -------
    Solution or DynamicSolution
        A verified answer.

    Raises
    ------
    ValidationError, Unsupported, ConvergenceError
    """
    from .lesions import LesionScene
    if isinstance(scene, str):
        scene = named_scene(scene)
    if not isinstance(scene, (Scene, LesionScene)):
        raise ValidationError(f"scene must be a Scene, a LesionScene or a scene name, got {type(scene).__name__}")
    return get_backend(backend).solve(scene, n=n, tol=tol, **options)
