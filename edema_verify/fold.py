"""Existence of the finite-strain steady state: pseudo-arclength continuation in Ȳ.

In soft tissue the finite-strain steady branch turns back at a fold (a limit point
Ȳ*): beyond it there is no steady state near the branch, and every solver must fail
there. That is a finding about the model, not a solver failure. :func:`locate_fold`
follows the branch x(s), Ȳ(s) of the piecewise Chebyshev discretisation (spectral
backend, N points per piece) from a small load, by pseudo-arclength continuation:
predictor along the tangent t = (ẋ, Ẏ), corrector Newton on

    F(x, Ȳ) = 0,   t·((x, Ȳ) − predictor) = 0,

with ∂F/∂Ȳ exact (F is affine in Ȳ). A fold is where Ẏ changes sign. The continuation
then restarts from the point before the largest Ȳ with 1/8 of the step, three times
(steps 1/512 of the first near the turn), and Ȳ* is the vertex of the parabola Ȳ(s)
through the three points around the largest Ȳ, s the arclength; ``Branch.fold_change``
is how much the last refinement moved it. The branch is returned for plotting (Ȳ
against f′(0) − 1, the centre's radial strain).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import ConvergenceError, NoSolution

__all__ = ["locate_fold", "Branch", "solve_or_fold"]


@dataclass
class Branch:
    Y: list = field(default_factory=list)
    strain0: list = field(default_factory=list)       # f′(0) − 1 along the branch
    p0: list = field(default_factory=list)
    fold: float = None                                 # Ȳ* (None: no fold up to the target)
    fold_change: float = None                          # |Ȳ*| moved by the last refinement
    N: int = 32
    message: str = ""


def _systems(scene, N):
    from .backends.spectral import SpectralSystem, pieces
    pcs = pieces(scene)
    make = lambda Y: SpectralSystem(scene.replace(Y=Y), pcs, [N] * len(pcs))
    return make


REFINE = 3           # restarts with 1/8 of the step around the turn (module docstring)


def locate_fold(scene, Y_target=None, N=32, ds0=0.05, max_steps=400):
    """Follow the finite-strain branch of ``scene`` in Ȳ from 2 % of ``Y_target`` (default
    the scene's Ȳ) until Ȳ_target is passed (no fold: ``Branch.fold`` None) or the branch turns
    (``Branch.fold`` = Ȳ*). Raises ConvergenceError if the continuation itself breaks down."""
    import scipy.linalg as sla
    Yt = float(scene.Y if Y_target is None else Y_target)
    if scene.kinematics != "finite" or not Yt > 0:
        return Branch(fold=None, N=N, message="small strain or Ȳ ≤ 0: linear, no fold")
    make = _systems(scene, N)
    from .newton import newton
    Y = 0.02 * Yt
    s0 = make(Y)
    x = newton(s0.residual, s0.jacobian, np.zeros(s0.N), admissible=s0.admissible).x
    br = Branch(N=N)

    def record(x, Y):
        sysm = make(Y)
        e = sysm.evaluator(x)(np.array([0.0]))
        br.Y.append(float(Y))
        br.strain0.append(float(e["du"][0]))
        br.p0.append(float(e["p"][0]))

    def F_Y(x, Y):
        return make(Y + 1.0).residual(x) - make(Y).residual(x)

    def tangent(x, Y, prev=None):
        J = make(Y).jacobian(x)
        dx = sla.lu_solve(sla.lu_factor(J), -F_Y(x, Y))
        t = np.append(dx, 1.0)
        t /= np.linalg.norm(t)
        if prev is not None and t @ prev < 0:
            t = -t
        return t
    record(x, Y)
    t = tangent(x, Y)
    states = [(x, Y, t)]                              # per branch point: (x, Ȳ, tangent) to restart from
    arc = [0.0]
    estimates, rounds = [], 0
    ds = ds0 * Yt * math.sqrt(1.0 + np.linalg.norm(t[:-1] / t[-1]) ** 2)
    for _ in range(max_steps):
        z0 = np.append(x, Y)
        zp = z0 + ds * t
        z = zp.copy()
        ok = False
        for _it in range(25):
            sysm = make(z[-1])
            Fz = np.append(sysm.residual(z[:-1]), t @ (z - zp))
            A = np.zeros((z.size, z.size))
            A[:-1, :-1] = sysm.jacobian(z[:-1])
            A[:-1, -1] = F_Y(z[:-1], z[-1])
            A[-1] = t
            try:
                dz = np.linalg.solve(A, -Fz)
            except np.linalg.LinAlgError:
                break
            z = z + dz
            if np.max(np.abs(dz)) <= 1e-11 * (1.0 + np.max(np.abs(z))):
                ok = np.all(np.isfinite(z)) and make(z[-1]).admissible(z[:-1])
                break
        if not ok:
            ds *= 0.5
            if ds < 1e-8 * Yt:
                raise ConvergenceError(f"fold search: pseudo-arclength continuation broke down at Ȳ = {Y:.6g}")
            continue
        arc.append(arc[-1] + float(np.linalg.norm(z - z0)))
        x, Y = z[:-1], float(z[-1])
        record(x, Y)
        t_new = tangent(x, Y, prev=t)
        states.append((x, Y, t_new))
        if t_new[-1] < 0 < t[-1]:                     # Ẏ changed sign: past the fold
            i = int(np.argmax(br.Y))
            if 0 < i < len(br.Y) - 1:
                s = np.array(arc[i - 1:i + 2])
                c = np.polyfit(s - s[1], br.Y[i - 1:i + 2], 2)
                estimates.append(float(np.polyval(c, -c[1] / (2 * c[0]))) if c[0] < 0 else float(br.Y[i]))
            else:
                estimates.append(float(max(br.Y)))
            if rounds < REFINE and i > 0:             # again from the point before the turn, 1/8 the step
                rounds += 1
                ds = (arc[-1] - arc[i - 1]) / 16.0
                x, Y, t = states[i - 1]
                del states[i:], arc[i:], br.Y[i:], br.strain0[i:], br.p0[i:]
                continue
            br.fold = estimates[-1]
            br.fold_change = abs(estimates[-1] - estimates[-2]) if len(estimates) > 1 else None
            br.message = f"fold at Ȳ* = {br.fold:.6g}"
            return br
        t = t_new
        if Y >= Yt:
            br.message = f"no fold up to Ȳ = {Yt:g}"
            return br
        ds = min(ds * 1.3, 0.2 * Yt * math.sqrt(1.0 + np.linalg.norm(t[:-1] / max(abs(t[-1]), 1e-12)) ** 2))
    raise ConvergenceError(f"fold search: no fold and Ȳ = {Yt:g} not reached in {max_steps} steps")


def solve_or_fold(scene, backend="spectral", tol=1e-8, **options):
    """A certified steady answer, or :class:`NoSolution` (with the fold Ȳ*) when the scene's Ȳ lies
    beyond a fold of the finite-strain branch; any other failure stays a ConvergenceError."""
    from .api import solve
    try:
        return solve(scene, backend, tol=tol, **options)
    except ConvergenceError as first:
        if scene.kinematics != "finite" or scene.regime != "steady":
            raise
        try:
            br = locate_fold(scene)
        except ConvergenceError as exc:
            raise ConvergenceError(f"{first}; and the fold search failed: {exc}") from None
        if br.fold is not None and br.fold < scene.Y:
            raise NoSolution(f"no steady state: Ȳ = {scene.Y:g} is beyond the fold Ȳ* = {br.fold:.6g} of the "
                             f"finite-strain branch (pseudo-arclength continuation, N = {br.N})", fold=br.fold) from None
        raise
