"""Axisymmetric Galerkin backend for lesion scenes: Lagrange P2 (``axisym``), P1 (``axisym-p1``), P3
or P4 (``AxisymBackend(3 | 4)``, named ``axisym-p3``, ``axisym-p4``) for u = (u_ρ, u_z) and p on the
meridian half-disc (scikit-fem), small and finite strain, steady.

The weak forms are :mod:`~edema_verify.backends.forms`'s, with the meridian gradient
(frame (ρ, z, φ), hoop strain u_ρ/ρ in slot (2, 2), so F is the 3×3 diag-block
[[1 + ∂ρu_ρ, ∂z u_ρ], [∂ρu_z, 1 + ∂z u_z]] ⊕ (1 + u_ρ/ρ); evaluated at quadrature points only,
which are interior, so ρ > 0) and every integral weighted by ρ (dV = 2πρ dρ dz; the 2π is
dropped throughout and restored in the reported integrals, which are per unit solid angle
like the radial suite's, i.e. total/4π = ½∫ · ρ dρ dz):

    R_p(q) = ∫ [Q·∇q − (s + q_m) q] ρ + ∮_{r=1} Γ R (p − p_outer) q ρ     (Γ = ∞: p = p_outer)
    R_u(v) = ∫ [T : ∇v − b·v] ρ,   u = u_outer on r = 1,   u_ρ = 0 on the axis ρ = 0,

Q = J F⁻¹F⁻ᵀ∇p (the Eulerian Darcy flux pulled back), s = J Lp (Y − p), T = P − pJF⁻ᵀ with the
neo-Hookean P, R = J|F⁻ᵀN| (small strain: ∇p, Lp (Y − p), σ − pI, 1).
The axis conditions are u_ρ = 0 (imposed) and, naturally, ∂ρ p = ∂ρ u_z = 0 (every
term carries ρ).

**Small strain** is linear and p does not see u, so the solve is one linear step from the
Dirichlet lift for p (the modified Helmholtz problem −∇·∇p = Lp (Y − p) + q_m), then one for u
((λ + 2μ)∇(∇·u) − μ∇×∇×u = ∇p − b), on matrices assembled directly once per mesh
(:meth:`MeridianSystem.small_operators`: element matrices from the Gram blocks of (∂ρφ, ∂zφ, φ/ρ, φ)
and the forms' constant small-strain tangents; equal to the pointwise-tangent :meth:`jacobian` to
rounding). Each step is verified: the residual after the step must have a normwise backward error
≤ ``FTOL``, else :class:`~edema_verify.errors.ConvergenceError`.
Linear solver (``solver="auto"``): SuperLU (scipy ``splu``, minimum-degree ordering on AᵀA + A,
symmetric mode: both blocks are symmetric positive definite) up to ``AUTO_DIRECT`` unknowns per
block; above that conjugate gradients (relative residual ``CG_RTOL``) preconditioned by one V-cycle
of geometric multigrid (``"mg"``, reported as ``mg-cg``): P2 → P1 (P3/P4: P_k → P2 → P1) on the same
mesh, then P1 on each coarser nested level down to the gmsh mesh (:meth:`MeridianSystem.prolongations`),
Galerkin coarse operators, one forward / one backward Gauss–Seidel sweep (two each for P3/P4), SuperLU
on the coarsest level (pyamg's MultilevelSolver). ``"direct"``, ``"mg"`` or ``"amg"`` (CG with pyamg smoothed aggregation, as
before) force one. Measured (one lesion, P2, n = 4; the lesion bench study, fresh worker, single
thread): SuperLU's fill made its time per unknown grow (40 → 98 µs/unknown from 1.5e4 to 9.2e5
unknowns with the former assembly; its u factorisation alone 3.7 s at 1.5e5 unknowns), while the
multigrid CG takes 16 (p) and 29–30 (u) iterations at every level 3–5 and the whole small-strain
solve costs 9.9, 7.0, 11.6, 17.6 µs/unknown at 1.5e4, 5.8e4, 2.3e5, 9.2e5 unknowns and 2.4–1.4 kB
(README; the rise past 1e5 is memory bandwidth on a shared machine: the matrix-vector products and
Gauss–Seidel sweeps stay in cache up to level 4, and the iteration counts do not grow); the
crossover of the two solvers is at 1–2e4 unknowns per block.

**Finite strain**: :func:`edema_verify.newton.solve_nonlinear` on the free dofs (the Dirichlet
data lifted): Newton from the coarser level's answer (``guess``), else from the small-strain
twin's, then load continuation Ȳ → θȲ on failure, with the forms' tangents assembled as the
Jacobian (the pointwise tangent along the five meridian directions of H, once per element
chunk; a Taylor test in tests/test_axisym.py). J ≤ 0 anywhere is inadmissible; a failed
Newton or a stalled continuation raises ConvergenceError. Finite strain is verified at d = 0
against the radial ``spectral`` backend, by manufactured solutions in (ρ, z), and by the
identity of its pressure with the linear Eulerian problem on the deformed mesh
(tests/test_axisym_finite.py).

Geometry: isoparametric P2 (curved) for P2, straight for P1 (:mod:`edema_verify.meshing`); P3/P4
carry their own isoparametric P_k geometry (:func:`edema_verify.meshing.high_order_geometry`: every
element the image of a reference sub-triangle under its gmsh ancestor's exact curved map, a smooth
polynomial blend of the circle arcs, interpolated at the P_k nodes; area and arc length converge at 2k).
**Post-processing**: u and p are the element polynomials; their gradients are recovered
(:mod:`~edema_verify.backends.recovery`: polynomial-preserving patch fits of degree k + 1 per
region, two-sided across a lesion circle, parity imposed on the axis), the hoop strain is the
P_k interpolant of the nodal u_ρ/ρ (∂ρu_ρ on the axis). Values converge at k + 1; the recovered
derived fields (J, strains, stresses, the maxima) at 2 in the max norm for P1 and between 2 and
3 for P2 (2 at the coarse mesh's vertices, where the Galerkin solution is not superclose), so
``--tol`` certifies at ``certify_order = 2`` for both, with a floor on the periphery maxima
(:meth:`AxisymBackend._solve_tol`; P2: only where the last ratio exceeds 2^(q+½), as for P3/P4, at
``MAX_FLOOR_P2``).
P2's values and outflow are trusted up to their own orders 3 and 4 (``quantity_orders``).

**P3, P4** (measured against the exact off-centre reference, a = 0.25, d = 0.35, Γ̄ = 1, n = 2, levels
0–3, tests/test_axisym_ho.py): L² orders of p and u 3.86–4.00 (P3) and 4.77–4.98 (P4) pairwise,
element gradients 2.9–3.0 and 3.8–4.0, recovered gradients 4.0–4.9 and 5.3–5.8. In the certified
quantities (a = 0.2, d = 0.3) the ratios per halving once asymptotic are 10–27 (P3) and 13–33 (P4),
the periphery maxima faster and less regularly, so ``certify_order`` is 3.5 and 4.5: with SAFETY
1.5 the Richardson estimate still bounds the error for any true order ≥ k (1.5 (2^k − 1)/(2^q − 1)
≥ 1), and the asymptotic test checks k (ρ ≥ 2^(k − ½), ``asymptotic_order``). Their errors sit at the
lesion: n = 2 and n = 5 give the same errors, so P3/P4 use n = 2 and a/4 at the circle
(``lesion_cells``). The --tol grids n > tol_n scale the whole size field of n = tol_n by tol_n/n
(``base_n``), so a predicted pair (a grid within one doubling costs less as a pair in 2-D:
``certify_steady(dim=2)``) is finer at the circle too. The periphery floor applies only where the
last ratio exceeds 2^(q+½) (a crossing) or is unknown (a pair), at ``MAX_FLOOR_HO`` × the last
difference. P4 small strain certifies 1e-6 (a = 0.2, Γ̄ = 1, quiet) at d = 0.3 from the level-2
triple and a pair at n = 10 (3e5 unknowns) in 8–9 s, at d = 0.6 at level 3 in 7 s, at d = 0 after
level 3 and a pair in 15 s (each level's gradient recovery is built in a background thread while
its linear solves run, :meth:`MeridianSystem.prefetch_recovery`); finite strain in 36 s (d = 0.3),
29 s (0.6), 68 s (0): one coupled Jacobian per level (:meth:`MeridianSystem.coupled_jacobian`)
factorised by SuperLU, the LU about half of each level's time. P3 certifies 1e-5 at level 4 (6.2e5 unknowns, estimate 7.7e-7,
÷ true error 1.15–2.93) in 38 s; on the n = 4, a/3 meshes its principal compressive stress maximum
stalled near 1e-6 (true error 1.9e-6 → 1.2e-6 from level 2 to 3 while the difference was 7.7e-7),
so P3 is offered for tolerances down to 1e-5 only.
"""
from __future__ import annotations

import functools
import math
import threading
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from edema_verify import physics, physics3d
from edema_verify.errors import ConvergenceError, Unsupported, ValidationError
from edema_verify.backends.refsearch import polish_maxima
from edema_verify.newton import verified_linear_step
from edema_verify.meshing import (AXIS, OUTER, MeridianMesh, high_order_geometry, inv2, lagrange_shape, locate,
                                  map_jacobian, meridian_mesh, p2_shape, skfem_high_order)

from . import forms
from .assembly import Local, assemble_matrix, assemble_vector
from .base import Backend

__all__ = ["AxisymBackend", "MeridianSystem", "AxisymSolution", "solve_spd", "mesh_for"]

FTOL = 1e-10           # backward error a verified linear solve must reach
MAX_FLOOR = 1.0        # P1 periphery maxima: estimate >= MAX_FLOOR x last difference (AxisymBackend._solve_tol)
MAX_FLOOR_HO = 0.5     # the same for P3/P4, where the last ratio exceeds 2^(q+1/2) (a crossing)
#: the same for P2 where the last ratio exceeds 2^(q+1/2): the worst measured true error after such a
#: ratio is 0.61 x the last difference (d = 0, Γ̄ = 1, below), so 0.8 bounds it with a margin of 1.3;
#: at 1.0 a maximum past a crossing was estimated at 10.5 x its true error (finite, d = 0.6, tol 3e-3)
MAX_FLOOR_P2 = 0.8
EST_ROUND = 1e-12      # no relative estimate below the rounding of the evaluation (a P4 outflow: 4e-13)
AUTO_DIRECT = 15_000     # unknowns per block above which "auto" switches to multigrid CG (measured crossover)
#: the same for the elasticity block per degree: P3/P4 rows are denser (Gauss–Seidel sweeps cost more, CG needs
#: more of them), SuperLU wins longer (measured at 1.5e5 P4 unknowns: 2.0 s against 3.7 s; the pressure block
#: keeps AUTO_DIRECT: multigrid is the faster there at every degree, 13 iterations at P4)
AUTO_DIRECT_BY_DEGREE = {1: AUTO_DIRECT, 2: AUTO_DIRECT, 3: 100_000, 4: 300_000}
SOLVERS = ("auto", "direct", "mg", "amg")
CG_RTOL = 1e-13        # relative residual (2-norm) of the iterative solves
PREFETCH_MIN = 20_000  # unknowns from which a solve builds its gradient recovery in a background thread
_PACK = (np.array([0, 0, 1, 1, 2]), np.array([0, 1, 0, 1, 2]))


def mesh_for(scene, n: int, level: int = 0, lesion_cells: int = 3, base_n=None) -> MeridianMesh:
    """The checked meridian mesh of a lesion scene (spherical lesions on the axis); level-0 cells of
    size at most a/``lesion_cells`` at a lesion circle, or ``base_n``/n times the size field of
    grid ``base_n`` (:func:`~edema_verify.meshing.coarse_mesh`)."""
    les = []
    for L in scene.lesions:
        if not L.is_sphere:
            raise Unsupported("axisym meshes spherical lesions only (spheroids are specified, not yet meshed)")
        les.append((L.centre[2], L.radius))
    return meridian_mesh(tuple(les), int(n), int(level), bool(scene.symmetric_in_z), int(lesion_cells),
                         None if base_n is None else int(base_n))


def solve_spd(A, b, solver="auto", near_null=None, hierarchy=None, sweeps=1, direct_max=None):
    """x with A x = b for a symmetric positive definite A: SuperLU, geometric-multigrid CG or pyamg
    smoothed-aggregation CG (module docstring). ``hierarchy()`` gives the prolongations of the
    multigrid (:meth:`MeridianSystem.prolongations`), ``sweeps`` its Gauss–Seidel sweeps before and after
    each coarse correction; "auto" is SuperLU up to ``AUTO_DIRECT``
    unknowns, above that multigrid (SA-AMG without a hierarchy). Returns (x, name of the solver used)."""
    if solver not in SOLVERS:
        raise ValidationError(f"solver must be one of {', '.join(map(repr, SOLVERS))}, got {solver!r}")
    if solver == "auto":
        solver = "direct" if A.shape[0] <= (AUTO_DIRECT if direct_max is None else direct_max) else \
            ("mg" if hierarchy is not None else "amg")
    if solver == "direct":
        try:
            lu = spla.splu(sp.csc_matrix(A), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options={"SymmetricMode": True})
            return lu.solve(b), "superlu"
        except RuntimeError as exc:
            raise ConvergenceError(f"axisym: singular system ({exc})") from None
    try:
        import pyamg
    except ImportError:
        raise Unsupported("the iterative solvers need pyamg (pip install pyamg); use solver='direct'") from None
    A = sp.csr_matrix(A)
    if solver == "mg":
        if hierarchy is None:
            raise ValidationError("solver 'mg' needs the mesh hierarchy (a MeridianSystem's solve)")
        M, name = _multigrid(A, hierarchy(), sweeps).aspreconditioner(cycle="V"), "mg-cg"
    else:
        M, name = pyamg.smoothed_aggregation_solver(A, B=near_null, max_coarse=500).aspreconditioner(), "pyamg-cg"
    it = [0]
    x, info = spla.cg(A, b, rtol=CG_RTOL, atol=0.0, maxiter=2000, M=M,
                      callback=lambda xk: it.__setitem__(0, it[0] + 1))
    if info != 0:
        raise ConvergenceError(f"axisym: {name} did not converge (info {info} after {it[0]} iterations)")
    return x, name


def _multigrid(A, prolongations, sweeps=1):
    """The V-cycle (pyamg's MultilevelSolver) of A with the given prolongations (finest first) and
    Galerkin coarse operators PᵀAP: one forward Gauss–Seidel sweep before, one backward after (a
    symmetric preconditioner for CG), SuperLU on the coarsest level."""
    from pyamg.multilevel import MultilevelSolver
    from pyamg.relaxation.smoothing import change_smoothers
    levels = []
    for P in prolongations:
        L = MultilevelSolver.Level()
        L.A, L.P, L.R = A, P, sp.csr_matrix(P.T)
        levels.append(L)
        A = sp.csr_matrix(L.R @ A @ P)
    L = MultilevelSolver.Level()
    L.A = A
    levels.append(L)
    ml = MultilevelSolver(levels, coarse_solver="splu")
    change_smoothers(ml, ("gauss_seidel", {"sweep": "forward", "iterations": sweeps}),
                     ("gauss_seidel", {"sweep": "backward", "iterations": sweeps}))
    return ml


def _parents(scene, mesh):
    """The nested coarser meshes of ``mesh`` (its level − 1 down to 0), if it is a refinement: the
    scene's meshes, or a mesh with the same triangles (a deformed or straightened copy)."""
    out, m = [], mesh
    if m.level > 0 and "parent" not in m._cache:
        try:
            ref = mesh_for(scene, m.n, m.level)
        except Exception:                 # not the scene's mesh: no hierarchy below it
            return out
        if ref.t.shape != m.t.shape or not np.array_equal(ref.t, m.t):
            return out
        m = ref
    while "parent" in m._cache:
        par = m._cache["parent"]
        if m.p.shape[1] != par.p.shape[1] + par.facets.shape[1]:
            break
        out.append(par)
        m = par
    return out


class Background:
    """``f(*args)`` computed in a daemon thread; :meth:`result` waits for it and re-raises its error."""

    def __init__(self, f, *args):
        self._out, self._exc = None, None
        self._thread = threading.Thread(target=self._run, args=(f, args), daemon=True)
        self._thread.start()

    def _run(self, f, args):
        try:
            self._out = f(*args)
        except BaseException as exc:          # handed to the caller of result()
            self._exc = exc

    def result(self):
        self._thread.join()
        if self._exc is not None:
            raise self._exc
        return self._out

    def wait(self):
        """Wait for the thread, discarding its result or error."""
        self._thread.join()


class MeridianSystem:
    """Residual and Jacobian blocks of a lesion scene on one meridian mesh (module docstring).
    Unknowns: ``xu`` (interleaved (u_ρ, u_z) per scalar dof) and ``xp``."""

    def __init__(self, scene, mesh: MeridianMesh, degree: int, curved: bool):
        from skfem import BilinearForm, Basis, ElementTriP1, ElementTriP2, ElementVector, FacetBasis, LinearForm
        self.scene, self.mesh, self.degree, self.curved = scene, mesh, degree, curved
        s = scene
        kin, lam, mu = s.kinematics, s.lam, s.mu
        from edema_verify.meshing import _lagrange_element
        if degree > 2 and not curved:
            raise ValidationError(f"P{degree} uses its own curved geometry (curved=True)")
        m = mesh.skfem(curved) if degree <= 2 else skfem_high_order(mesh, degree)
        E = _lagrange_element(degree)
        q = 2 * degree + 2
        self.bp = Basis(m, E, intorder=q)
        self.rho, self.z = np.asarray(self.bp.global_coordinates())
        X3 = np.stack([self.rho, 0 * self.rho, self.z], -1)
        lp = np.array([s.Lp_tissue] + [L.Lp for L in s.lesions])
        self.Lp = lp[mesh.region][:, None] + 0 * self.rho
        fo = s.terms
        self.qm = fo.q(X3, self.Lp) if s.forced else np.zeros_like(self.rho)
        b = fo.b(X3) if s.forced else np.zeros(X3.shape)
        self.b = forms.axisym_vector(b[..., 0], b[..., 2])
        self.facets = mesh.facets_on(OUTER)
        self.fp = FacetBasis(m, E, facets=self.facets, intorder=q)
        self.fu = FacetBasis(m, ElementVector(E), facets=self.facets, intorder=q)
        self.rho_f, self.z_f = np.asarray(self.fp.global_coordinates())
        Xf = np.stack([self.rho_f, 0 * self.rho_f, self.z_f], -1)
        self.p_out_f = fo.p_out(Xf) if s.forced else np.zeros_like(self.rho_f)
        self.N_f = forms.axisym_vector(*np.asarray(self.fp.normals))
        self.robin = 0.0 < s.gamma < math.inf
        # Dirichlet data at the dof locations
        nd = self.bp.N
        self.nd = nd
        axis = self.bp.get_dofs(mesh.facets_on(AXIS)).flatten()
        outer = self.bp.get_dofs(self.facets).flatten()
        Xo = np.stack([self.bp.doflocs[0, outer], 0 * outer, self.bp.doflocs[1, outer]], -1)
        uo = fo.u_out(Xo) if s.forced else np.zeros(Xo.shape)
        self.Du = np.concatenate([2 * axis, 2 * outer, 2 * outer + 1])
        self.xDu = np.concatenate([0.0 * axis, uo[:, 0], uo[:, 2]])
        self.Du, first = np.unique(self.Du[::-1], return_index=True)      # outer data win at the poles
        self.xDu = self.xDu[::-1][first]
        if math.isinf(s.gamma):
            self.Dp = outer
            self.xDp = fo.p_out(Xo) if s.forced else np.zeros(outer.size)
        else:
            self.Dp, self.xDp = np.zeros(0, dtype=np.int64), np.zeros(0)
        self.Iu = np.setdiff1d(np.arange(2 * nd), self.Du)
        self.Ip = np.setdiff1d(np.arange(nd), self.Dp)

        self.loc_p = Local(self.bp)
        self.w = np.asarray(self.bp.dx) * self.rho

        @LinearForm
        def res_robin(v, w):
            return w.rho * w.flux * v

        @BilinearForm
        def k_robin_pp(dp, v, w):
            return w.rho * s.gamma * w.R * dp * v

        @BilinearForm
        def k_robin_pu(du, v, w):
            a = np.asarray(du)
            H = forms.axisym_gradient(a[0], a[1], du.grad[0], du.grad[1], w.rho)
            return w.rho * s.gamma * forms.drobin_factor(w.H0, w.N, H, kin) * w.jump * v

        @LinearForm
        def rhs_robin(v, w):
            return w.rho * s.gamma * w.pout * v

        self._facet_forms = dict(res_robin=res_robin, k_robin_pp=k_robin_pp, k_robin_pu=k_robin_pu,
                                 rhs_robin=rhs_robin)
        self._ops = None

    @functools.cached_property
    def bu(self):
        """The vector basis of u (built on first use: the small-strain solve does not need it)."""
        from skfem import Basis, ElementVector
        return Basis(self.bp.mesh, ElementVector(self.bp.elem), quadrature=self.bp.quadrature)

    @functools.cached_property
    def loc_u(self):
        return Local(self.bu)

    # ---- pointwise maps of local basis functions (chunk ``sl`` of the elements) -------------
    def _H(self, value, grad, sl):
        return forms.axisym_gradient(value[0], value[1], grad[0], grad[1], self.rho[sl])

    def _tau_u(self, value, grad, sl):
        """Momentum test map: (∇v (5 entries that can be non-zero), v (3))."""
        return np.concatenate([self._flat(self._H(value, grad, sl)), forms.axisym_vector(value[0], value[1])], -1)

    @staticmethod
    def _tau_p(value, grad, sl):
        """Mass test map: (∇q (3), q (1))."""
        return np.concatenate([forms.axisym_vector(grad[0], grad[1]), value[..., None]], -1)

    @staticmethod
    def _flat(T):
        """The entries (ρρ, ρz, zρ, zz, φφ) of a (..., 3, 3) tensor: the only ones a meridian test
        gradient has, so T : ∇v is their dot product."""
        return T[..., _PACK[0], _PACK[1]]

    @property
    def N(self) -> int:
        return 3 * self.nd

    def lift(self):
        """The zero state with the Dirichlet data in place: (xu, xp)."""
        xu, xp = np.zeros(2 * self.nd), np.zeros(self.nd)
        xu[self.Du], xp[self.Dp] = self.xDu, self.xDp
        return xu, xp

    def state(self, xu, xp, basis_u=None, basis_p=None):
        """(H, p, ∇p) at the quadrature points of ``basis_*`` (default: the cells)."""
        fu = (basis_u or self.bu).interpolate(xu)
        fp = (basis_p or self.bp).interpolate(xp)
        rho = self.rho if basis_u is None else self.rho_f
        v, g = np.asarray(fu), np.asarray(fu.grad)
        H = forms.axisym_gradient(v[0], v[1], g[0], g[1], rho)
        return H, np.asarray(fp), forms.axisym_vector(*np.asarray(fp.grad))

    def _robin_state(self, xu, xp):
        H, p, _ = self.state(xu, xp, self.fu, self.fp)
        return H, p, forms.robin_factor(H, self.N_f, self.scene.kinematics)

    def residual(self, xu, xp):
        """(R_u, R_p), the full vectors (Dirichlet rows included)."""
        from skfem import asm
        s = self.scene
        kin = s.kinematics
        H, p, gp = self.state(xu, xp)
        Q = forms.flux(H, gp, kin)
        S = forms.source(H, p, self.Lp, s.Y, kin) + self.qm
        T = forms.stress(H, p, s.lam, s.mu, kin)
        Rp = assemble_vector(self.loc_p, self._tau_p, np.concatenate([Q, -S[..., None]], -1), self.w)
        if self.robin:
            _, pf, Rf = self._robin_state(xu, xp)
            Rp = Rp + asm(self._facet_forms["res_robin"], self.fp, rho=self.rho_f,
                          flux=s.gamma * Rf * (pf - self.p_out_f))
        Ru = assemble_vector(self.loc_u, self._tau_u, np.concatenate([self._flat(T), -self.b], -1), self.w)
        return Ru, Rp

    def jacobian(self, xu, xp, blocks=("uu", "up", "pu", "pp")):
        """The Jacobian blocks (sparse, full size, rows: test dofs) at the state (xu, xp)."""
        from skfem import asm
        s, ff = self.scene, self._facet_forms
        kin, lam, mu, Y = s.kinematics, s.lam, s.mu, s.Y
        H0, p0, gp0 = self.state(xu, xp)
        Lp = self.Lp
        Hof, tau_p = self._H, self._tau_p
        tau_H = lambda v, g, sl: self._flat(Hof(v, g, sl))

        def mass(dH, dgp, dp, sl):
            dQ = forms.dflux(H0[sl], gp0[sl], dH, dgp, kin)
            ds = forms.dsource(H0[sl], p0[sl], Lp[sl], Y, dH, dp, kin)
            return np.concatenate([dQ, -ds[..., None]], -1)

        def mom(dH, dp, sl):
            return self._flat(forms.dstress(H0[sl], p0[sl], lam, mu, dH, dp, kin))

        zH = lambda sl: np.zeros(H0[sl].shape)
        out = {}
        if kin != "small":
            # the pointwise tangent (:meth:`_tangent`), once per chunk, contracted with each basis function
            cache = {}

            def tangents(sl, block):
                if cache.get("key") != (sl.start, sl.stop):
                    cache.update(key=(sl.start, sl.stop), C=self._tangent(H0, p0, gp0, sl))
                C = cache["C"]
                return {"uu": C[..., :5, :5], "up": C[..., :5, 5], "pu": C[..., 5:, :5],
                        "pp": C[..., 5:, [6, 7, 5]]}[block]
            apply = lambda A, x: np.einsum("eqom,eqm->eqo", A, x)
            flatH = lambda v, g, sl: self._flat(Hof(v, g, sl))
            if "uu" in blocks:
                out["uu"] = assemble_matrix(self.loc_u, self.loc_u, tau_H,
                                            lambda v, g, sl: apply(tangents(sl, "uu"), flatH(v, g, sl)), self.w)
            if "up" in blocks:
                out["up"] = assemble_matrix(self.loc_u, self.loc_p, tau_H,
                                            lambda v, g, sl: tangents(sl, "up") * v[..., None], self.w)
            if "pu" in blocks:
                out["pu"] = assemble_matrix(self.loc_p, self.loc_u, tau_p,
                                            lambda v, g, sl: apply(tangents(sl, "pu"), flatH(v, g, sl)), self.w)
            if "pp" in blocks:
                out["pp"] = assemble_matrix(self.loc_p, self.loc_p, tau_p,
                                            lambda v, g, sl: apply(tangents(sl, "pp"), np.stack([g[0], g[1], v], -1)),
                                            self.w)
        if "uu" in blocks and "uu" not in out:
            out["uu"] = assemble_matrix(self.loc_u, self.loc_u, tau_H,
                                        lambda v, g, sl: mom(Hof(v, g, sl), 0.0 * p0[sl], sl), self.w)
        if "up" in blocks and "up" not in out:
            out["up"] = assemble_matrix(self.loc_u, self.loc_p, tau_H, lambda v, g, sl: mom(zH(sl), v, sl), self.w)
        if "pu" in blocks:
            if "pu" not in out:
                out["pu"] = assemble_matrix(self.loc_p, self.loc_u, tau_p,
                                            lambda v, g, sl: mass(Hof(v, g, sl), 0.0 * gp0[sl], 0.0 * p0[sl], sl),
                                            self.w)
            if self.robin and kin != "small":
                Hf, pf, _ = self._robin_state(xu, xp)
                out["pu"] = out["pu"] + asm(ff["k_robin_pu"], self.fu, self.fp, rho=self.rho_f, H0=Hf,
                                            N=self.N_f, jump=pf - self.p_out_f)
        if "pp" in blocks:
            if "pp" not in out:
                out["pp"] = assemble_matrix(self.loc_p, self.loc_p, tau_p,
                                            lambda v, g, sl: mass(zH(sl), forms.axisym_vector(g[0], g[1]), v, sl),
                                            self.w)
            if self.robin:
                _, _, Rf = self._robin_state(xu, xp)
                out["pp"] = out["pp"] + asm(ff["k_robin_pp"], self.fp, rho=self.rho_f, R=Rf)
        return out

    def _tangent(self, H0, p0, gp0, sl):
        """The pointwise tangent (nc, nq, 9, 8) on the elements ``sl`` at the state (H0, p0, ∇p0): rows
        (T's 5 meridian entries, Q (3), −s), columns (H's 5 meridian entries, p, ∂ρp, ∂zp), the forms'
        derivatives along unit directions (exact: they are linear in the direction)."""
        s, kin = self.scene, self.scene.kinematics
        H, p, gp, Lp = H0[sl][None], p0[sl][None], gp0[sl][None], self.Lp[sl][None]
        dH, dp, dg = np.zeros((8,) + H.shape[1:]), np.zeros((8,) + p.shape[1:]), np.zeros((8,) + gp.shape[1:])
        for m, (i, j) in enumerate(zip(*_PACK)):
            dH[m, ..., i, j] = 1.0
        dp[5], dg[6, ..., 0], dg[7, ..., 1] = 1.0, 1.0, 1.0
        at = None if kin == "small" else forms.at_state(H, dH)
        C = np.concatenate([self._flat(forms.dstress(H, p, s.lam, s.mu, dH, dp, kin, at)),
                            forms.dflux(H, gp, dH, dg, kin, at),
                            -forms.dsource(H, p, Lp, s.Y, dH, dp, kin, at)[..., None]], -1)     # (8, nc, nq, 9)
        return np.moveaxis(C, 0, -1)

    def _maps(self, sl):
        """The four pointwise maps (∂ρφ, ∂zφ, φ/ρ, φ) of the scalar basis on the elements ``sl``:
        (nc, 4, nloc, nq)."""
        loc = self.loc_p
        A = np.empty((sl.stop - sl.start, 4, loc.nloc, self.rho.shape[1]))
        for i in range(loc.nloc):
            A[:, 0, i] = loc.grad[i][0][sl]
            A[:, 1, i] = loc.grad[i][1][sl]
            A[:, 3, i] = loc.value[i][sl]
            A[:, 2, i] = A[:, 3, i] / self.rho[sl]
        return A

    # (map of the scalar basis, component u_ρ / u_z / p) of each row of _tangent a test function
    # feeds (the test gradient has no φ component: row 7 unused) and of each column a trial one
    _TEST = {0: (0, 0), 1: (1, 0), 2: (0, 1), 3: (1, 1), 4: (2, 0), 5: (0, 2), 6: (1, 2), 8: (3, 2)}
    _TRIAL = {0: (0, 0), 1: (1, 0), 2: (0, 1), 3: (1, 1), 4: (2, 0), 5: (3, 2), 6: (0, 2), 7: (1, 2)}

    @functools.cached_property
    def _coupled_pattern(self):
        from .assembly import Pattern
        return Pattern(self.loc_p.dofs.T, self.nd)

    def coupled_jacobian(self, xu, xp):
        """The Jacobian of (R_u, R_p) as one CSR matrix on interleaved dofs: (u_ρ, u_z, p) of
        scalar dof i at rows and columns 3i + c. Element matrices K_e[ic, jd] = Σ_q Σ_rn S_r(φ_i) w C_rn
        S_n(φ_j) from the scalar maps (:meth:`_maps`) and the pointwise tangent C (:meth:`_tangent`), one
        batched product per test row, summed by one :class:`~.assembly.Pattern`; the Robin blocks from
        the facet forms. Equal to :meth:`jacobian`'s blocks to rounding (tests/test_axisym.py), at a
        fraction of its cost."""
        from skfem import asm
        H0, p0, gp0 = self.state(xu, xp)
        nl, nel, nq = self.loc_p.nloc, self.loc_p.nel, self.rho.shape[1]
        Kloc = np.zeros((nel, nl, 3, nl, 3))
        step = max(1, int(4e6 // (nq * nl * 3)))
        for a in range(0, nel, step):
            sl = slice(a, min(a + step, nel))
            S = self._maps(sl).transpose(0, 1, 3, 2)                           # (nc, 4, nq, nl)
            wC = self._tangent(H0, p0, gp0, sl) * self.w[sl][..., None, None]  # (nc, nq, 9, 8)
            nc = S.shape[0]
            for r, (k, c) in self._TEST.items():
                Y = np.zeros((nc, nq, nl, 3))
                for n, (l, d) in self._TRIAL.items():
                    Y[..., d] += wC[:, :, r, n, None] * S[:, l]
                Kloc[sl, :, c] += np.matmul(S[:, k].transpose(0, 2, 1), Y.reshape(nc, nq, nl * 3)).reshape(
                    nc, nl, nl, 3)
        K = self._coupled_pattern.matrix(Kloc)
        del Kloc
        if self.robin:
            ff = self._facet_forms
            Hf, pf, Rf = self._robin_state(xu, xp)
            pp = asm(ff["k_robin_pp"], self.fp, rho=self.rho_f, R=Rf).tocoo()
            pu = sp.coo_matrix((self.nd, 2 * self.nd)) if self.scene.kinematics == "small" else \
                asm(ff["k_robin_pu"], self.fu, self.fp, rho=self.rho_f, H0=Hf, N=self.N_f,
                    jump=pf - self.p_out_f).tocoo()
            rows = np.concatenate([3 * pp.row + 2, 3 * pu.row + 2])
            cols = np.concatenate([3 * pp.col + 2, 3 * (pu.col // 2) + pu.col % 2])
            K = K + sp.csr_matrix((np.concatenate([pp.data, pu.data]), (rows, cols)), shape=K.shape)
        return K

    # ---- small strain: the linear systems, assembled directly -------------------------------
    def small_operators(self):
        """The small-strain residual as matrices, R_p = K_pp p − f_p and R_u = K_uu u + K_up p − f_u
        (full size, rows: test dofs), assembled once per mesh from the Gram blocks of the four
        pointwise maps (∂ρφ, ∂zφ, φ/ρ, φ) of the scalar basis (:func:`~.assembly.gram`, weight ρ dx):
        K_pp = ∫ (∇φ_i·∇φ_j + Lp φ_i φ_j) ρ + Γ∮ φ_i φ_j ρ, and K_uu, K_up with the constant 5×5 (and
        5×1) tangents of :func:`forms.dstress` at zero strain along the five meridian entries of H
        (so the physics is still the forms'; equal to :meth:`jacobian`'s blocks to rounding:
        tests/test_axisym.py). The same systems as the pointwise-tangent assembly, at a fraction of
        its cost. Returns a dict (cached)."""
        if self._ops is not None:
            return self._ops
        from skfem import asm
        from .assembly import CHUNK, Pattern, gram
        s = self.scene
        if s.kinematics != "small":
            raise Unsupported("small_operators are the small-strain systems")
        E = np.zeros((5, 3, 3))
        E[np.arange(5), _PACK[0], _PACK[1]] = 1.0
        z5 = np.zeros(5)
        C = self._flat(forms.dstress(0 * E, z5, s.lam, s.mu, E, z5, "small")).T         # C[m, n]: T_m along H_n
        cp = self._flat(forms.dstress(0 * E[:1], np.zeros(1), s.lam, s.mu, 0 * E[:1], np.ones(1), "small"))[0]
        loc = self.loc_p
        nl, nel, nd = loc.nloc, loc.nel, self.nd
        slot = {0: (0, 1, 4), 1: (2, 3, None)}          # flat entry of H(φ e_c) for the maps (∂ρ, ∂z, hoop)
        dofs = loc.dofs.T                                                                 # (nel, nl)
        vd = np.stack([2 * dofs, 2 * dofs + 1], -1).reshape(nel, 2 * nl)                # (i, c) -> 2i + c
        Lpp, Luu, Lup = np.empty((nel, nl, nl)), np.zeros((nel, nl, 2, nl, 2)), np.zeros((nel, nl, 2, nl, 1))
        fp, fu = np.zeros(nd), np.zeros(2 * nd)
        src = (self.Lp * s.Y + self.qm) * self.w
        bw = self.b[..., :2] * self.w[..., None]
        for a in range(0, nel, CHUNK):
            sl = slice(a, min(a + CHUNK, nel))
            sw = np.sqrt(self.w[sl])
            A = self._maps(sl) * sw[:, None, None, :]                                     # the maps × √w
            M = gram(A)                                                                   # (nc, 4, nl, 4, nl)
            V = A[:, 3] / sw[:, None]                                                     # φ (nc, nl, nq)
            del A
            # Lp is constant in each element (one value per region): its mass block is Lp × ∫ φ_i φ_j ρ
            Lpp[sl] = M[:, 0, :, 0] + M[:, 1, :, 1] + self.Lp[sl, :1, None] * M[:, 3, :, 3]
            Kuu, Kup = Luu[sl], Lup[sl, :, :, :, 0]
            for c in (0, 1):
                for k, mk in enumerate(slot[c]):
                    if mk is None:
                        continue
                    Kup[:, :, c] += cp[mk] * M[:, k, :, 3]
                    for d in (0, 1):
                        for l, ml in enumerate(slot[d]):
                            if ml is not None and C[mk, ml] != 0.0:
                                Kuu[:, :, c, :, d] += C[mk, ml] * M[:, k, :, l]
            del M
            fp += np.bincount(dofs[sl].ravel(), np.einsum("eiq,eq->ei", V, src[sl]).ravel(), minlength=nd)
            fb = np.einsum("eiq,eqc->eic", V, bw[sl])                                     # (nc, nl, 2)
            fu += np.bincount(vd[sl].ravel(), fb.reshape(-1, 2 * nl).ravel(), minlength=2 * nd)
        pat = Pattern(dofs, nd)
        Kpp, Kuu, Kup = pat.matrix(Lpp), pat.matrix(Luu), pat.matrix(Lup)
        del Lpp, Luu, Lup, pat
        if self.robin:
            ff = self._facet_forms
            Kpp = Kpp + asm(ff["k_robin_pp"], self.fp, rho=self.rho_f, R=np.ones_like(self.rho_f))
            if np.any(self.p_out_f != 0.0):
                fp = fp + asm(ff["rhs_robin"], self.fp, rho=self.rho_f, pout=self.p_out_f)
        self._ops = {"Kpp": sp.csr_matrix(Kpp), "fp": fp, "Kuu": Kuu, "Kup": Kup, "fu": fu}
        return self._ops

    def small_residual(self, xu, xp):
        """(R_u, R_p) of the small-strain problem from :meth:`small_operators` (= :meth:`residual`)."""
        o = self.small_operators()
        return o["Kuu"] @ xu + o["Kup"] @ xp - o["fu"], o["Kpp"] @ xp - o["fp"]

    def prolongations(self, I, ncomp):
        """The multigrid hierarchy of a block with free dofs ``I`` (``ncomp`` interleaved components
        per scalar dof): prolongations, finest first, on this mesh P_k → P2 (k = 3, 4) → P1 (the
        coarse Lagrange functions at the fine nodes; skipped for P1), then P1 on each coarser nested
        level (the mesh's refinement parents: a new vertex is the midpoint of a parent edge, so its
        row is ½, ½), each restricted to the free dofs (a coarse function is free when it vanishes
        at every fine Dirichlet dof). The degree steps are exactly nested; the level steps are away
        from the curves (the snapped nodes), which the Galerkin coarse operators absorb."""
        from skfem import MeshTri1
        from skfem.assembly import Dofs
        from edema_verify.meshing import _lagrange_element
        m, nv = self.mesh, self.mesh.p.shape[1]
        if self.degree > 1 and not np.array_equal(self.bp.element_dofs[:3], m.t):
            raise ConvergenceError("axisym: the vertex dofs are not the vertices (multigrid)")

        def between(kf, kc, ed_f, ed_c, nf, nc):                   # P_kc → P_kf on the same elements
            ref = np.asarray(_lagrange_element(kf).doflocs, dtype=float)
            N = (lagrange_shape(kc, ref[:, 0], ref[:, 1])[0] if kc > 1
                 else np.stack([1.0 - ref[:, 0] - ref[:, 1], ref[:, 0], ref[:, 1]]))        # (nl_c, nl_f)
            r = np.broadcast_to(ed_f[None], (N.shape[0],) + ed_f.shape)
            c = np.broadcast_to(ed_c[:, None], r.shape)
            v = np.broadcast_to(N[:, :, None], r.shape)
            keep = np.abs(v) > 1e-13
            r, c, v = r[keep], c[keep], v[keep]
            _, first = np.unique(r.astype(np.int64) * nc + c, return_index=True)
            return sp.csr_matrix((v[first], (r[first], c[first])), shape=(nf, nc))
        Ps = []
        if self.degree > 2:
            ed2 = Dofs(MeshTri1(m.p, m.t), _lagrange_element(2)).element_dofs
            nd2 = int(ed2.max()) + 1
            Ps += [between(self.degree, 2, self.bp.element_dofs, ed2, self.nd, nd2), between(2, 1, ed2, m.t, nd2, nv)]
        elif self.degree == 2:
            Ps.append(between(2, 1, self.bp.element_dofs, m.t, self.nd, nv))
        for par in _parents(self.scene, m):
            f, npv = par.facets, par.p.shape[1]
            nf = f.shape[1]
            Ps.append(sp.csr_matrix((np.concatenate([np.ones(npv), np.full(2 * nf, 0.5)]),
                                     (np.concatenate([np.arange(npv), npv + np.arange(nf), npv + np.arange(nf)]),
                                      np.concatenate([np.arange(npv), f[0], f[1]]))), shape=(npv + nf, npv)))
        free = np.zeros(ncomp * self.nd, bool)
        free[I] = True
        E = sp.identity(ncomp, format="csr")
        out = []
        for P in Ps:
            P = sp.kron(P, E, format="csr") if ncomp > 1 else P
            P.eliminate_zeros()
            cfree = np.diff(sp.csc_matrix(P[~free]).indptr) == 0
            out.append(sp.csr_matrix(P[free][:, cfree]))
            free = cfree
        return out

    def prefetch_recovery(self):
        """Start building the gradient recovery of this mesh (it does not depend on the answer) in a
        background thread, so that it overlaps the linear solves (SuperLU and numpy release the GIL)."""
        if "_recovery_job" not in self.__dict__:
            from .recovery import PatchRecovery
            self._recovery_job = Background(PatchRecovery, self.mesh, self.bp, self.degree)

    def drop_recovery(self):
        """Wait for a prefetched recovery, if one was started, and discard it (a failed solve leaves
        no thread working for it)."""
        job = self.__dict__.pop("_recovery_job", None)
        if job is not None:
            job.wait()

    def patch_recovery(self):
        """The :class:`~.recovery.PatchRecovery` of this mesh (the prefetched one, if started)."""
        job = self.__dict__.pop("_recovery_job", None)
        if job is not None:
            return job.result()
        from .recovery import PatchRecovery
        return PatchRecovery(self.mesh, self.bp, self.degree)

    def _step(self, K, R, x, I, solver, near_null=None, ncomp=1):
        """x + δ with K_II δ_I = −R_I (δ = 0 on the Dirichlet dofs)."""
        A = sp.csr_matrix(K)[I][:, I]
        d, used = solve_spd(A, -R[I], solver, near_null, hierarchy=lambda: self.prolongations(I, ncomp),
                            sweeps=1 if self.degree <= 2 else 2,
                            direct_max=AUTO_DIRECT if ncomp == 1 else AUTO_DIRECT_BY_DEGREE[self.degree])
        x = x.copy()
        x[I] += d
        return x, A, used

    def solve_pressure(self, solver="auto"):
        """The small-strain pressure alone (the modified Helmholtz problem, one verified linear
        step; p does not see u in small strain). Returns (xp, backward error)."""
        o = self.small_operators()
        _, xp = self.lift()
        Rp0 = o["Kpp"] @ xp - o["fp"]
        xp, A, used = self._step(o["Kpp"], Rp0, xp, self.Ip, solver)
        Rp = o["Kpp"] @ xp - o["fp"]
        return xp, verified_linear_step(Rp, Rp0, A, xp, self.Ip, FTOL, f"axisym: the p solve ({used})")

    def solve_small(self, solver="auto"):
        """The small-strain answer: one verified linear step for p, then one for u, on the systems of
        :meth:`small_operators` (module docstring). Returns (xu, xp, info)."""
        if self.scene.kinematics != "small":
            raise Unsupported("solve_small is the small-strain solve; finite strain: solve_finite")
        o = self.small_operators()
        xu, xp = self.lift()
        info = {}
        Rp0 = o["Kpp"] @ xp - o["fp"]
        xp, App, info["solver_p"] = self._step(o["Kpp"], Rp0, xp, self.Ip, solver)
        Ru0 = o["Kuu"] @ xu + o["Kup"] @ xp - o["fu"]
        comp = self.Iu % 2
        B = np.stack([comp == 0, comp == 1], axis=1).astype(float)
        xu, Auu, info["solver_u"] = self._step(o["Kuu"], Ru0, xu, self.Iu, solver, near_null=B, ncomp=2)
        Ru, Rp = self.small_residual(xu, xp)
        berr = {}
        for k, (R, R0, A, x, I) in {"p": (Rp, Rp0, App, xp, self.Ip), "u": (Ru, Ru0, Auu, xu, self.Iu)}.items():
            berr[k] = verified_linear_step(R, R0, A, x, I, FTOL, f"axisym: the {k} solve ({info['solver_' + k]})")
        info["backward_error"] = berr
        return xu, xp, info

    def admissible(self, xu, xp) -> bool:
        """J > 0 at every quadrature point (and the hoop stretch 1 + u_ρ/ρ > 0)."""
        if self.scene.kinematics == "small":
            return True
        H, _, _ = self.state(xu, xp)
        return bool(np.all(physics3d.det_minus_one(H) > -1.0) and np.all(H[..., 2, 2] > -1.0))

    def solve_finite(self, make_system, warm=None, **newton_opts):
        """The finite-strain answer: :func:`edema_verify.newton.solve_nonlinear` (Newton from ``warm``,
        else from the small-strain twin's answer, then load continuation θ: 0 → 1) on the free dofs
        (:class:`_Free`); ``make_system(scene)`` builds the system of a loaded scene on this mesh.
        A failed solve (a fold of the load path included) raises ConvergenceError. Returns
        (xu, xp, info)."""
        from edema_verify.newton import solve_nonlinear
        free = lambda sc: _Free(self if sc is self.scene else make_system(sc))
        first = _Free(self)
        w = None if warm is None else first.pack(*warm)
        newton_opts.setdefault("permc_spec", "MMD_AT_PLUS_A")     # the 2-D Jacobian is structurally symmetric
        sysf, res, info = solve_nonlinear(self.scene, lambda sc: first if sc is self.scene else free(sc),
                                          lambda st: np.zeros(st.n), warm=w, **newton_opts)
        xu, xp = first.unpack(res.x)
        if not self.admissible(xu, xp):
            raise ConvergenceError("axisym: the finite-strain answer has J <= 0 somewhere")
        info.update(iterations=res.iterations, backward_error=res.residual, newton_step=res.step)
        return xu, xp, info


class _Free:
    """A :class:`MeridianSystem` as F(x) = 0 on its free dofs x = (u on Iu, p on Ip), the Dirichlet
    data lifted (the interface :func:`edema_verify.newton.solve_nonlinear` expects)."""

    def __init__(self, system: MeridianSystem):
        self.sys = system
        self.nu = system.Iu.size
        self.n = self.nu + system.Ip.size

    def unpack(self, x):
        xu, xp = self.sys.lift()
        xu[self.sys.Iu], xp[self.sys.Ip] = x[:self.nu], x[self.nu:]
        return xu, xp

    def pack(self, xu, xp):
        return np.concatenate([xu[self.sys.Iu], xp[self.sys.Ip]])

    def residual(self, x):
        Ru, Rp = self.sys.residual(*self.unpack(x))
        return np.concatenate([Ru[self.sys.Iu], Rp[self.sys.Ip]])

    def jacobian(self, x):
        """The Jacobian on the free dofs (u on Iu, then p on Ip) from the interleaved coupled assembly."""
        Iu, Ip = self.sys.Iu, self.sys.Ip
        idx = np.concatenate([3 * (Iu // 2) + Iu % 2, 3 * Ip + 2])
        return self.sys.coupled_jacobian(*self.unpack(x))[idx][:, idx].tocsc()

    def admissible(self, x):
        return self.sys.admissible(*self.unpack(x))


# ---- the answer ----------------------------------------------------------------
def _shape(degree, xi, eta):
    if degree >= 2:
        return lagrange_shape(degree, xi, eta)
    one, zero = np.ones_like(xi), np.zeros_like(xi)
    return np.array([1.0 - xi - eta, xi, eta]), np.array([[-one, one, zero], [-one, zero, one]])


_LATTICE = np.array([(i / 4.0, j / 4.0) for i in range(5) for j in range(5 - i)]).T       # 15 points per triangle
_PROBE_REF = np.array([[0, 1, 0, .5, .5, 0, 1 / 3, 2 / 3, 1 / 6, 1 / 6],
                       [0, 0, 1, 0, .5, .5, 1 / 3, 1 / 6, 2 / 3, 1 / 6]])


class AxisymSolution:
    """A verified axisymmetric answer (only a verified solve returns one).

    Evaluation at Cartesian points X (k, 3) (:meth:`eval`, :meth:`fields`) or meridian
    points (:meth:`eval_rz`, :meth:`fields_rz`): the element polynomials for p and u, the
    recovered gradients (module docstring) for ∇p and ∇u and the interpolated nodal hoop
    strain; with ``recovered=False`` the element gradients and the pointwise hoop u_ρ/ρ
    (below ρ = ``physics.CENTRE``: ∂ρu_ρ at (ρ/2, z) in the same element).
    Reported integrals are per unit solid angle (total/4π), the radial convention.
    """
    success = True
    converged = True

    def __init__(self, scene, backend, system: MeridianSystem, xu, xp, *, resolution, setup_time, solve_time,
                 backward_error, diagnostics, message="linear solves verified by residual", recovered=True):
        self.scene, self.backend, self.system = scene, backend, system
        self.mesh, self.degree, self.curved = system.mesh, system.degree, system.curved
        self.xu, self.xp = xu, xp
        self.resolution, self.setup_time, self.solve_time = resolution, setup_time, solve_time
        self.backward_error, self.diagnostics, self.message = backward_error, diagnostics, message
        self.iterations = 1
        self.error_estimate = None
        self._edofs = system.bp.element_dofs
        self._gdeg = max(self.degree, 2)                   # geometry: P2 (straight for P1) or P_k
        self._X6 = self.mesh.nodes() if self.degree <= 2 else high_order_geometry(self.mesh, self.degree)[1]
        if not self.curved:
            self._X6 = self._X6.copy()
            self._X6[:, 3:] = 0.5 * (self._X6[:, [0, 1, 0]] + self._X6[:, [1, 2, 2]])
        self._memo = {}
        self.recovered = recovered
        self._rec = None

    def _recovery(self):
        """Recovered nodal gradients (backends/recovery.py) of p, u_ρ, u_z and the nodal hoop strain."""
        if self._rec is None:
            sy = self.system
            R = sy.__dict__.get("_patch_recovery")
            if R is None:
                R = sy._patch_recovery = sy.patch_recovery()
            ur = self.xu[0::2]
            g = {"p": R.nodal(self.xp, +1), "u_rho": R.nodal(ur, -1), "u_z": R.nodal(self.xu[1::2], +1)}
            rho = np.asarray(sy.bp.doflocs[0])[R.node_dof]
            on = rho <= 0.0
            hoop = np.where(on, g["u_rho"][0], ur[R.node_dof] / np.where(on, 1.0, rho))
            self._rec = (R, g, hoop)
        return self._rec

    @property
    def wall_time(self) -> float:
        return self.setup_time + self.solve_time

    # ---- evaluation ------------------------------------------------------------
    def _at(self, elem, ref):
        """Meridian values at reference points ``ref`` (2, k) of elements ``elem`` (k,)."""
        N, dN = _shape(self.degree, ref[0], ref[1])                       # (nl, k), (2, nl, k)
        Ng, dNg = (N, dN) if self._gdeg == self.degree else lagrange_shape(self._gdeg, ref[0], ref[1])
        Xe = self._X6[:, :, elem]                                          # (2, nl geometry, k)
        x = np.einsum("dlk,lk->dk", Xe, Ng)
        dofs = self._edofs[:, elem]                                        # (nl, k)
        vals = {"p": self.xp[dofs], "u_rho": self.xu[2 * dofs], "u_z": self.xu[2 * dofs + 1]}
        out = {"rho": x[0], "z": x[1]}
        for k, v in vals.items():
            out[k] = np.einsum("lk,lk->k", v, N)
        if self.recovered:
            R, g, hoop = self._recovery()
            nodes = R.element_nodes[:, elem]                                # (nl, k)
            for k in vals:
                out["d" + k] = np.einsum("alk,lk->ak", g[k][:, nodes], N)
            out["hoop"] = np.einsum("lk,lk->k", hoop[nodes], N)
            return out
        Di, _ = inv2(map_jacobian(Xe, dNg))                                # ∂ξ_a/∂x_d as (a, d, k)
        dphys = np.einsum("adk,alk->dlk", Di, dN)                          # (d, nl, k)
        for k, v in vals.items():
            out["d" + k] = np.einsum("dlk,lk->dk", dphys, v)              # (∂ρ, ∂z)
        rho = x[0]
        near = rho < physics.CENTRE
        hoop = out["u_rho"] / np.where(near, 1.0, rho)
        if np.any(near):
            hoop[near] = self._half_rho_derivative(elem[near], ref[:, near], Xe[:, :, near], x[:, near])
        out["hoop"] = hoop
        return out

    def _half_rho_derivative(self, elem, ref, Xe, x):
        """∂ρu_ρ at (ρ/2, z) in the given elements (the near-axis hoop strain)."""
        tgt = np.vstack([0.5 * x[0], x[1]])
        r = ref.copy()
        for _ in range(8):
            Ng, dNg = lagrange_shape(self._gdeg, r[0], r[1])
            Di, _ = inv2(map_jacobian(Xe, dNg))
            r = r + np.sum(Di * (tgt - np.sum(Xe * Ng[None], axis=1))[None], axis=1)
        _, dN = _shape(self.degree, r[0], r[1])
        _, dNg = lagrange_shape(self._gdeg, r[0], r[1])
        Di, _ = inv2(map_jacobian(Xe, dNg))
        drho = np.sum(Di[:, 0][:, None] * dN, axis=0)                     # ∂φ_l/∂ρ (nl, k)
        return np.sum(drho * self.xu[2 * self._edofs[:, elem]], axis=0)

    def _locate(self, rho, z):
        P = np.vstack([np.ravel(rho), np.ravel(z)])
        if not np.all(np.isfinite(P)):
            raise ValidationError("points must be finite numbers (got NaN or inf in rho, z)")
        if np.any(P[0] < 0) or np.any(np.hypot(P[0], P[1]) > 1.0 + 1e-9):
            raise ValidationError("points must lie in the meridian half-disc: rho >= 0, rho^2 + z^2 <= 1")
        return locate(self.mesh, P, curved=self.curved, degree=self.degree)

    def deformed_mesh(self) -> MeridianMesh:
        """The mesh moved by the answer: every geometry node X (vertices and, for P2, the edge
        nodes) at X + u_h(X), same connectivity and regions; the isoparametric image φ_h(mesh)
        of the reference mesh (for P2 the element maps are X(ξ) + u_h(X(ξ)) exactly). Not
        checked against the lesion circles (they move)."""
        m = self.mesh
        if self.degree > 2:
            raise Unsupported("deformed_mesh is for the P1/P2 geometry (MeridianMesh); P3/P4 carry their own")
        nv = m.p.shape[1]
        u = np.vstack([self.xu[0::2], self.xu[1::2]])                     # (2, nd): dof order of bp
        if self.degree == 2:
            p, mid = m.p + u[:, :nv], m.mid + u[:, nv:]
        else:
            p = m.p + u[:, :nv]
            f = m.facets
            mid = 0.5 * (p[:, f[0]] + p[:, f[1]])
        return MeridianMesh(p=p, t=m.t, mid=mid, region=m.region, facet_curve=m.facet_curve, curves=m.curves,
                            region_names=m.region_names, n=m.n, level=m.level)

    def nodal_values_at(self, P):
        """(xu, xp) of this answer's element polynomials at meridian points P (2, nd): the
        nodal vectors of its interpolant on another mesh's dofs (a warm start)."""
        elem, ref = locate(self.mesh, np.asarray(P, dtype=float), curved=self.curved, degree=self.degree)
        N, _ = _shape(self.degree, ref[0], ref[1])
        dofs = self._edofs[:, elem]
        xu = np.empty(2 * P.shape[1])
        xu[0::2] = np.sum(self.xu[2 * dofs] * N, axis=0)
        xu[1::2] = np.sum(self.xu[2 * dofs + 1] * N, axis=0)
        return xu, np.sum(self.xp[dofs] * N, axis=0)

    def eval_rz(self, rho, z) -> dict:
        """Meridian fields at (ρ, z): p, ∂ρp, ∂zp, u_ρ, u_z, their four derivatives and the hoop strain
        u_ρ/ρ (the names of :class:`edema_verify.exact_offcentre.ExactOffCentre`'s ``eval``)."""
        rho, z = np.broadcast_arrays(np.asarray(rho, dtype=float), np.asarray(z, dtype=float))
        e = self._at(*self._locate(rho, z))
        out = {"p": e["p"], "dp_drho": e["dp"][0], "dp_dz": e["dp"][1], "u_rho": e["u_rho"], "u_z": e["u_z"],
               "du_rho_drho": e["du_rho"][0], "du_rho_dz": e["du_rho"][1], "du_z_drho": e["du_z"][0],
               "du_z_dz": e["du_z"][1], "hoop": e["hoop"]}
        return {k: v.reshape(rho.shape) for k, v in out.items()}

    def _cartesian(self, X, e):
        G = np.stack([np.stack([e["du_rho"][0], e["du_rho"][1]], -1), np.stack([e["du_z"][0], e["du_z"][1]], -1)], -2)
        u, gu, gp = physics3d.cylindrical_to_cartesian(X, e["u_rho"], e["u_z"], G, e["hoop"], grad_p=e["dp"].T)
        return {"p": e["p"], "grad_p": gp, "u": u, "grad_u": gu, "u_rho": e["u_rho"], "u_z": e["u_z"]}

    def _where(self, X):
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[1] != 3:
            raise ValidationError(f"X must have shape (n, 3), got {X.shape}")
        key = hash(X.tobytes())
        if key in self._memo:
            return self._memo[key]
        return self._locate(np.hypot(X[:, 0], X[:, 1]), X[:, 2])

    def eval(self, X) -> dict:
        """p (n,), ∇p (n, 3), u (n, 3), ∇u (n, 3, 3) (∇u[:, i, j] = ∂u_i/∂x_j) and the cylindrical
        components u_ρ, u_z (n,) at Cartesian X (n, 3)."""
        X = np.asarray(X, dtype=float)
        return self._cartesian(X, self._at(*self._where(X)))

    def fields(self, X) -> dict:
        """Every field of :func:`edema_verify.physics3d.derived` at Cartesian X (n, 3)."""
        X = np.asarray(X, dtype=float)
        return self._fields(X, *self._where(X))

    def fields_rz(self, rho, z) -> dict:
        """:meth:`fields` at meridian points (φ = 0)."""
        rho, z = np.broadcast_arrays(np.asarray(rho, dtype=float), np.asarray(z, dtype=float))
        X = np.stack([rho.ravel(), 0 * rho.ravel(), z.ravel()], -1)
        return {k: v.reshape(rho.shape) for k, v in self.fields(X).items()}

    def _fields(self, X, elem, ref):
        s = self.scene
        e = self._cartesian(X, self._at(elem, ref))
        return physics3d.derived(X, e["u"], e["grad_u"], e["p"], s.lam, s.mu, s.kinematics)

    def _fields_ref(self, elem, ref):
        """Fields at reference points of elements, and the Cartesian points (φ = 0)."""
        e = self._at(elem, ref)
        X = np.stack([e["rho"], 0 * e["rho"], e["z"]], -1)
        s = self.scene
        c = self._cartesian(X, e)
        return physics3d.derived(X, c["u"], c["grad_u"], c["p"], s.lam, s.mu, s.kinematics), X

    def probe_points(self, extra=()) -> np.ndarray:
        """Cartesian probe (φ = 0) for comparing answers: per element its six nodes, its centroid
        and three interior points; ``extra`` meridian or Cartesian points are appended."""
        nel = self.mesh.nel
        elem = np.repeat(np.arange(nel), _PROBE_REF.shape[1])
        ref = np.tile(_PROBE_REF, nel)
        e = self._at(elem, ref)
        X = np.stack([e["rho"], 0 * e["rho"], e["z"]], -1)
        self._memo[hash(X.tobytes())] = (elem, ref)
        extra = np.asarray(extra, dtype=float)
        if extra.size:
            extra = extra.reshape(-1, extra.shape[-1])
            if extra.shape[1] == 2:
                extra = np.stack([extra[:, 0], 0 * extra[:, 0], extra[:, 1]], -1)
            X = np.vstack([X, extra])
        return X

    def error_norms(self, exact_rz) -> dict:
        """Per unit solid angle L² norms (½∫ |e|² ρ dρ dz)^{1/2} of the errors in p, u = (u_ρ, u_z)
        and of their gradients (``grad_u`` includes the hoop strain), against ``exact_rz(ρ, z)``
        (a dict with the names of :meth:`eval_rz`), on the solution's own quadrature: the element
        gradients (``grad_p``, ``grad_u``) and the recovered ones (``grad_p_rec``, ``grad_u_rec``)."""
        sy = self.system
        ex = exact_rz(sy.rho, sy.z)
        fp, fu = sy.bp.interpolate(self.xp), sy.bu.interpolate(self.xu)
        pv, pg = np.asarray(fp), np.asarray(fp.grad)
        uv, ug = np.asarray(fu), np.asarray(fu.grad)
        w = 0.5 * np.asarray(sy.bp.dx) * sy.rho
        norm = lambda *sq: float(np.sqrt(np.sum(w * sum(sq))))
        return {"p": norm((pv - ex["p"]) ** 2),
                "u": norm((uv[0] - ex["u_rho"]) ** 2, (uv[1] - ex["u_z"]) ** 2),
                "grad_p": norm((pg[0] - ex["dp_drho"]) ** 2, (pg[1] - ex["dp_dz"]) ** 2),
                "grad_u": norm((ug[0, 0] - ex["du_rho_drho"]) ** 2, (ug[0, 1] - ex["du_rho_dz"]) ** 2,
                               (ug[1, 0] - ex["du_z_drho"]) ** 2, (ug[1, 1] - ex["du_z_dz"]) ** 2,
                               (uv[0] / sy.rho - ex["hoop"]) ** 2),
                **self._recovered_norms(ex, w)}

    def _recovered_norms(self, ex, w):
        R, g, hoop = self._recovery()
        qp = self.system.bp.quadrature[0]
        N, _ = _shape(self.degree, qp[0], qp[1])                           # (nl, nq)
        at = lambda v: np.einsum("lq,...le->...eq", N, v[..., R.element_nodes])
        Gp, Gr, Gz, Hh = at(g["p"]), at(g["u_rho"]), at(g["u_z"]), at(hoop)
        norm = lambda *sq: float(np.sqrt(np.sum(w * sum(sq))))
        return {"grad_p_rec": norm((Gp[0] - ex["dp_drho"]) ** 2, (Gp[1] - ex["dp_dz"]) ** 2),
                "grad_u_rec": norm((Gr[0] - ex["du_rho_drho"]) ** 2, (Gr[1] - ex["du_rho_dz"]) ** 2,
                                   (Gz[0] - ex["du_z_drho"]) ** 2, (Gz[1] - ex["du_z_dz"]) ** 2, (Hh - ex["hoop"]) ** 2)}

    # ---- reported scalars ------------------------------------------------------------
    PERIPHERY = {"max_compressive_stress_r": "compressive_stress_r", "max_compressive_stress_t": "compressive_stress_t",
                 "max_stretch_r": "stretch_r", "max_stretch_t": "stretch_t",
                 "max_compressive_stress": "principal_compressive_stress", "max_stretch": "principal_stretch"}

    def periphery(self) -> dict:
        """Maxima over the healthy tissue (outside every lesion) of the compressive stresses and
        stretches along e_r, e_θ and the principal ones (keys :attr:`PERIPHERY`); where each is
        reached: :meth:`periphery_locations`."""
        return dict(self._periphery()[0])

    def periphery_locations(self) -> dict:
        """Cartesian point (3,) (φ = 0) of each periphery maximum."""
        return {k: v.copy() for k, v in self._periphery()[1].items()}

    def _periphery(self, top=3, rounds=14):
        if "periphery" in self._memo:
            return self._memo["periphery"]
        tissue = np.flatnonzero(self.mesh.region == 0)
        if tissue.size == 0:
            raise ValidationError("the scene has no healthy tissue")
        m = _LATTICE.shape[1]
        elem = np.repeat(tissue, m)
        ref = np.tile(_LATTICE, tissue.size)
        F, _ = self._fields_ref(elem, ref)
        cands = []
        for name, key in self.PERIPHERY.items():
            v = np.asarray(F[key]).reshape(tissue.size, m)
            best = np.max(v, axis=1)
            for e in np.argsort(best)[::-1][:top]:
                j = int(np.argmax(v[e]))
                cands.append([name, key, tissue[e], ref[:, e * m + j].copy(), float(v[e, j])])
        offs = np.array([(i, j) for i in (-2, -1, 0, 1, 2) for j in (-2, -1, 0, 1, 2)], dtype=float).T / 2.0
        vals, locs = polish_maxima(cands, self._fields_ref, offs, step=0.25, shrink=3.0, rounds=rounds)
        self._memo["periphery"] = (vals, locs)
        return vals, locs

    def total_outflow(self) -> float:
        """∫_{r=1} outward Lagrangian flux dS (the whole sphere, 2π restored)."""
        return 4.0 * math.pi * self.outflow()

    def outflow(self) -> float:
        """Outward flux through r = 1 per unit solid angle, (1/4π)∮ −Q·N dS (the radial suite's
        convention, −m̂p′(1) for the sphere). For 0 < Γ̄ < ∞ it is (1/4π)∮ Γ̄ R (p − p_outer) dS, which the
        boundary condition makes equal to it; for Γ̄ = ∞ the consistent (reaction) flux −(1/4π)Σ_i R_p,i
        over the Dirichlet dofs i of p. Both converge at the order of the values or faster (measured at
        d = 0, Γ̄ = ∞, P2: 1.6e-9 at level 3 where the recovered ∮ −∇p·N is 2e-5 off) and make the discrete
        mass balance exact: :meth:`balance`. Γ̄ = 0: no flux. :meth:`gradient_outflow` is the flux from
        the recovered gradients."""
        if "outflow" not in self._memo:
            sy, s = self.system, self.scene
            w = np.asarray(sy.fp.dx)
            if s.gamma == 0.0:
                out = 0.0
            elif math.isfinite(s.gamma):
                _, pf, Rf = sy._robin_state(self.xu, self.xp)
                out = float(0.5 * np.sum(w * sy.rho_f * s.gamma * Rf * (pf - sy.p_out_f)))
            else:
                _, Rp = sy.residual(self.xu, self.xp)
                out = float(-0.5 * np.sum(Rp[sy.Dp]))
            self._memo["outflow"] = out
        return self._memo["outflow"]

    def gradient_outflow(self) -> float:
        """(1/4π)∮ −Q·N dS with Q from the evaluation fields (recovered gradients), r = 1."""
        sy = self.system
        return float(0.5 * np.sum(np.asarray(sy.fp.dx) * sy.rho_f * self._boundary_flux()))

    def _boundary_flux(self):
        """−Q·N at the outer facets' quadrature points, from the evaluation fields (recovered gradients)."""
        sy = self.system
        P = np.vstack([sy.rho_f.ravel(), sy.z_f.ravel()])
        elem, ref = locate(self.mesh, P, curved=self.curved, degree=self.degree)
        e = self._at(elem, ref)
        H = forms.axisym_gradient(e["u_rho"], e["u_z"], e["du_rho"], e["du_z"], np.maximum(e["rho"], 1e-300))
        H[..., 2, 2] = e["hoop"]
        Q = forms.flux(H, forms.axisym_vector(e["dp"][0], e["dp"][1]), self.scene.kinematics)
        N = sy.N_f.reshape(-1, 3)
        return -forms.dot(Q, N).reshape(sy.rho_f.shape)

    def balance(self) -> dict:
        """The capillary inflow (1/4π)∫ (J Lp (Y − p) + q) dV against :meth:`outflow`; ``mismatch``
        relative to the largest possible inflow, as in the radial Solution."""
        sy, s = self.system, self.scene
        H, p, _ = sy.state(self.xu, self.xp)
        src = forms.source(H, p, sy.Lp, s.Y, s.kinematics) + sy.qm
        w = np.asarray(sy.bp.dx)
        J = 1.0 if s.kinematics == "small" else 1.0 + physics3d.det_minus_one(H)
        inflow = float(0.5 * np.sum(w * sy.rho * src))
        scale = float(0.5 * np.sum(w * sy.rho * np.abs(J * sy.Lp * s.Y))) + abs(inflow)
        scale = max(scale, 1e3 * np.finfo(float).tiny)
        out = self.outflow()
        return {"inflow": inflow, "outflow": out, "mismatch": abs(inflow - out) / scale}


class AxisymBackend(Backend):
    """Axisymmetric P2 (``axisym``, curved geometry) or P1 (``axisym-p1``) for lesion scenes on the
    z axis, small and finite strain, steady (module docstring)."""
    serves = frozenset({("small", "steady", "axisymmetric"), ("finite", "steady", "axisymmetric")})
    default_n = 8
    tol_n = 4
    max_level = 5          # P2 level 5 at n = 4: 0.92e6 unknowns (P1: 0.23e6); beyond, --tol fails loudly
    options = {"solver": "linear solver: 'auto' (default: SuperLU up to 15000 unknowns per block, above that "
                         "geometric-multigrid CG), 'direct', 'mg' or 'amg' (pyamg smoothed-aggregation CG)",
               "curved": "quadratic (isoparametric) geometry; default True for P2 (P1 is always straight, P3/P4 "
                         "always carry their own P_k geometry)",
               "xtol": "finite strain: Newton step tolerance", "ftol": "finite strain: Newton backward-error tolerance",
               "maxiter": "finite strain: Newton iteration cap"}

    def __init__(self, degree: int = 2):
        if degree not in (1, 2, 3, 4):
            raise ValidationError(f"axisym degree must be 1, 2, 3 or 4, got {degree}")
        self.degree = degree
        self.name = {1: "axisym-p1", 2: "axisym", 3: "axisym-p3", 4: "axisym-p4"}[degree]
        self.orders = {"L2": degree + 1.0, "H1": float(degree)}
        # the recovered strains converge at about 2.2 (P2) and 1.4–1.6 (P1) in the max norm at the lesion
        # circle (ratios 2.6–2.8 per halving for P1): Richardson at 2 would never call P1 asymptotic.
        # P3, P4 (one lesion a = 0.2, d = 0.3, levels 0–3): every quantity's ratio per halving 10–27
        # (P3) and 13–33 (P4) once asymptotic, so 3.5 and 4 (module docstring, tests/test_axisym_ho.py)
        self.certify_order = {1: 1.5, 2: 2.0, 3: 3.5, 4: 4.5}[degree]
        # P3/P4's certify_order is a measured rate; the asymptotic test checks the theoretical order
        # of their gradients, k (ρ ≥ 2^(k − ½)), e.g. u at ratio 15.9 on P4 level 3 (finite, d = 0)
        self.asymptotic_order = float(degree) if degree > 2 else None
        # P2: the values p, u, f = |X + u| converge at k + 1 = 3 and the outflow (a boundary integral of
        # p, equal to a volume integral by the balance) at 2k = 4, so Richardson trusts their ratios that
        # far (finite strain, a = 0.2, d = 0, 0.3, 0.6: observed 5.7–7.9 and 15.8–16.6 per halving, where
        # the cap of 4 put their estimates at 3–7.4× the true error against axisym-p4)
        self.quantity_orders = {"p": 3.0, "u": 3.0, "f": 3.0, "outflow": 4.0} if degree == 2 else {}
        self.refinement = (4, range(0, 5)) if degree <= 2 else (2, range(0, 4))
        # level-0 cells per lesion radius at its circle (meshing.coarse_mesh); P3/P4: the error sits at
        # the lesion (n = 2 and n = 5 give the same errors at a/3), so a finer circle and a coarse ball
        self.lesion_cells = 3 if degree <= 2 else 4
        self.tolerances = {1: [1e-2, 3e-3], 2: [1e-3, 1e-4, 1e-5], 3: [1e-4, 1e-5], 4: [1e-5, 1e-6]}[degree]
        if degree > 2:
            self.tol_n, self.max_level = 2, 4      # P4 level 4 at n = 2: 1.1e6 unknowns

    @property
    def _crossing_floor(self) -> float:
        return MAX_FLOOR_P2 if self.degree == 2 else MAX_FLOOR_HO

    def _solve_tol(self, scene, tol, times=None, **options):
        """``--tol`` by :func:`edema_verify.certify.certify_steady` on nested levels at
        ``certify_order`` = 2 (module docstring), finite-strain levels warm-started from the level
        below, with one more rule for the periphery maxima: each is estimated at least
        ``MAX_FLOOR`` × |Q_ℓ − Q_{ℓ−1}| (its last difference; P2, P3, P4 only where the last ratio
        exceeds 2^(q+½) or is unknown, at ``MAX_FLOOR_P2`` and ``MAX_FLOOR_HO``). A maximum is a field value at a point
        that moves from level to level, and it converges less regularly than the fields (d = 0,
        Γ̄ = 1, P2: max_stretch_r differences 2.6e-4, 2.6e-4, 3.6e-5, 4.1e-6, then a true error of
        2.5e-6 = 0.61 × the last difference, which Richardson alone put at 2.3e-6: its last ratio, 8.8,
        is above 2^2.5). A predicted pair (two grids: no ratio) floors every maximum (a maximum on a
        ridge, d = 0, converges irregularly: P4 max_stretch errors 1.9e-9, 1.7e-10 at levels 2, 3, then
        3.5e-10, 6.3e-11 on the pair). No estimate is below ``EST_ROUND`` (rounding). When the floor
        exceeds tol the certification reruns at a tighter target (solved levels are reused)."""
        from edema_verify.certify import certify_steady
        from edema_verify.quantities import estimated, probe, relative_differences, steady_quantities, worst
        t0 = time.perf_counter()
        done = {}

        def level(n, lev, guess):
            # grid n is tol_n/n times grid tol_n's size field, so a grid n·2^lev that certify
            # predicts is finer where the error sits (at the lesion circle) by the same factor
            if (n, lev) not in done:
                g = done.get((n, lev - 1), guess) if scene.kinematics == "finite" else None
                done[(n, lev)] = self._solve(scene, n, level=lev, guess=g, base_n=self.tol_n, **options)
            return done[(n, lev)]

        def diff(a, b):
            P = probe(a)
            return relative_differences(steady_quantities(a, P), steady_quantities(b, P))
        target = tol
        for _ in range(6):
            sol = certify_steady(self, scene, target, level, n0=self.tol_n, order=self.richardson_order(),
                                 max_level=self.max_level, quantity_orders=self.quantity_orders, dim=2,
                                 asymptotic_order=self.asymptotic_order)
            n_, l_ = sol.resolution["n"], sol.resolution["level"]
            prev, prev2 = done.get((n_, l_ - 1)), done.get((n_, l_ - 2))
            est = sol.error_estimate
            if prev is not None:
                d = diff(prev, sol)
                r = {}
                if self.degree > 1 and prev2 is not None:
                    d0 = diff(prev2, prev)
                    r = {k: d0[k] / d[k] if d[k] > 0 else math.inf for k in AxisymSolution.PERIPHERY}
                for k in AxisymSolution.PERIPHERY:
                    # P2–P4: a floor only where the last ratio is implausibly fast (> 2^(q+½): a crossing,
                    # the difference says little about the finer error) or unknown, there MAX_FLOOR_P2 (P2)
                    # or MAX_FLOOR_HO (P3/P4) × the last difference; P1 always, MAX_FLOOR
                    if self.degree == 1:
                        est[k] = max(est[k], MAX_FLOOR * d[k])
                    elif r.get(k, math.inf) > 2.0 ** (self.certify_order + 0.5):
                        est[k] = max(est[k], self._crossing_floor * d[k])
            for k in estimated(est):
                est[k] = max(est[k], EST_ROUND)
            est["relative"] = worst(estimated(est))
            if est["relative"] <= tol:
                est["method"] += (f"; periphery maxima at least {MAX_FLOOR:g} x their last difference"
                                  if self.degree == 1 else f"; periphery maxima at least {self._crossing_floor:g} x "
                                  f"their last difference where its ratio exceeds 2^(q+1/2)")
                est["details"]["target"] = target
                sol.setup_time = sum(s.setup_time for s in done.values())
                sol.solve_time = time.perf_counter() - t0 - sol.setup_time
                return sol
            target *= max(0.5 * tol / est["relative"], 0.25)      # a coarse floor must not force a far grid
        raise ConvergenceError(f"{self.name}: the periphery maxima do not certify to {tol:g}")

    def _solve(self, scene, n, level=0, guess=None, solver="auto", curved=None, base_n=None, **newton_opts):
        if scene.regime != "steady":
            raise Unsupported(f"backend {self.name!r} solves steady scenes")
        curved = (self.degree >= 2) if curved is None else bool(curved)
        if curved and self.degree == 1:
            raise ValidationError("curved geometry is for P2; P1 uses straight elements")
        t0 = time.perf_counter()
        mesh = mesh_for(scene, n, level, self.lesion_cells, base_n if base_n is not None and n > base_n else None)
        sysm = MeridianSystem(scene, mesh, self.degree, curved)
        if sysm.N >= PREFETCH_MIN:
            sysm.prefetch_recovery()
        t1 = time.perf_counter()
        try:
            if scene.kinematics == "small":
                xu, xp, info = sysm.solve_small(solver)
                berr = info["backward_error"]
                diag = {"solver": {"p": info["solver_p"], "u": info["solver_u"]}, "backward_error": berr}
                berr, iters, message = max(berr.values()), 1, "linear solves verified by residual"
            else:
                warm = None if guess is None else guess.nodal_values_at(sysm.bp.doflocs)
                xu, xp, info = sysm.solve_finite(lambda sc: MeridianSystem(sc, mesh, self.degree, curved), warm,
                                                 **newton_opts)
                diag = {"newton_step": info["newton_step"], "continuation": info["continuation"],
                        "warm_start": info.get("warm_start", False)}
                berr, iters, message = info["backward_error"], info["iterations"], "Newton converged"
        except BaseException:
            sysm.drop_recovery()
            raise
        t2 = time.perf_counter()
        diag["unknowns"] = int(sysm.N)
        sol = AxisymSolution(scene, self.name, sysm, xu, xp,
                             resolution={"n": n, "level": level, "elements": int(mesh.nel), "degree": self.degree,
                                         "curved": curved, "unknowns": int(sysm.N), "h": 1.0 / (n * 2 ** level)},
                             setup_time=t1 - t0, solve_time=t2 - t1, backward_error=berr, diagnostics=diag,
                             message=message)
        sol.iterations = iters
        return sol
