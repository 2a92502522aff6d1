"""Layer-fitted grids shared by the fd and fem backends.

Every interface R_d is a node. Inside a layer of width w with k = √Lp large,
p has boundary layers of width δ = 1/k at the layer ends; there points are
clustered by a sinh map (one end) or a tanh map (both ends) whose end
spacing is ``min(1, 4δ/w)`` times the uniform one. Grids at level ℓ use 2^ℓ times the base cells per layer with the
same map, so successive levels are nested (Richardson estimates use that).

``origin = γ > 1`` also grades the core layer towards R = 0 by the power map
s ↦ s^γ (first cell h^γ of the core's width). The spherical operators carry R²
weights that vanish at the centre, so a uniform grid resolves the centre worst:
fd's centre strains there carry an h² log h term (its truncation error ∝ R h³ per
cell integrates to a logarithm through the 1/R² of the operator), which stops
Richardson extrapolation at R = 0, and fem's element derivative at R = 0 loses an
order. γ = 1.5 makes the centre cells' error summable (no log) and restores the
full order of the fem derivative there (measured: P2's u′(0) O(h³), P1's O(h²)
with γ = 2).
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["layer_grid", "base_cells"]


def _beta(rho: float, both: bool) -> float:
    """Stretching β with end-derivative ratio rho of the sinh map (β = 0: uniform)."""
    if rho >= 1.0:
        return 0.0
    g = lambda b: b / math.sinh(b)          # end-spacing ratio of both maps below
    lo, hi = 1e-9, 200.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if g(mid) > rho else (lo, mid)
    return 0.5 * (lo + hi)


def _map(s, beta, left: bool, right: bool):
    if beta == 0.0 or not (left or right):
        return s
    if left and right:      # tanh: clustered at both ends (x′ at the ends = β/sinh β)
        return 0.5 + np.tanh(beta * (s - 0.5)) / (2.0 * math.tanh(beta / 2.0))
    if right:
        return 1.0 - np.sinh(beta * (1.0 - s)) / math.sinh(beta)
    return np.sinh(beta * s) / math.sinh(beta)


def base_cells(scene, n: int, minimum: int = 2) -> list:
    """Cells per layer for a total of about n cells (at least ``minimum`` each)."""
    return [max(minimum, int(round(n * (c - a)))) for a, c, _ in scene.layers]


def layer_grid(scene, n: int, level: int = 0, graded: bool = True, minimum: int = 2,
               origin: float = 1.0) -> np.ndarray:
    """Sorted nodes on [0, 1] with every interface a node (see module docstring)."""
    pts = [np.zeros(1)]
    for (a, c, Lp), m in zip(scene.layers, base_cells(scene, n, minimum)):
        cells = m * 2 ** level
        s = np.linspace(0.0, 1.0, cells + 1)
        if a == 0.0 and origin != 1.0:
            s = s ** origin
        w = c - a
        k = math.sqrt(Lp)
        beta = 0.0
        left, right = a > 0.0, True
        if graded and k * w > 8.0:
            beta = _beta(min(1.0, 4.0 / (k * w)), left and right)
        x = a + w * _map(s, beta, left, right)
        x[0], x[-1] = a, c
        pts.append(x[1:])
    return np.concatenate(pts)
