"""Deliberately broken copies of the axisymmetric backend (backends/axisym.py): the conformance kit
must catch each by a named check (tests/test_kit_axisym.py). Each subclasses AxisymBackend and
perturbs one thing; everything else (meshes, solves, the Richardson ``--tol``) is the real backend's."""
import copy
import dataclasses
import time

import numpy as np

from edema_verify.backends import axisym
from edema_verify.backends.axisym import AxisymBackend, AxisymSolution, MeridianSystem, mesh_for


def _solve_small(backend, scene, n, level, system=MeridianSystem):
    """The small-strain solve of AxisymBackend._solve with another MeridianSystem class."""
    t0 = time.perf_counter()
    mesh = mesh_for(scene, n, level)
    sy = system(scene, mesh, backend.degree, backend.degree == 2)
    xu, xp, info = sy.solve_small()
    return AxisymSolution(scene, backend.name, sy, xu, xp,
                          resolution={"n": n, "level": level, "elements": int(mesh.nel), "degree": backend.degree,
                                      "curved": backend.degree == 2, "unknowns": int(sy.N), "h": 1.0 / (n * 2 ** level)},
                          setup_time=0.0, solve_time=time.perf_counter() - t0,
                          backward_error=max(info["backward_error"].values()), diagnostics={})


class _FlippedRobin(MeridianSystem):
    """The Robin term −Γ∮ p q instead of +Γ∮ p q: fluid is drawn in at the drained boundary."""

    def __init__(self, scene, *a, **k):
        flipped = copy.copy(scene)
        object.__setattr__(flipped, "gamma", -scene.gamma)
        super().__init__(flipped, *a, **k)
        self.robin = 0.0 < scene.gamma < np.inf
        self.scene = scene
        self._sign_scene = flipped

    def residual(self, xu, xp):
        s, self.scene = self.scene, self._sign_scene
        try:
            return super().residual(xu, xp)
        finally:
            self.scene = s


class RobinSignFlipped(AxisymBackend):
    """Small strain with the Robin outflow's sign flipped (−∂p/∂r = −Γ p)."""
    serves = frozenset({("small", "steady", "axisymmetric")})

    def __init__(self):
        super().__init__(2)
        self.name = "broken-axisym-robin"

    def _solve(self, scene, n, level=0, guess=None, **options):
        return _solve_small(self, scene, n, level, _FlippedRobin)


class LesionLpIgnored(AxisymBackend):
    """The lesion's Lp̄ ignored: the tissue's value everywhere (the answer still names the scene)."""
    serves = frozenset({("small", "steady", "axisymmetric")})

    def __init__(self):
        super().__init__(2)
        self.name = "broken-axisym-lesion-lp"

    def _solve(self, scene, n, level=0, guess=None, **options):
        plain = dataclasses.replace(scene, lesions=tuple(dataclasses.replace(L, Lp=scene.Lp_tissue)
                                                         for L in scene.lesions))
        sol = super()._solve(plain, n, level=level, guess=guess, **options)
        sol.scene = scene
        return sol


class PressureOffset(AxisymBackend):
    """p off by 1e-5 everywhere (every nodal value; the displacement is the right one)."""
    serves = frozenset({("small", "steady", "axisymmetric")})

    def __init__(self):
        super().__init__(2)
        self.name = "broken-axisym-p-offset"

    def _solve(self, scene, n, level=0, guess=None, **options):
        sol = super()._solve(scene, n, level=level, guess=guess, **options)
        sol.xp = sol.xp + 1e-5
        return sol


class HoopStrainDropped(AxisymBackend):
    """The hoop strain u_ρ/ρ dropped from the reported fields (the solve is right; post-processing
    reports a strain without its hoop part)."""
    serves = frozenset({("small", "steady", "axisymmetric")})

    def __init__(self):
        super().__init__(2)
        self.name = "broken-axisym-hoop"

    def _solve(self, scene, n, level=0, guess=None, **options):
        sol = super()._solve(scene, n, level=level, guess=guess, **options)
        real = sol._at

        def at(elem, ref):
            out = real(elem, ref)
            out["hoop"] = 0.0 * out["hoop"]
            return out
        sol._at = at
        return sol


class FiniteOnly(AxisymBackend):
    """The honest axisym (P2), declaring finite strain only: what a finite-strain plug-in meets."""
    serves = frozenset({("finite", "steady", "axisymmetric")})

    def __init__(self):
        super().__init__(2)
        self.name = "axisym-finite-only"


class FiniteShearDoubled(FiniteOnly):
    """Finite strain with the neo-Hookean μ̄ doubled inside the solve (the answer still names the
    scene's μ̄): a wrong constitutive constant, nothing else."""

    def __init__(self):
        super().__init__()
        self.name = "broken-axisym-finite-mu"

    def _solve(self, scene, n, level=0, guess=None, **options):
        sol = super()._solve(dataclasses.replace(scene, mu=2.0 * scene.mu), n, level=level, guess=guess, **options)
        sol.scene = scene
        return sol


BROKEN = {"RobinSignFlipped": RobinSignFlipped, "LesionLpIgnored": LesionLpIgnored,
          "PressureOffset": PressureOffset, "HoopStrainDropped": HoopStrainDropped,
          "FiniteShearDoubled": FiniteShearDoubled}
__all__ = list(BROKEN) + ["axisym", "FiniteOnly"]
