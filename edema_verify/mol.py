"""Time integration shared by the method-of-lines backends (fd and fem dynamics).

Both reduce Appendix A's DAE exactly to an affine ODE ṗ = L p + b with a
constant Jacobian L. It is integrated in deviation variables d = p − p∞
(L p∞ + b = 0), ḋ = L d, by scipy's BDF (variable order and step, error
control): the rounding noise of L d then shrinks with d, where that of L p + b
would stay at eps·‖L‖·|p| and stall BDF's Newton test at tight tolerances.
"""
from __future__ import annotations

import numpy as np

from .newton import ConvergenceError

__all__ = ["integrate_affine", "AffineTrajectory", "check_forcing", "GAUSS3"]

#: 3-point Gauss–Legendre on [0, 1] (cell integrals of manufactured sources)
GAUSS3 = ((1 - np.sqrt(3 / 5)) / 2, 0.5, (1 + np.sqrt(3 / 5)) / 2), (5 / 18, 8 / 18, 5 / 18)


def check_forcing(scene, backend):
    """The exact elimination of u needs no body force and homogeneous outer data."""
    from edema_verify.backends.base import Unsupported
    fo = scene.forcing
    if fo is None:
        return
    if fo.momentum is not None or fo.u_outer != 0.0 or fo.p_outer != 0.0:
        raise Unsupported(f"backend {backend!r}: dynamic scenes accept only a mass forcing (with mass_rate) "
                          "and homogeneous outer data; the exact elimination of u needs no body force")
    if fo.mass is not None and fo.mass_rate is None:
        raise Unsupported(f"backend {backend!r}: a dynamic mass forcing needs its time derivative (mass_rate)")


class _Shifted:
    def __init__(self, sol, shift):
        self._sol, self._shift = sol, shift

    def __call__(self, t):
        v = self._sol(t)
        return v + (self._shift[:, None] if np.ndim(v) == 2 else self._shift)


class AffineTrajectory:
    """``t``, ``y`` (N, nt) and dense ``sol(t)`` in the original variables p, plus counters."""

    def __init__(self, res, p_inf):
        self.t = res.t
        self.p_inf = p_inf
        self.y = res.y + p_inf[:, None]
        self.sol = _Shifted(res.sol, p_inf)
        self.nfev, self.njev, self.nlu = int(res.nfev), int(res.njev), int(res.nlu)
        self.message = res.message


def integrate_affine(L, b, p0, t_end, rtol, atol, p_inf=None, source=None, name="method of lines"):
    """Integrate ṗ = L p + b (+ source(t), a manufactured forcing) from p0 on [0, t_end];
    raises ConvergenceError on failure."""
    from scipy.integrate import solve_ivp
    if p_inf is None:
        p_inf = np.linalg.solve(L, -b)
    rhs = (lambda t, d: L @ d) if source is None else (lambda t, d: L @ d + source(t))
    res = solve_ivp(rhs, (0.0, float(t_end)), np.asarray(p0) - p_inf, method="BDF", jac=L,
                    rtol=rtol, atol=atol, dense_output=True)
    if not res.success:
        raise ConvergenceError(f"{name}: BDF failed: {res.message}")
    return AffineTrajectory(res, p_inf)
