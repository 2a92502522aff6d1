"""Full 3-D Galerkin backend for lesion scenes on tetrahedra: Lagrange P2 (``fem3d``, curved
isoparametric geometry) or P1 (``fem3d-p1``, straight) for u = (u_x, u_y, u_z) and p, steady,
small and finite strain, any number of spherical or ellipsoidal lesions, or a user's own mesh.

The weak forms are :mod:`~edema_verify.backends.forms`'s (the residual convention of
:mod:`edema_verify.lesions`) with Cartesian gradients, H = ∇u and ∇p at quadrature points:

    R_p(q) = ∫ Q·∇q − (s + q_m) q dV + ∮_{outer} Γ R (p − p_outer) q dS     (Γ = ∞: p = p_outer)
    R_u(v) = ∫ T : ∇v − b·v dV,      u = u_outer on the outer boundary.

The tangent is assembled from the forms' directional derivatives evaluated along the unit
directions (dH = e_c ⊗ e_d, dp = 1, d∇p = e_d): they give the pointwise tangent tensors
∂T/∂H (3×3×3×3), ∂T/∂p, ∂Q/∂H, ∂Q/∂∇p, ∂s/∂H, ∂s/∂p and ∂R/∂H exactly (the derivatives are
linear in the direction), so the physics is written once, in forms.py, and the assembly is a
few batched matrix products per chunk of elements. Scalar dofs are scikit-fem's numbering
(vertices, then edges for P2; :class:`~edema_verify.meshing3d.TetMesh` supplies its
topology); u is interleaved (3 per scalar dof) and its block is a BSR matrix of 3×3 blocks on
the scalar pattern, the form pyamg's smoothed aggregation wants.

Small strain: p does not see u, so the answer is one verified linear solve for p
(−∇²p = Lp (Y − p) + q_m with the Robin or Dirichlet condition) and one for u (Navier with
∇p as the load). Finite strain (neo-Hookean, Eulerian Darcy flow pulled back): damped
Newton on the coupled system from the small-strain answer (or a coarser answer), with load
continuation in (Ȳ, forcing) when the direct attempt fails
(:func:`edema_verify.newton.continuation`); admissible states have J > 0 at every
quadrature point. Up to ``NEWTON_DIRECT`` free unknowns Newton is
:func:`edema_verify.newton.newton` (SuperLU); above it :func:`krylov_newton` (GMRES with a
block pyamg preconditioner, the same acceptance test).

Linear solvers (small strain, per block): SuperLU up to ``AUTO_DIRECT`` unknowns (its fill-in
in 3-D makes it slow beyond), above it conjugate gradients preconditioned by pyamg smoothed
aggregation (elasticity: the six rigid-body modes as near-nullspace, BSR 3×3 blocks;
pressure: SA on the scalar Laplacian-plus-mass); every solve is verified by its normwise
backward error (≤ ``FTOL``), else ConvergenceError.

Post-processing: u and p are the element polynomials; their gradients are *recovered*
(:mod:`~.recovery3d`, built lazily on the first evaluation of an answer): G_h v = Σ_l N_l g_l
with nodal g_l = ∇φ at (dof, region) nodes, φ the weighted least-squares polynomial of degree
k + 1 on a patch of one region's elements (two rings at the outer sphere), and at a lesion
surface the two-sided fit φ = P_{k+1} + χψ̃²m_{k−1} (the fields are C¹ there, the Hessian of p
jumps with Lp), one value per side. The fits reproduce degree k + 1 exactly (tests/test_fem3d_tol.py).
J, strains, stresses, principal values, the periphery maxima and ``eval``/``fields`` use them; the
residual, the assembly and :meth:`Tet3DSolution.error_norms` (default) the element gradients.
``--tol``: Richardson on nested levels (:func:`edema_verify.certify.certify_steady`) at
``certify_order`` = 1.5 (P2; values 2, outflow 4: ``quantity_orders``) and 1 (P1).

Measured (a = 0.2, d = 0.3, Γ̄ = 1, small strain, n = 2; true errors against
:class:`~edema_verify.exact_offcentre.ExactOffCentre`): P2 levels 0–2 (5.5e3–3.2e5 unknowns, level 2
61 s, 1.9 GB peak): recovered strains/stresses fall only 2.4–2.7× per halving (their level-to-level
differences 3.5–7×), because the recovery at lesion-surface vertices converges slowly (recovering
the exact interpolant: ∇u error there 2.5e-3, 1.4e-3, 6.0e-4 against 6.9e-5 … 2.6e-6 at interior
lesion vertices); the periphery maxima are not asymptotic at level 2 (max_compressive_stress ratio
1.5, max_compressive_stress_r true error 1.1e-2 → 8.5e-3), so ``--tol`` 1e-2 stops with
ConvergenceError at ``max_level`` = 2 (level 3 would be 2.5e6 unknowns). P1 levels 0–3 (level 3:
3.2e5 unknowns, 4.9 GB peak): every estimate at order 1 is 3.3–6.4× its true error at level 3 (worst
estimate 7.5e-2, strain_r), but max_compressive_stress and max_compressive_stress_t have erratic
ratios (0.62, 0.11), so tol 1e-1 and 5e-2 are not certified within ``max_level`` = 3 either.
"""
from __future__ import annotations

import math
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from edema_verify import physics3d
from edema_verify.errors import ConvergenceError, Unsupported, ValidationError
from edema_verify.meshing3d import MESH_HINT, REF_VERTS, TetMesh, _outside, locate, mesh_for, p1_tet_shape, \
    p2_tet_shape

from . import forms
from .refsearch import polish_maxima
from edema_verify.newton import verified_linear_step
from .axisym import FTOL, AxisymSolution
from .base import Backend

__all__ = ["Fem3DBackend", "TetSystem", "Tet3DSolution", "solve_spd", "rigid_body_modes", "krylov_newton",
           "AUTO_DIRECT", "NEWTON_DIRECT", "FTOL"]

AUTO_DIRECT = 12_000    # unknowns per block above which "auto" switches to AMG-CG (SuperLU fill-in in 3-D)
NEWTON_DIRECT = 15_000  # free unknowns up to which finite-strain Newton factorises with SuperLU
CHUNK = 4096            # elements per assembly chunk
GEOMETRY_CACHE = 600e6  # bytes of cached element geometry (gradients at quadrature points) per system


def _shape(degree, xi):
    return p2_tet_shape(xi) if degree == 2 else p1_tet_shape(xi)


def _unit_directions(shape):
    """The nine dH = e_c ⊗ e_d as (9, *shape, 3, 3)."""
    E = np.zeros((9,) + tuple(shape) + (3, 3))
    for c in range(3):
        for d in range(3):
            E[3 * c + d, ..., c, d] = 1.0
    return E


# ---- linear solvers -------------------------------------------------------------------
def rigid_body_modes(X):
    """The six rigid-body displacements at points X (n, 3), interleaved as (3n, 6)."""
    n = X.shape[0]
    B = np.zeros((n, 3, 6))
    for a in range(3):
        B[:, a, a] = 1.0
    x, y, z = X[:, 0], X[:, 1], X[:, 2]
    B[:, 0, 3], B[:, 1, 3] = -y, x          # rotation about z
    B[:, 1, 4], B[:, 2, 4] = -z, y          # about x
    B[:, 0, 5], B[:, 2, 5] = z, -x          # about y
    return B.reshape(3 * n, 6)


def _pyamg():
    try:
        import pyamg
    except ImportError:
        raise Unsupported(f"the AMG solver needs pyamg ({MESH_HINT}); use solver='direct'") from None
    return pyamg


def _elasticity_amg(A, B):
    return _pyamg().smoothed_aggregation_solver(A, B=B, strength=("symmetric", {"theta": 0.05}),
                                                coarse_solver="splu", max_coarse=3000)


def solve_spd(A, b, solver="auto", near_null=None, rtol=1e-11, what="system"):
    """x with A x = b for a symmetric positive definite A: SuperLU, or CG preconditioned by pyamg
    smoothed aggregation (``near_null``: the elasticity near-nullspace B; then A is BSR 3×3).
    Returns (x, info) with the solver's name, iterations and times; ConvergenceError when CG does
    not reach ``rtol``."""
    if solver not in ("auto", "direct", "amg"):
        raise ValidationError(f"solver must be 'auto', 'direct' or 'amg', got {solver!r}")
    t0 = time.perf_counter()
    if solver == "direct" or (solver == "auto" and A.shape[0] <= AUTO_DIRECT):
        try:
            lu = spla.splu(sp.csc_matrix(A), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options={"SymmetricMode": True})
        except RuntimeError as exc:
            raise ConvergenceError(f"fem3d: singular {what} ({exc})") from None
        return lu.solve(b), {"solver": "superlu", "time_s": time.perf_counter() - t0}
    ml = _elasticity_amg(A, near_null) if near_null is not None else _pyamg().smoothed_aggregation_solver(A)
    t1 = time.perf_counter()
    it = [0]

    def count(_):
        it[0] += 1
    x, info = spla.cg(A, b, rtol=rtol, atol=0.0, maxiter=1000, M=ml.aspreconditioner(cycle="V"), callback=count)
    nb = max(float(np.linalg.norm(b)), 1e-300)
    res = float(np.linalg.norm(b - A @ x)) / nb
    if info != 0 or not res <= 10 * rtol:
        raise ConvergenceError(f"fem3d: AMG-preconditioned CG on the {what} did not converge (info {info}, "
                               f"{it[0]} iterations, relative residual {res:.2e} > {rtol:g})")
    return x, {"solver": "pyamg-sa-cg", "iterations": it[0], "levels": len(ml.levels), "relative_residual": res,
               "setup_s": t1 - t0, "time_s": time.perf_counter() - t0}


# ---- the discrete system ------------------------------------------------------------------
class TetSystem:
    """Residual and Jacobian blocks of a lesion scene on one tetrahedral mesh (module docstring).
    Unknowns: ``xu`` (3 per scalar dof, interleaved) and ``xp``."""

    #: mesh-only arrays a system built ``like`` another one on the same mesh shares with it
    _SHARED = ("_geom", "_geom_ok", "f_elem", "f_N", "f_dphi", "f_x", "f_n", "f_w", "f_dofs")

    def __init__(self, scene, mesh: TetMesh, degree: int, curved: bool, like: "TetSystem" = None):
        from skfem.quadrature import get_quadrature
        from skfem.refdom import RefTet, RefTri
        self.scene, self.mesh, self.degree, self.curved = scene, mesh, degree, curved
        self.kinematics = scene.kinematics
        nv = mesh.nv
        self.dofs = mesh.t if degree == 1 else np.vstack([mesh.t, nv + mesh.topo.t2e])
        self.nloc = self.dofs.shape[0]
        self.nd = nv if degree == 1 else nv + mesh.ne
        self.nel = mesh.nel
        self.X10 = mesh.nodes() if curved else mesh.straight_nodes()
        self.qX, self.qW = get_quadrature(RefTet, 2 * degree + (1 if degree == 2 else 0))
        self.N, self.dN = _shape(degree, self.qX)                    # (nloc, nq), (nloc, 3, nq)
        self.G, self.dG = p2_tet_shape(self.qX)                       # geometry (10, nq), (10, 3, nq)
        self.nq = self.qX.shape[1]
        if scene.mesh is None:
            lp = np.array([scene.Lp_tissue] + [L.Lp for L in scene.lesions])
        else:
            by_name = dict(scene.regions)
            missing = [nm for i, nm in enumerate(mesh.region_names) if nm not in by_name and np.any(mesh.region == i)]
            if missing:
                raise ValidationError(f"region {missing[0]!r} of the mesh has no Lp in the scene's regions")
            lp = np.array([by_name.get(nm, np.nan) for nm in mesh.region_names])
        self.lp_el = lp[mesh.region]
        mids = mesh.mid if curved else 0.5 * (mesh.p[:, mesh.topo.edges[0]] + mesh.p[:, mesh.topo.edges[1]])
        self.doflocs = np.hstack([mesh.p, mids])[:, :self.nd]
        self._pattern = None
        if like is not None and like.mesh is mesh and (like.degree, like.curved) == (degree, curved):
            for k in self._SHARED:               # element geometry, outer faces, sparsity: the mesh's alone
                setattr(self, k, getattr(like, k))
            self._pattern, self._fpos = like.pattern(), like._fpos
        else:
            self._geom = {}
            self._geom_ok = self.nel * self.nq * (self.nloc * 3 + 4) * 8 <= GEOMETRY_CACHE
            self._setup_boundary(get_quadrature(RefTri, 2 * degree + 1))
        self._setup_dirichlet()

    # ---- geometry ------------------------------------------------------------------
    def chunks(self):
        for a in range(0, self.nel, CHUNK):
            yield slice(a, min(a + CHUNK, self.nel))

    def geometry(self, sl):
        """(x (nc, nq, 3), ∇φ (nc, nq, nloc, 3), w (nc, nq)) on the elements ``sl``."""
        key = (sl.start, sl.stop)
        if key in self._geom:
            return self._geom[key]
        Xe = self.X10[:, :, sl]                                       # (3, 10, nc)
        x = np.einsum("dne,nq->eqd", Xe, self.G)
        D = np.einsum("dne,naq->eqda", Xe, self.dG)                   # ∂x_d/∂ξ_a
        dphi = np.einsum("iaq,eqad->eqid", self.dN, np.linalg.inv(D))
        out = (x, dphi, np.abs(np.linalg.det(D)) * self.qW)
        if self._geom_ok:
            self._geom[key] = out
        return out

    def _setup_boundary(self, rule):
        """Quadrature on the outer faces (as faces of their elements): shape functions and gradients
        there, outward unit normals N = cof(Dx) n̂/|cof(Dx) n̂| and surface weights."""
        e, k = self.mesh.boundary_faces()
        s2, w2 = rule
        self.f_elem = e
        nf, nqf = e.size, w2.size
        self.f_N = np.empty((nf, nqf, self.nloc))
        self.f_dphi = np.empty((nf, nqf, self.nloc, 3))
        self.f_x = np.empty((nf, nqf, 3))
        self.f_n = np.empty((nf, nqf, 3))
        self.f_w = np.empty((nf, nqf))
        for j in range(4):
            sel = np.flatnonzero(k == j)
            if sel.size == 0:
                continue
            a, b, c = REF_VERTS[[v for v in range(4) if v != j]]
            xi = a[:, None] + np.outer(b - a, s2[0]) + np.outer(c - a, s2[1])        # (3, nqf)
            nref = np.cross(b - a, c - a)
            area = np.linalg.norm(nref)
            nref = nref / area
            if np.dot(nref, a - REF_VERTS[j]) < 0:
                nref = -nref
            N, dN = _shape(self.degree, xi)
            G, dG = p2_tet_shape(xi)
            Xe = self.X10[:, :, e[sel]]
            D = np.einsum("dne,naq->eqda", Xe, dG)
            cofn = np.einsum("eqda,a->eqd", physics3d.cofactor(D), nref)
            ln = np.linalg.norm(cofn, axis=-1)
            self.f_x[sel] = np.einsum("dne,nq->eqd", Xe, G)
            self.f_n[sel] = cofn / ln[..., None]
            self.f_w[sel] = ln * area * w2
            self.f_N[sel] = N.T[None]
            self.f_dphi[sel] = np.einsum("iaq,eqad->eqid", dN, np.linalg.inv(D))
        self.f_dofs = self.dofs[:, e]                                 # (nloc, nf)

    def _setup_dirichlet(self):
        s, mesh = self.scene, self.mesh
        fo = s.terms
        f = mesh.facets_tagged(0)
        vert = np.unique(mesh.topo.facets[:, f])
        outer = vert if self.degree == 1 else np.concatenate([vert, mesh.nv + np.unique(mesh.topo.f2e[:, f])])
        self.outer_dofs = outer
        Xo = self.doflocs[:, outer].T
        uo = fo.u_out(Xo) if s.forced else np.zeros(Xo.shape)
        self.Du = (3 * outer[:, None] + np.arange(3)).ravel()
        self.xDu = uo.ravel()
        if math.isinf(s.gamma):
            self.Dp = outer
            self.xDp = fo.p_out(Xo) if s.forced else np.zeros(outer.size)
        else:
            self.Dp, self.xDp = np.zeros(0, dtype=np.int64), np.zeros(0)
        self.Iu = np.setdiff1d(np.arange(3 * self.nd), self.Du)
        self.Ip = np.setdiff1d(np.arange(self.nd), self.Dp)
        self.robin = 0.0 < s.gamma < math.inf
        self.f_pout = fo.p_out(self.f_x) if (s.forced and self.robin) else np.zeros(self.f_w.shape)

    @property
    def N_unknowns(self) -> int:
        return 4 * self.nd

    def lift(self):
        """The zero state with the Dirichlet data in place: (xu, xp)."""
        xu, xp = np.zeros(3 * self.nd), np.zeros(self.nd)
        xu[self.Du], xp[self.Dp] = self.xDu, self.xDp
        return xu, xp

    # ---- states and loads -----------------------------------------------------------------
    @staticmethod
    def _state(xu, xp, dofs, N, dphi):
        """(H, p, ∇p) at quadrature points from element dofs, values N ((nloc, nq) or (nc, nq, nloc))."""
        U = xu.reshape(-1, 3)[dofs]                                   # (nloc, nc, 3)
        P = xp[dofs]                                                  # (nloc, nc)
        H = np.einsum("iea,eqib->eqab", U, dphi)
        p = np.einsum("ie,iq->eq", P, N) if N.ndim == 2 else np.einsum("ie,eqi->eq", P, N)
        return H, p, np.einsum("ie,eqib->eqb", P, dphi)

    def _loads(self, sl, x):
        s = self.scene
        Lp = np.broadcast_to(self.lp_el[sl][:, None], x.shape[:2])
        if not s.forced:
            return Lp, 0.0, None
        return Lp, s.terms.q(x, Lp), s.terms.b(x)

    def admissible(self, xu, xp) -> bool:
        """J > 0 at every quadrature point (finite strain)."""
        if self.kinematics == "small":
            return True
        for sl in self.chunks():
            _, dphi, _ = self.geometry(sl)
            H, _, _ = self._state(xu, xp, self.dofs[:, sl], self.N, dphi)
            if not np.all(1.0 + physics3d.det_minus_one(H) > 0):
                return False
        return True

    # ---- residual -------------------------------------------------------------------------
    def residual(self, xu, xp):
        """(R_u, R_p), the full vectors (Dirichlet rows included)."""
        s, kin = self.scene, self.kinematics
        Ru = np.zeros((self.nd, 3))
        Rp = np.zeros(self.nd)
        for sl in self.chunks():
            x, dphi, w = self.geometry(sl)
            dofs = self.dofs[:, sl]
            H, p, gp = self._state(xu, xp, dofs, self.N, dphi)
            Lp, qm, b = self._loads(sl, x)
            Q = forms.flux(H, gp, kin)
            S = forms.source(H, p, Lp, s.Y, kin) + qm
            T = forms.stress(H, p, s.lam, s.mu, kin)
            ru = np.einsum("eqab,eqib->iea", T * w[..., None, None], dphi)
            if b is not None:
                ru -= np.einsum("eqa,iq->iea", b * w[..., None], self.N)
            rp = np.einsum("eqb,eqib->ie", Q * w[..., None], dphi) - np.einsum("eq,iq->ie", S * w, self.N)
            for a in range(3):
                Ru[:, a] += np.bincount(dofs.ravel(), ru[..., a].ravel(), minlength=self.nd)
            Rp += np.bincount(dofs.ravel(), rp.ravel(), minlength=self.nd)
        if self.robin:
            Hf, pf, _ = self._state(xu, xp, self.f_dofs, self.f_N, self.f_dphi)
            Rf = forms.robin_factor(Hf, self.f_n, kin)
            rp = np.einsum("eq,eqi->ie", s.gamma * Rf * (pf - self.f_pout) * self.f_w, self.f_N)
            Rp += np.bincount(self.f_dofs.ravel(), rp.ravel(), minlength=self.nd)
        return Ru.ravel(), Rp

    # ---- the tangent ------------------------------------------------------------------------
    def pattern(self):
        """The scalar sparsity pattern (CSR indptr, indices), each element entry's position in it
        (nel, nloc, nloc) and the row of every stored entry, built once per system."""
        if self._pattern is None:
            nd, D = self.nd, self.dofs.astype(np.int64)
            keys = (D.T[:, :, None] * nd + D.T[:, None, :]).ravel()
            uniq, pos = np.unique(keys, return_inverse=True)
            rows, cols = uniq // nd, uniq % nd
            indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=nd))])
            self._pattern = (indptr, cols.astype(np.int32), pos.reshape(self.nel, self.nloc, self.nloc),
                             rows.astype(np.int32))
            self._fpos = self._pattern[2][self.f_elem]
        return self._pattern

    def _tangents(self, H, p, gp, Lp):
        """Pointwise tangent tensors from the forms' directional derivatives along unit directions,
        all directions at once on a leading axis (the forms broadcast over leading axes)."""
        s, kin = self.scene, self.kinematics
        shp = H.shape[:-2]
        E = _unit_directions(shp)                                            # (9, ..., 3, 3)
        H1, p1, g1, L1 = H[None], p[None], gp[None], np.broadcast_to(Lp, shp)[None]
        z33, z3, z = np.zeros((1,) + shp + (3, 3)), np.zeros((1,) + shp + (3,)), np.zeros((1,) + shp)
        G = np.broadcast_to(np.eye(3).reshape((3,) + (1,) * len(shp) + (3,)), (3,) + shp + (3,))
        last = lambda a, k: np.moveaxis(np.broadcast_to(a, (k,) + a.shape[1:]), 0, -1)
        at = None if kin == "small" else forms.at_state(H1, E)                  # shared by the E directions
        A = last(forms.dstress(H1, p1, s.lam, s.mu, E, z, kin, at), 9)             # (.., a, b, cd)
        Ap = forms.dstress(H, p, s.lam, s.mu, z33[0], z[0] + 1.0, kin)            # (.., a, b)
        QH = last(forms.dflux(H1, g1, E, z3, kin, at), 9)                          # (.., b, cd)
        Qg = last(forms.dflux(H1, g1, z33, G, kin), 3)                             # (.., b, d)
        sH = last(forms.dsource(H1, p1, L1, s.Y, E, z, kin, at) + z, 9)            # (.., cd)
        sp_ = forms.dsource(H, p, Lp, s.Y, z33[0], z[0] + 1.0, kin) + z[0]
        return A, Ap, QH, Qg, sH, sp_

    def jacobian(self, xu, xp, blocks=("uu", "up", "pu", "pp")):
        """The Jacobian blocks at (xu, xp), full size (rows: test dofs): "uu" as BSR with 3×3 blocks,
        "up" (3nd × nd), "pu" (nd × 3nd), "pp" (nd × nd) as CSR."""
        indptr, indices, pos, rows = self.pattern()
        nnz, nl = indices.size, self.nloc
        want = set(blocks)
        acc = {"uu": np.zeros((nnz, 3, 3)), "up": np.zeros((nnz, 3)), "pu": np.zeros((nnz, 3)), "pp": np.zeros(nnz)}
        for sl in self.chunks():
            x, dphi, w = self.geometry(sl)
            H, p, gp = self._state(xu, xp, self.dofs[:, sl], self.N, dphi)
            Lp, _, _ = self._loads(sl, x)
            A, Ap, QH, Qg, sH, sp_ = self._tangents(H, p, gp, Lp)
            P = pos[sl].ravel()
            nc, nq = w.shape
            dw = dphi * w[..., None, None]                                  # weighted test gradients
            dT = dphi.transpose(0, 1, 3, 2).reshape(nc, nq * 3, nl)         # trial gradients, rows (q, d)
            Nw = self.N.T[None] * w[..., None]                              # weighted test values (nc, nq, nloc)
            if "uu" in want:       # K[e, i a, j c] = Σ_q ∂_b φ_i A_abcd ∂_d φ_j
                X1 = np.matmul(dw, A.transpose(0, 1, 3, 2, 4).reshape(nc, nq, 3, 27))     # (nc, nq, i, a·c·d)
                X1 = X1.reshape(nc, nq, nl, 3, 3, 3).transpose(0, 2, 3, 4, 1, 5).reshape(nc, nl * 9, nq * 3)
                K = np.matmul(X1, dT).reshape(nc, nl, 3, 3, nl).transpose(0, 1, 4, 2, 3)    # (nc, i, j, a, c)
                for a in range(3):
                    for c in range(3):
                        acc["uu"][:, a, c] += np.bincount(P, K[..., a, c].ravel(), minlength=nnz)
            if "up" in want:
                K = np.einsum("eqib,eqab,qj->eija", dw, Ap, self.N.T, optimize=True)
                for a in range(3):
                    acc["up"][:, a] += np.bincount(P, K[..., a].ravel(), minlength=nnz)
            if "pu" in want:
                B = np.einsum("eqib,eqbk->eqik", dw, QH) - Nw[..., None] * sH[:, :, None, :]  # (nc, nq, i, cd)
                K = np.matmul(B.reshape(nc, nq, nl, 3, 3).transpose(0, 2, 3, 1, 4).reshape(nc, nl * 3, nq * 3), dT)
                K = K.reshape(nc, nl, 3, nl).transpose(0, 1, 3, 2)                           # (nc, i, j, c)
                for c in range(3):
                    acc["pu"][:, c] += np.bincount(P, K[..., c].ravel(), minlength=nnz)
            if "pp" in want:
                K = np.einsum("eqib,eqbd,eqjd->eij", dw, Qg, dphi, optimize=True) \
                    - np.einsum("eqi,eq,qj->eij", Nw, sp_, self.N.T, optimize=True)
                acc["pp"] += np.bincount(P, K.ravel(), minlength=nnz)
        if self.robin and ("pp" in want or "pu" in want):
            self._robin_tangent(xu, xp, acc, want, nnz)
        nd = self.nd
        out = {}
        if "uu" in want:
            out["uu"] = sp.bsr_matrix((acc["uu"], indices, indptr), shape=(3 * nd, 3 * nd))
        if "up" in want:
            out["up"] = sp.bsr_matrix((acc["up"][:, :, None], indices, indptr), shape=(3 * nd, nd)).tocsr()
        if "pu" in want:
            out["pu"] = sp.bsr_matrix((acc["pu"][:, None, :], indices, indptr), shape=(nd, 3 * nd)).tocsr()
        if "pp" in want:
            out["pp"] = sp.csr_matrix((acc["pp"], indices, indptr), shape=(nd, nd))
        return out

    def _robin_tangent(self, xu, xp, acc, want, nnz):
        s, kin = self.scene, self.kinematics
        Hf, pf, _ = self._state(xu, xp, self.f_dofs, self.f_N, self.f_dphi)
        Rf = forms.robin_factor(Hf, self.f_n, kin)
        P = self._fpos.ravel()
        Nw = self.f_N * self.f_w[..., None]
        if "pp" in want:
            K = np.einsum("eqi,eq,eqj->eij", Nw, s.gamma * Rf, self.f_N, optimize=True)
            acc["pp"] += np.bincount(P, K.ravel(), minlength=nnz)
        if "pu" in want and kin != "small":
            E = _unit_directions(Hf.shape[:-2])
            dR = np.stack([forms.drobin_factor(Hf, self.f_n, E[k], kin) for k in range(9)], axis=-1)
            K = np.einsum("eqi,eq,eqcd,eqjd->eijc", Nw, s.gamma * (pf - self.f_pout),
                          dR.reshape(dR.shape[:-1] + (3, 3)), self.f_dphi, optimize=True)
            for c in range(3):
                acc["pu"][:, c] += np.bincount(P, K[..., c].ravel(), minlength=nnz)

    # ---- small strain ------------------------------------------------------------------------
    def _dirichlet_bsr(self, K):
        """K_uu with the Dirichlet rows and columns replaced by the identity (symmetric elimination,
        done on the 3×3 blocks, keeping the BSR structure)."""
        indptr, indices, _, rows = self.pattern()
        isD = np.zeros(3 * self.nd, dtype=bool)
        isD[self.Du] = True
        isD = isD.reshape(-1, 3)
        data = K.data.copy()
        data[isD[rows][:, :, None] | isD[indices][:, None, :]] = 0.0
        diag = np.flatnonzero(rows == indices)
        dd = data[diag]
        dd[isD[rows[diag]][:, :, None] & np.eye(3, dtype=bool)[None]] = 1.0
        data[diag] = dd
        return sp.bsr_matrix((data, indices, indptr), shape=K.shape)

    @staticmethod
    def _dirichlet_csr(K, D):
        K = sp.csr_matrix(K, copy=True)
        isD = np.zeros(K.shape[0], dtype=bool)
        isD[D] = True
        r = np.repeat(np.arange(K.shape[0]), np.diff(K.indptr))
        K.data[isD[r] | isD[K.indices]] = 0.0
        return (K + sp.diags(isD.astype(float))).tocsr()

    def solve_small(self, solver="auto"):
        """The small-strain answer: one verified linear solve for p, then one for u. Returns (xu, xp, info)."""
        if self.kinematics != "small":
            raise Unsupported("solve_small is the small-strain answer")
        info = {}
        xu, xp = self.lift()
        _, Rp0 = self.residual(xu, xp)
        Kpp = self.jacobian(xu, xp, blocks=("pp",))["pp"]
        rhs = -Rp0
        rhs[self.Dp] = 0.0
        dp, info["p"] = solve_spd(self._dirichlet_csr(Kpp, self.Dp), rhs, solver, what="pressure block")
        xp = xp + dp
        Ru0, _ = self.residual(xu, xp)
        Kuu = self.jacobian(xu, xp, blocks=("uu",))["uu"]
        rhs = -Ru0
        rhs[self.Du] = 0.0
        du, info["u"] = solve_spd(self._dirichlet_bsr(Kuu), rhs, solver, near_null=rigid_body_modes(self.doflocs.T),
                                  what="elasticity block")
        xu = xu + du
        Ru, Rp = self.residual(xu, xp)
        berr = {}
        for k, (R, R0, K, x, I) in {"p": (Rp, Rp0, Kpp, xp, self.Ip), "u": (Ru, Ru0, Kuu, xu, self.Iu)}.items():
            berr[k] = verified_linear_step(R, R0, K, x, I, FTOL, f"fem3d: the {k} solve ({info[k]['solver']})")
        info["backward_error"] = berr
        return xu, xp, info

    # ---- finite strain: the free unknowns ---------------------------------------------------------
    def free(self, xu, xp):
        return np.concatenate([xu[self.Iu], xp[self.Ip]])

    def full(self, z):
        xu, xp = self.lift()
        nu = self.Iu.size
        xu[self.Iu], xp[self.Ip] = z[:nu], z[nu:]
        return xu, xp

    def F(self, z):
        """The residual on the free unknowns."""
        Ru, Rp = self.residual(*self.full(z))
        return np.concatenate([Ru[self.Iu], Rp[self.Ip]])

    def blocks_free(self, z):
        """The Jacobian blocks restricted to the free unknowns (CSR)."""
        K = self.jacobian(*self.full(z))
        Iu, Ip = self.Iu, self.Ip
        return (K["uu"].tocsr()[Iu][:, Iu], K["up"][Iu][:, Ip], K["pu"][Ip][:, Iu], K["pp"][Ip][:, Ip])

    def J(self, z):
        """The Jacobian on the free unknowns (CSR)."""
        uu, up, pu, pp = self.blocks_free(z)
        return sp.bmat([[uu, up], [pu, pp]], format="csr")

    def ok(self, z):
        return self.admissible(*self.full(z))


# ---- Newton with a Krylov linear solver (large finite-strain systems) -------------------------
def krylov_newton(st: TetSystem, z0, *, F0, xtol=1e-10, ftol=1e-11, maxiter=25, lam_min=1.0 / 64):
    """Damped Newton on the free unknowns z of ``st``, each correction from GMRES preconditioned by
    the block upper-triangular [[K_uu, K_up], [0, K_pp]] whose diagonal blocks are applied by one
    pyamg smoothed-aggregation V-cycle each (K_uu with the rigid-body near-nullspace). The
    convergence test is :func:`edema_verify.newton.newton`'s (full step ≤ xtol (1 + ‖z‖∞) and
    normwise backward error ≤ ftol, or ≤ 1e3 ftol once the step is at xtol); a correction is used
    only when GMRES reached a relative residual ≤ 1e-9 (else ConvergenceError); damping halves the
    step until ‖F‖∞ decreases by (1 − λ/4) at an admissible state."""
    from edema_verify.newton import NewtonResult
    pyamg = _pyamg()
    z = np.array(z0, dtype=float)
    nu = st.Iu.size
    load = float(np.max(np.abs(F0))) if F0.size else 0.0
    Fz = st.F(z)
    history = []
    B = rigid_body_modes(st.doflocs.T)[st.Iu]
    for it in range(1, maxiter + 1):
        uu, up, pu, pp = st.blocks_free(z)
        A = sp.bmat([[uu, up], [pu, pp]], format="csr")
        mu_ = _elasticity_amg(sp.bsr_matrix(uu, blocksize=(3, 3)), B)
        mp_ = pyamg.smoothed_aggregation_solver(pp)

        def prec(r):
            yp = mp_.solve(r[nu:], tol=1e-30, maxiter=1, cycle="V")
            yu = mu_.solve(r[:nu] - up @ yp, tol=1e-30, maxiter=1, cycle="V")
            return np.concatenate([yu, yp])
        rhs = -Fz
        dz, info = spla.gmres(A, rhs, M=spla.LinearOperator(A.shape, matvec=prec), rtol=1e-11, atol=0.0,
                              restart=80, maxiter=20)
        lin = float(np.linalg.norm(A @ dz - rhs)) / max(float(np.linalg.norm(rhs)), 1e-300)
        if not (np.all(np.isfinite(dz)) and lin <= 1e-9):
            raise ConvergenceError(f"fem3d Newton-Krylov: GMRES did not converge at iteration {it} "
                                   f"(relative residual {lin:.2e}, info {info})")
        norm_A = float(abs(A).sum(axis=1).max())
        nz = float(np.max(np.abs(z))) if z.size else 0.0
        scale = norm_A * nz + load
        berr = float(np.max(np.abs(Fz))) / scale if scale > 0 else 0.0
        step = float(np.max(np.abs(dz))) / (1.0 + nz)
        history.append((berr, step))
        if (step <= xtol and berr <= 1e3 * ftol) or (berr <= 1e2 * np.finfo(float).eps and step <= 1e-6):
            return NewtonResult(z + dz, it, berr, step, history)
        lam, f0 = 1.0, float(np.max(np.abs(Fz)))
        while True:
            zn = z + lam * dz
            if st.ok(zn):
                Fn = st.F(zn)
                if np.all(np.isfinite(Fn)) and float(np.max(np.abs(Fn))) <= (1.0 - lam / 4.0) * f0:
                    break
            lam *= 0.5
            if lam < lam_min:
                raise ConvergenceError(f"fem3d Newton-Krylov: damping failed at iteration {it}; last backward "
                                       f"error {berr:.3e}, step {step:.3e}")
        z, Fz = zn, Fn
    raise ConvergenceError(f"fem3d Newton-Krylov: no convergence in {maxiter} iterations; last backward error "
                           f"{history[-1][0]:.3e}, step {history[-1][1]:.3e}")


# ---- the answer -----------------------------------------------------------------------
#: probe points per element: the centroid and four interior points (barycentric 0.7/0.1), not the nodes,
#: where gradients are two-valued and the located element would be an arbitrary neighbour
_PROBE_REF = np.array([[0.1, 0.7, 0.1, 0.1, 0.25], [0.1, 0.1, 0.7, 0.1, 0.25], [0.1, 0.1, 0.1, 0.7, 0.25]])
_LATTICE = np.array([(i / 3.0, j / 3.0, k / 3.0) for i in range(4) for j in range(4 - i)
                     for k in range(4 - i - j)]).T                            # 20 points per tetrahedron


class Tet3DSolution:
    """A verified 3-D answer (only a verified solve returns one).

    Evaluation at Cartesian points X (k, 3): :meth:`eval` (p, ∇p, u, ∇u) and :meth:`fields` (every
    field of :func:`edema_verify.physics3d.derived`), from the element polynomials and the recovered
    gradients (``recovered = False``: the element gradients). Reported integrals are per unit solid angle (total/4π), the radial convention."""
    success = True
    converged = True
    PERIPHERY = AxisymSolution.PERIPHERY      # one list of the lesion scenes' healthy-tissue maxima

    def __init__(self, scene, backend, system: TetSystem, xu, xp, *, resolution, setup_time, solve_time,
                 backward_error, iterations=1, diagnostics=None, message="linear solves verified by residual"):
        self.scene, self.backend, self.system = scene, backend, system
        self.mesh, self.degree, self.curved = system.mesh, system.degree, system.curved
        self.xu, self.xp = xu, xp
        self.resolution, self.setup_time, self.solve_time = resolution, setup_time, solve_time
        self.backward_error, self.iterations = backward_error, iterations
        self.diagnostics, self.message = diagnostics or {}, message
        self.error_estimate = None
        self._memo = {}
        self.recovered = True
        self._rec = None

    @property
    def wall_time(self) -> float:
        return self.setup_time + self.solve_time

    # ---- evaluation ------------------------------------------------------------------
    def _at(self, elem, ref, recovered=None):
        """x, p, ∇p, u, ∇u at reference points ref (3, k) of elements elem (k,); the gradients recovered
        (:mod:`~.recovery3d`) unless ``recovered`` (default :attr:`recovered`) is False: then the
        element gradients."""
        sy = self.system
        N, dN = _shape(self.degree, ref)                                   # (nl, k), (nl, 3, k)
        G, dG = p2_tet_shape(ref)
        Xe = sy.X10[:, :, elem]                                            # (3, 10, k)
        dofs = sy.dofs[:, elem]                                            # (nl, k)
        P = self.xp[dofs]
        U = self.xu.reshape(-1, 3)[dofs]                                   # (nl, k, 3)
        out = {"x": np.einsum("dnk,nk->kd", Xe, G), "p": np.einsum("ik,ik->k", P, N),
               "u": np.einsum("ika,ik->ka", U, N)}
        if self.recovered if recovered is None else recovered:
            R, g = self._recovery()
            Gk = g[R.element_nodes[:, elem]]                               # (nl, k, 3 (d), 4 (p, u_x, u_y, u_z))
            Gk = np.einsum("ikdf,ik->kfd", Gk, N)                          # (k, 4, 3)
            out["grad_p"], out["grad_u"] = Gk[:, 0], Gk[:, 1:]
            return out
        D = np.einsum("dnk,nak->kda", Xe, dG)
        dphi = np.einsum("iak,kad->kid", dN, np.linalg.inv(D))            # (k, nl, 3)
        out["grad_p"] = np.einsum("ik,kid->kd", P, dphi)
        out["grad_u"] = np.einsum("ika,kid->kad", U, dphi)
        return out

    def _recovery(self):
        """(TetRecovery of the mesh, recovered nodal gradients (nrec, 3, 4) of p, u_x, u_y, u_z), built
        on first use (the recovery on the system: it depends on the mesh alone)."""
        if self._rec is None:
            sy = self.system
            R = sy.__dict__.get("_tet_recovery")
            if R is None:
                from .recovery3d import TetRecovery
                m = sy.mesh
                bnd = np.unique(m.topo.facets[:, m.topo.f2t[1] < 0])
                # lesion surfaces (facet tag i + 1 = region i + 1): two-sided fits at their vertices
                surf = {s: (np.unique(m.topo.facets[:, m.facets_tagged(s)]), e.centre, e.axes)
                        for s, e in m.surfaces.items() if s > 0}
                R = sy._tet_recovery = TetRecovery(sy.dofs, sy.doflocs, m.region, sy.degree, bnd, surf)
            vals = np.column_stack([self.xp, self.xu.reshape(-1, 3)])
            self._rec = (R, R.nodal(vals))
        return self._rec

    def _where(self, X):
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[1] != 3:
            raise ValidationError(f"X must have shape (n, 3), got {X.shape}")
        key = hash(X.tobytes())
        if key in self._memo:
            return self._memo[key]
        if self.scene.mesh is None and X.size and float(np.max(np.linalg.norm(X, axis=1))) > 1.0 + 1e-9:
            raise ValidationError(f"points must lie in the closed unit ball, got |X| = "
                                  f"{float(np.max(np.linalg.norm(X, axis=1))):.12g}")
        elem, ref = locate(self.mesh, X, curved=self.curved)
        if self.scene.mesh is not None and X.size:      # a user mesh: no extrapolation beyond its elements
            out = _outside(ref.T)
            if float(np.max(out)) > 1e-8:
                i = int(np.argmax(out))
                raise ValidationError(f"point {tuple(float(v) for v in X[i])} lies outside the mesh "
                                      f"{self.scene.mesh!r}")
        return elem, ref

    def eval(self, X) -> dict:
        """p (n,), ∇p (n, 3), u (n, 3) and ∇u (n, 3, 3) (∇u[:, i, j] = ∂u_i/∂x_j) at Cartesian X (n, 3)."""
        e = self._at(*self._where(X))
        e.pop("x")
        return e

    def fields(self, X) -> dict:
        """Every field of :func:`edema_verify.physics3d.derived` at Cartesian X (n, 3)."""
        X = np.asarray(X, dtype=float)
        return self._derived(X, self._at(*self._where(X)))

    def _derived(self, X, e):
        s = self.scene
        return physics3d.derived(X, e["u"], e["grad_u"], e["p"], s.lam, s.mu, s.kinematics)

    def _fields_ref(self, elem, ref):
        e = self._at(elem, ref)
        return self._derived(e["x"], e), e["x"]

    def probe_points(self, extra=()) -> np.ndarray:
        """Cartesian probe for comparing answers: per element its centroid and four interior points
        (:data:`_PROBE_REF`); ``extra`` points (k, 3) are appended."""
        nel = self.mesh.nel
        elem = np.repeat(np.arange(nel), _PROBE_REF.shape[1])
        ref = np.tile(_PROBE_REF, nel)
        N, _ = p2_tet_shape(ref)
        X = np.einsum("dnk,nk->kd", self.system.X10[:, :, elem], N)
        self._memo[hash(X.tobytes())] = (elem, ref)
        extra = np.asarray(extra, dtype=float)
        if extra.size:
            X = np.vstack([X, extra.reshape(-1, 3)])
        return X

    def error_norms(self, exact, order=None, recovered=False) -> dict:
        """L² norms over the discrete domain of the errors in p, u, ∇p, ∇u against
        ``exact(X) -> {"p", "u", "grad_p", "grad_u"}`` (Cartesian, X (k, 3)), by quadrature of order
        2k + 2 on the element maps (whole-domain norms, not per solid angle); ∇p, ∇u are the element
        gradients (the Galerkin answer's own H¹ error) unless ``recovered``."""
        from skfem.quadrature import get_quadrature
        from skfem.refdom import RefTet
        qX, qW = get_quadrature(RefTet, order or 2 * self.degree + 2)
        sq = {"p": 0.0, "u": 0.0, "grad_p": 0.0, "grad_u": 0.0}
        nq = qW.size
        for a in range(0, self.mesh.nel, CHUNK):
            el = np.arange(a, min(a + CHUNK, self.mesh.nel))
            elem, ref = np.repeat(el, nq), np.tile(qX, el.size)
            e = self._at(elem, ref, recovered=recovered)
            _, dG = p2_tet_shape(ref)
            w = np.abs(np.linalg.det(np.einsum("dnk,nak->kda", self.system.X10[:, :, elem], dG))) * np.tile(qW, el.size)
            ex = exact(e["x"])
            for k in sq:
                d = (np.asarray(e[k]) - np.asarray(ex[k])).reshape(w.size, -1)
                sq[k] += float(np.sum(w * np.sum(d * d, axis=1)))
        return {k: math.sqrt(v) for k, v in sq.items()}

    # ---- reported scalars -----------------------------------------------------------------
    def periphery(self) -> dict:
        """Maxima over the healthy tissue (region 0: outside every lesion) of the compressive stresses
        and stretches along e_r, e_θ and the principal ones (keys :attr:`PERIPHERY`); where each is
        reached: :meth:`periphery_locations`."""
        return dict(self._periphery()[0])

    def periphery_locations(self) -> dict:
        """Cartesian point (3,) of each periphery maximum."""
        return {k: v.copy() for k, v in self._periphery()[1].items()}

    def healthy_maxima(self) -> dict:
        """{name: {"value", "at"}}: the periphery maxima with their locations (for reports)."""
        v, loc = self._periphery()
        return {k: {"value": v[k], "at": loc[k].tolist()} for k in v}

    def _periphery(self, top=3, rounds=10):
        """Every tissue element sampled on a 20-point lattice; the ``top`` best elements per quantity
        refined by a shrinking pattern search in reference coordinates."""
        if "periphery" in self._memo:
            return self._memo["periphery"]
        tissue = np.flatnonzero(self.mesh.region == 0)
        if tissue.size == 0:
            raise ValidationError("the scene has no healthy tissue (region 0)")
        m = _LATTICE.shape[1]
        cands = {name: [] for name in self.PERIPHERY}
        for a in range(0, tissue.size, 2048):
            el = tissue[a:a + 2048]
            F, _ = self._fields_ref(np.repeat(el, m), np.tile(_LATTICE, el.size))
            for name, key in self.PERIPHERY.items():
                v = np.asarray(F[key]).reshape(el.size, m)
                best = np.max(v, axis=1)
                for j in np.argsort(best)[::-1][:top]:
                    i = int(np.argmax(v[j]))
                    cands[name].append([key, int(el[j]), _LATTICE[:, i].copy(), float(v[j, i])])
        flat = []
        for name, lst in cands.items():
            lst.sort(key=lambda c: -c[3])
            flat += [[name] + c for c in lst[:top]]
        offs = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)], dtype=float).T
        vals, locs = polish_maxima(flat, self._fields_ref, offs, step=1.0 / 6.0, shrink=2.5, rounds=rounds)
        self._memo["periphery"] = (vals, locs)
        return vals, locs

    def outflow(self) -> float:
        """Outward flux through the outer boundary per unit solid angle, (1/4π)∮ −Q·N dS, by the
        convention of :meth:`AxisymSolution.outflow <edema_verify.backends.axisym.AxisymSolution.outflow>`:
        for 0 < Γ̄ < ∞ it is (1/4π)∮ Γ̄ R (p − p_outer) dS, which the boundary condition makes equal to
        it; for Γ̄ = ∞ the consistent (reaction) flux −(1/4π)Σ_i R_p,i over the Dirichlet dofs i of p;
        Γ̄ = 0: no flux. Both converge at the order of the values and make the discrete mass balance
        exact (:meth:`balance`); :meth:`gradient_outflow` is the flux from the element gradients."""
        if "outflow" not in self._memo:
            sy, s = self.system, self.scene
            if s.gamma == 0.0:
                out = 0.0
            elif math.isfinite(s.gamma):
                H, p, _ = sy._state(self.xu, self.xp, sy.f_dofs, sy.f_N, sy.f_dphi)
                flux = s.gamma * forms.robin_factor(H, sy.f_n, s.kinematics) * (p - sy.f_pout)
                out = float(np.sum(sy.f_w * flux) / (4.0 * math.pi))
            else:
                _, Rp = sy.residual(self.xu, self.xp)
                out = float(-np.sum(Rp[sy.Dp]) / (4.0 * math.pi))
            self._memo["outflow"] = out
        return self._memo["outflow"]

    def gradient_outflow(self) -> float:
        """(1/4π)∮ −Q·N dS with Q from the element gradients at the outer faces' quadrature points."""
        sy, s = self.system, self.scene
        H, _, gp = sy._state(self.xu, self.xp, sy.f_dofs, sy.f_N, sy.f_dphi)
        return float(np.sum(sy.f_w * -forms.dot(forms.flux(H, gp, s.kinematics), sy.f_n)) / (4.0 * math.pi))

    def total_outflow(self) -> float:
        return 4.0 * math.pi * self.outflow()

    def balance(self) -> dict:
        """The capillary inflow (1/4π)∫ (J Lp (Y − p) + q) dV against :meth:`outflow`; ``mismatch``
        relative to the largest possible inflow, as in the radial Solution."""
        sy, s = self.system, self.scene
        inflow, scale = 0.0, 0.0
        for sl in sy.chunks():
            x, dphi, w = sy.geometry(sl)
            H, p, gp = sy._state(self.xu, self.xp, sy.dofs[:, sl], sy.N, dphi)
            Lp, qm, _ = sy._loads(sl, x)
            src = forms.source(H, p, Lp, s.Y, s.kinematics) + qm
            J = 1.0 if s.kinematics == "small" else 1.0 + physics3d.det_minus_one(H)
            inflow += float(np.sum(w * src))
            scale += float(np.sum(w * np.abs(J * Lp * s.Y)))
        inflow /= 4.0 * math.pi
        scale = max(scale / (4.0 * math.pi) + abs(inflow), 1e3 * np.finfo(float).tiny)
        out = self.outflow()
        return {"inflow": inflow, "outflow": out, "mismatch": abs(inflow - out) / scale}

    def write_vtu(self, path) -> str:
        """ParaView output (:func:`edema_verify.vtkout.write_vtu`)."""
        from edema_verify.vtkout import write_vtu
        return write_vtu(self, path)


# ---- the backend ------------------------------------------------------------------------
class Fem3DBackend(Backend):
    """Tetrahedral P2 (``fem3d``, curved geometry) or P1 (``fem3d-p1``) for lesion scenes, steady,
    small and finite strain, in 3-D and (as a cross-check) axisymmetric geometry (module docstring)."""
    serves = frozenset({("small", "steady", "3d"), ("finite", "steady", "3d"),
                        ("small", "steady", "axisymmetric"), ("finite", "steady", "axisymmetric")})
    default_n = 2
    tol_n = 2
    options = {"solver": "linear solver: 'auto' (default: SuperLU, pyamg-CG above 1.2e4 unknowns per block; finite "
                         "strain: SuperLU in Newton up to 1.5e4 free unknowns, GMRES with block pyamg-SA above), "
                         "'direct' or 'amg'",
               "curved": "quadratic (isoparametric) geometry; default True for P2 (P1 is always straight)"}

    def __init__(self, degree: int = 2):
        if degree not in (1, 2):
            raise ValidationError(f"fem3d degree must be 1 or 2, got {degree}")
        self.degree = degree
        self.name = "fem3d" if degree == 2 else "fem3d-p1"
        self.orders = {"L2": degree + 1.0, "H1": float(degree)}
        # recovered gradients (module docstring), measured on the off-centre scene a = 0.2, d = 0.3, n = 2:
        # P2 true errors of the derived fields fall 2.4-2.7x per halving (levels 1 -> 2: order 1.3-1.4),
        # values 4.7-5.8x, outflow 17x; P1 derived fields and values 2.6-3.5x (levels 2 -> 3)
        self.certify_order = 1.5 if degree == 2 else 1.0
        self.quantity_orders = {"p": 2.0, "u": 2.0, "f": 2.0, "outflow": 4.0} if degree == 2 else {}
        self.refinement = (1, range(0, 3))
        self.max_level = 2 if degree == 2 else 3         # a P2 level 3 of the coarsest ball is ~2e6 unknowns
        self.tolerances = [3e-2, 1e-2] if degree == 2 else [1e-1, 5e-2]

    def _solve(self, scene, n, level=0, guess=None, solver="auto", curved=None):
        if scene.regime != "steady":
            raise Unsupported(f"backend {self.name!r} solves steady scenes")
        t0 = time.perf_counter()
        mesh = mesh_for(scene, n, level)
        return self.solve_on(scene, mesh, guess=guess, solver=solver, curved=curved, n=n, level=level, t0=t0)

    def solve_on(self, scene, mesh: TetMesh, guess=None, solver="auto", curved=None, n=None, level=0, t0=None):
        """The verified answer of ``scene`` on a given (checked) mesh: the Lp̄ of every element comes
        from its region (tissue, lesion i, or the scene's named regions)."""
        curved = (self.degree == 2 and mesh.curved) if curved is None else bool(curved)
        if curved and self.degree == 1:
            raise ValidationError("curved geometry is for P2; P1 uses straight elements")
        t0 = time.perf_counter() if t0 is None else t0
        sysm = TetSystem(scene, mesh, self.degree, curved)
        t1 = time.perf_counter()
        res = {"n": n if n is not None else mesh.n, "level": level, "elements": int(mesh.nel),
               "degree": self.degree, "curved": curved, "unknowns": int(sysm.N_unknowns),
               "h": float((mesh.volumes().sum() / mesh.nel) ** (1.0 / 3.0))}
        if scene.kinematics == "small":
            xu, xp, info = sysm.solve_small(solver)
            berr, its = max(info["backward_error"].values()), 1
            diag = {"linear": {k: info[k] for k in ("p", "u")}, "backward_error": info["backward_error"]}
        else:
            xu, xp, its, berr, diag = self._finite(scene, sysm, guess, solver)
        t2 = time.perf_counter()
        diag["unknowns"] = int(sysm.N_unknowns)
        return Tet3DSolution(scene, self.name, sysm, xu, xp, resolution=res, setup_time=t1 - t0,
                             solve_time=t2 - t1, backward_error=berr, iterations=its, diagnostics=diag,
                             message="Newton converged" if scene.kinematics == "finite" else
                             "linear solves verified by residual")

    def _finite(self, scene, sysm, guess, solver):
        """Newton from a coarser answer (interpolated) or the small-strain answer; load continuation
        when both fail."""
        from edema_verify.newton import continuation, newton
        small = TetSystem(scene.replace(kinematics="small"), sysm.mesh, self.degree, sysm.curved, like=sysm)
        xu0, xp0, _ = small.solve_small(solver)
        starts = []
        if isinstance(guess, Tet3DSolution):
            e = guess._at(*guess._where(sysm.doflocs.T), recovered=False)     # values only: no recovery
            starts.append(("coarser answer", sysm.free(e["u"].ravel(), e["p"])))
        starts.append(("small-strain answer", sysm.free(xu0, xp0)))
        F0 = sysm.F(np.zeros(sysm.Iu.size + sysm.Ip.size))
        direct = solver == "direct" or (solver == "auto" and sysm.Iu.size + sysm.Ip.size <= NEWTON_DIRECT)

        def newton_on(st, z, F0):
            if direct:
                return newton(st.F, st.J, z, admissible=st.ok, F0=F0, maxiter=25)
            return krylov_newton(st, z, F0=F0)
        diag = {"continuation": None, "linear": "superlu" if direct else "gmres + block pyamg-sa"}
        errors = []
        for name, z0 in starts:
            try:
                r = newton_on(sysm, z0, F0)
                diag["start"] = name
                xu, xp = sysm.full(r.x)
                return xu, xp, r.iterations, r.residual, diag
            except ConvergenceError as exc:
                errors.append(f"{name}: {exc}")

        def at(theta, guess_z):
            st = sysm if theta == 1.0 else TetSystem(scene.loaded(theta), sysm.mesh, self.degree, sysm.curved,
                                                          like=sysm)
            return newton_on(st, guess_z, F0)
        try:
            r, thetas = continuation(at, sysm.free(xu0, xp0))
        except ConvergenceError as exc:
            raise ConvergenceError(f"fem3d finite strain: {'; '.join(errors)}; {exc}") from None
        diag["continuation"], diag["start"] = thetas, "load continuation"
        xu, xp = sysm.full(r.x)
        return xu, xp, r.iterations, r.residual, diag
