"""Deliberately broken variants of the outsider backend (tests/outsider): the conformance kit
must catch each with a named check (tests/test_conformance.py)."""
import numpy as np
import scipy.sparse.linalg as spla

from outsider_backend import OutsiderBackend


class RobinSignFlipped(OutsiderBackend):
    """The Robin term's sign flipped: fluid flows in at the drained boundary."""
    name = "broken-robin"

    def robin_sign(self):
        return -1.0


class FirstOrderCentre(OutsiderBackend):
    """A first-order treatment of R = 0: the trapezoid rule for ∫ s² e ds in the first cell, so
    u = r⁻² ∫ s² e ds is O(h) wrong next to the centre."""
    name = "broken-centre"

    def cell_weights(self, a, b):
        Wa, Wb = super().cell_weights(a, b)
        Wa[0], Wb[0] = 0.5 * (b[0] - a[0]) * a[0] ** 2, 0.5 * (b[0] - a[0]) * b[0] ** 2
        return Wa, Wb


class SmearedInterface(OutsiderBackend):
    """No node at the Lp̄ interface: nodes at the cell centres of a uniform grid (plus the ends), so
    an interface at a multiple of 1/n falls inside a cell and the jump is smeared over it."""
    name = "broken-interface"

    def grid(self, scene, n):
        return np.concatenate([[0.0], (np.arange(n) + 0.5) / n, [1.0]])


class ClaimsConvergence(OutsiderBackend):
    """An answer claimed converged when it is not: 5 conjugate-gradient iterations, the solver's
    'not converged' flag ignored."""
    name = "broken-convergence"

    def pressure(self, scene, R):
        import scipy.sparse as sp
        captured = {}
        real = spla.spsolve

        def cg5(A, b):
            x, _info = spla.cg(sp.csr_matrix(A), b, maxiter=5)
            return x
        spla.spsolve = cg5
        try:
            return super().pressure(scene, R)
        finally:
            spla.spsolve = real


class IgnoresForcing(OutsiderBackend):
    """Solves every scene as if it carried no manufactured forcing (and says nothing)."""
    name = "broken-forcing"

    def _solve(self, scene, n, level=0, guess=None):
        sol = super()._solve(scene.replace(forcing=None), n, level, guess)
        sol.scene = scene
        return sol


class DeclinesForcing(IgnoresForcing):
    """The same solver, declaring that it does not apply forcing: graded on unforced truths."""
    name = "declines-forcing"
    forcing = False
