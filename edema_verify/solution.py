"""Solution objects returned by every backend."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from . import physics

__all__ = ["Solution", "LayerSpline", "layer_index"]


def layer_index(scene, R):
    """Layer of each point (an interface point goes to the layer on its left)."""
    return np.clip(np.searchsorted(np.array(scene.edges), np.asarray(R, dtype=float), side="left"),
                   0, scene.n_layers - 1)


class LayerSpline:
    """C² cubic spline of nodal values on each layer (no smoothing across an Lp jump,
    where p″ jumps); returns values and first derivatives."""

    def __init__(self, scene, R, values: dict):
        from scipy.interpolate import CubicSpline, make_interp_spline
        self.scene = scene
        bounds = scene.bounds
        self.pieces = []
        for i in range(scene.n_layers):
            sel = (R >= bounds[i] - 1e-15) & (R <= bounds[i + 1] + 1e-15)
            Ri = R[sel]
            order = np.argsort(Ri)
            Ri = Ri[order]
            if Ri.size >= 4:
                sp = {k: CubicSpline(Ri, np.asarray(v)[sel][order]) for k, v in values.items()}
            else:
                sp = {k: make_interp_spline(Ri, np.asarray(v)[sel][order], k=min(Ri.size - 1, 3))
                      for k, v in values.items()}
            self.pieces.append(sp)

    def __call__(self, R):
        R = np.asarray(R, dtype=float)
        flat = R.ravel()
        idx = layer_index(self.scene, flat)
        keys = list(self.pieces[0])
        out = {}
        for k in keys:
            out[k] = np.empty_like(flat)
            out["d" + k] = np.empty_like(flat)
        for i, sp in enumerate(self.pieces):
            sel = idx == i
            if np.any(sel):
                for k in keys:
                    out[k][sel] = sp[k](flat[sel])
                    out["d" + k][sel] = sp[k](flat[sel], 1)
        return {k: v.reshape(R.shape) for k, v in out.items()}


@dataclass
class Solution:
    """A verified steady solution.

    ``R``, ``u``, ``p`` are the backend's own nodal values; :meth:`eval` is its
    own continuous representation (u, u′, p, p′); :meth:`fields` adds every
    derived quantity through :mod:`edema_verify.physics`.
    """
    scene: object
    backend: str
    R: np.ndarray
    u: np.ndarray
    p: np.ndarray
    interpolant: Callable
    converged: bool = True
    message: str = "converged"
    iterations: int = 0
    residual: float = float("nan")
    resolution: dict = field(default_factory=dict)
    setup_time: float = 0.0
    solve_time: float = 0.0
    error_estimate: Optional[dict] = None
    diagnostics: dict = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.converged

    @property
    def wall_time(self) -> float:
        return self.setup_time + self.solve_time

    def eval(self, R) -> dict:
        """u, du, p, dp at R."""
        return self.interpolant(np.asarray(R, dtype=float))

    def fields(self, R) -> dict:
        R = np.asarray(R, dtype=float)
        e = self.eval(R)
        s = self.scene
        return physics.derived(R, e["u"], e["du"], e["p"], s.lam, s.mu, s.kinematics)

    def periphery(self) -> dict:
        """Fig 4 maxima over the periphery R_damage < R ≤ 1 (whole domain without damage)."""
        lo = self.scene.edges[0] if self.scene.edges else 0.0
        return physics.periphery_maxima(self.fields, lo, 1.0)
