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

__all__ = ["integrate_affine", "AffineTrajectory"]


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


def integrate_affine(L, b, p0, t_end, rtol, atol, p_inf=None, name="method of lines"):
    """Integrate ṗ = L p + b from p0 on [0, t_end]; raises ConvergenceError on failure."""
    from scipy.integrate import solve_ivp
    if p_inf is None:
        p_inf = np.linalg.solve(L, -b)
    res = solve_ivp(lambda t, d: L @ d, (0.0, float(t_end)), np.asarray(p0) - p_inf, method="BDF", jac=L,
                    rtol=rtol, atol=atol, dense_output=True)
    if not res.success:
        raise ConvergenceError(f"{name}: BDF failed: {res.message}")
    return AffineTrajectory(res, p_inf)
