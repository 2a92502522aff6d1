"""Polynomial-preserving gradient recovery on tetrahedral meshes, per region (3-D PPR).

For a Lagrange P_k field (k = 1, 2) with nodal values v on a :class:`~edema_verify.meshing3d.TetMesh`,
the recovered gradient G_h v is a continuous P_k field *per region* (tissue, each lesion):

* recovery nodes are (dof, region) pairs: a dof on a lesion surface has one recovered gradient
  per side, since ∇p and ∇u jump there (Lp jumps);
* for every vertex x_v of region r, the polynomial φ of degree k + 1 (10 or 20 monomials in the
  offsets scaled by the patch radius h_v) fits by weighted least squares the nodal values of the
  nodes of region r's elements in one ring around x_v (the 2-D module's batched fits,
  :func:`~edema_verify.backends.recovery.fit_patches`, Gaussian weights). Patches never mix
  regions (but for the two-sided lesion-surface fits below); a vertex on
  the outer sphere or on a region interface (its patch is one-sided), or whose ring has fewer
  than ``ncoef + 6`` nodes, uses two rings; an ill-conditioned fit one more ring.
  G_h v(x_v) = ∇φ(x_v);
* P2 edge nodes: the mean of the two end vertices' ∇φ at the edge node.

The fit reproduces every polynomial of degree k + 1 on a region exactly (P1: quadratics, P2:
cubics; checked to rounding in tests/test_fem3d_tol.py), so at the nodes G_h of the interpolant
of a smooth field is exact to O(h^(k+1)). The map is linear; it is kept as the patches' fit
matrices and the targets' monomial gradients (a sparse matrix per target and patch node would be
~3e7 entries for P2 at 3e5 unknowns) and applied to all fields at once (:meth:`TetRecovery.nodal`).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from edema_verify.meshing3d import EDGES

from .recovery import fit_patches, layout

__all__ = ["TetRecovery", "powers3", "monomials3", "grad_monomials3"]

MIN_EXTRA = 6            # a patch needs at least ncoef + MIN_EXTRA nodes at its ring level


def powers3(k):
    """Exponents (a, b, c) of the monomials x^a y^b z^c of total degree ≤ k."""
    return np.array([(a, b, n - a - b) for n in range(k + 1) for a in range(n, -1, -1) for b in range(n - a, -1, -1)])


def _tables(X, k):
    """Powers X^0 … X^k of the coordinates X (..., 3): shape (..., 3, k + 1)."""
    T = np.ones(X.shape + (k + 1,))
    for j in range(1, k + 1):
        T[..., j] = T[..., j - 1] * X
    return T


def monomials3(X, powers):
    """The monomials at points X (..., 3): (..., ncoef)."""
    T = _tables(X, int(powers.max()))
    return T[..., 0, powers[:, 0]] * T[..., 1, powers[:, 1]] * T[..., 2, powers[:, 2]]


def grad_monomials3(X, powers):
    """Their gradients: (..., 3, ncoef)."""
    T = _tables(X, int(powers.max()))
    v = [T[..., d, powers[:, d]] for d in range(3)]
    dv = [powers[:, d] * T[..., d, np.maximum(powers[:, d] - 1, 0)] for d in range(3)]
    return np.stack([dv[0] * v[1] * v[2], v[0] * dv[1] * v[2], v[0] * v[1] * dv[2]], axis=-2)


class TetRecovery:
    """Recovered gradients (module docstring) of P_k fields with element dofs ``dofs`` (nloc, nel;
    vertices first, then the six edges in :data:`~edema_verify.meshing3d.EDGES` order for P2) at
    dof positions ``X`` (3, nd), element regions ``region`` (nel,) and outer-boundary vertices
    ``boundary`` (indices). :meth:`nodal` gives the gradients at every recovery node;
    ``element_nodes`` (nloc, nel) indexes them per element, so the recovered gradient in element e
    is Σ_l N_l · nodal[element_nodes[l, e]] with the element's own shape functions N_l."""

    def __init__(self, dofs, X, region, degree: int, boundary, surfaces=None):
        dofs, X, region = np.asarray(dofs), np.asarray(X, dtype=float), np.asarray(region)
        surfaces = surfaces or {}
        nd, nel = X.shape[1], dofs.shape[1]
        nreg = layout(self, dofs, region, nd, degree, powers3)
        nc = len(self.powers)
        vert = dofs[:4]
        V = sp.csr_matrix((np.ones(4 * nel), (np.repeat(np.arange(nel), 4), vert.T.ravel())), shape=(nel, nd))
        B = sp.csr_matrix((np.ones(dofs.size), (np.repeat(np.arange(nel), dofs.shape[0]), dofs.T.ravel())),
                          shape=(nel, nd))
        # a vertex whose elements lie in more than one region is on an interface
        lo = np.full(nd, nreg)
        hi = np.full(nd, -1)
        np.minimum.at(lo, vert.ravel(), np.tile(region, 4))
        np.maximum.at(hi, vert.ravel(), np.tile(region, 4))
        one_sided = np.zeros(nd, bool)
        one_sided[np.asarray(boundary, dtype=np.int64)] = True
        one_sided |= (hi >= 0) & (lo != hi)
        # vertices of an analytic lesion surface (region s: its lesion) get the two-sided fit (below)
        two_sided = {}
        for rs, (verts_s, centre, axes) in surfaces.items():
            vs = np.asarray(verts_s, dtype=np.int64)
            vs = vs[(lo[vs] == 0) & (hi[vs] == rs)]                 # exactly the tissue and this lesion
            if vs.size:
                two_sided[rs] = (vs, np.asarray(centre, float), np.asarray(axes, float))
        done = np.zeros(nd, bool)
        for vs, _, _ in two_sided.values():
            done[vs] = True
        self._groups = []                 # (idx (m, n), C (m, nc, n), c0 (m, 3), h (m,), jump or None)
        self._where = np.full((nd, nreg, 2), -1, dtype=np.int64)     # (vertex, region) -> (group, row)
        for rs, (vs, centre, axes) in two_sided.items():
            keep = ((region == 0) | (region == rs)).astype(float)
            Vr = sp.csr_matrix(sp.diags(keep) @ V)
            Br = sp.csr_matrix(sp.diags(keep) @ B)
            R1 = sp.csr_matrix(Vr.T)
            n1 = np.diff(sp.csr_matrix(R1[vs] @ Br).indptr)
            level = (n1 < nc + len(self.jump_powers) + MIN_EXTRA).astype(int)     # both sides: one ring
            self._fit_rings(X, R1, Vr, Br, vs, level, [0, rs], (centre, axes, rs))
        for r in range(nreg):
            keep = (region == r).astype(float)
            Vr = sp.csr_matrix(sp.diags(keep) @ V)                  # region r's element -> vertex incidence
            Br = sp.csr_matrix(sp.diags(keep) @ B)
            R1 = sp.csr_matrix(Vr.T)                                # vertex -> its elements in region r
            verts = np.flatnonzero((np.diff(R1.indptr) > 0) & ~done)
            n1 = np.diff(sp.csr_matrix(R1 @ Br).indptr)
            level = np.where(one_sided[verts] | (n1[verts] < nc + MIN_EXTRA), 1, 0)
            self._fit_rings(X, R1, Vr, Br, verts, level, [r], None)
        self._targets(X, dofs, region)

    def _fit_rings(self, X, R1, Vr, Br, verts, level, regions, jump):
        """Fit every vertex at its ring level (1 + level rings of the elements in ``Vr``), moving
        ill-conditioned ones one ring out."""
        while verts.size:
            bad = np.zeros(verts.size, bool)
            for lev in np.unique(level):
                sel = np.flatnonzero(level == lev)
                R = R1[verts[sel]]
                for _ in range(lev):
                    R = sp.csr_matrix((R @ Vr) @ Vr.T)
                bad[sel] = ~fit_patches(self, X, sp.csr_matrix(R @ Br), verts[sel], regions, jump)
            verts, level = verts[bad], level[bad] + 1
            if np.any(level > 2):
                raise ValueError(f"3-D gradient recovery: no well-conditioned patch around vertices "
                                 f"{X[:, verts[level > 2][:3]].T.tolist()}")

    def _psi(self, x, h, jump):
        """ψ̃ = (Σ((x − c)/a)² − 1)·min(a)/(2h) (≈ signed distance / h near a sphere) and ∇ψ̃ at x (..., 3)."""
        centre, axes, _ = jump
        w = (x - centre) / axes
        s = 0.5 * float(np.min(axes)) / h
        return (np.sum(w * w, -1) - 1.0) * s, 2.0 * w / axes * s[..., None]

    def _basis(self, D, h, P, jump):
        """Fit basis at the patch nodes (m, n, ncoef): monomials of the scaled offsets, and for a
        two-sided patch χψ̃²·(monomials of degree k − 1) (χ = 1 inside the lesion)."""
        Ds = D / h[:, None, None]
        V = monomials3(Ds, self.powers)
        if jump is None:
            return V
        psi, _ = self._psi(P, h[:, None], jump)
        chi = (psi < 0).astype(float)
        return np.concatenate([V, (chi * psi * psi)[..., None] * monomials3(Ds, self.jump_powers)], -1)

    def _targets(self, X, dofs, region):
        """Per fitted group: the recovery nodes its patches feed, with the gradient of the fit basis
        at the node (times the averaging factor)."""
        node, vert, fac = [self.element_nodes[:4].ravel()], [dofs[:4].ravel()], [np.ones(dofs[:4].size)]
        reg = [np.tile(region, 4)]
        if dofs.shape[0] == 10:
            for m, (a, b) in enumerate(EDGES):
                for end in (a, b):
                    node.append(self.element_nodes[4 + m])
                    vert.append(dofs[end])
                    fac.append(np.full(dofs.shape[1], 0.5))
                    reg.append(region)
        node, vert, fac, reg = (np.concatenate(v) for v in (node, vert, fac, reg))
        _, first = np.unique(node * (X.shape[1] + 1) + vert, return_index=True)     # one per (node, patch)
        node, vert, fac, reg = node[first], vert[first], fac[first], reg[first]
        loc = self._where[vert, reg]
        if np.any(loc[:, 0] < 0):
            raise ValueError("3-D gradient recovery: a recovery node without a fitted patch")
        xn = X[:, self.node_dof[node]].T
        order = np.argsort(loc[:, 0], kind="stable")
        bounds = np.searchsorted(loc[order, 0], np.arange(len(self._groups) + 1))
        self._lazy = []
        for gi, (idx, C, c0, h, jump) in enumerate(self._groups):
            t = order[bounds[gi]:bounds[gi + 1]]
            if t.size == 0:
                continue
            j = loc[t, 1]
            x, hj = xn[t], h[j]
            xi = (x - c0[j]) / hj[:, None]
            G = grad_monomials3(xi, self.powers) / hj[:, None, None]                        # (nt, 3, nc)
            if jump is not None:           # ∇(χψ̃²m) = χ (2ψ̃ m ∇ψ̃ + ψ̃² ∇m), χ = 1 on the lesion's side
                psi, dpsi = self._psi(x, hj, jump)
                m = monomials3(xi, self.jump_powers)
                dm = grad_monomials3(xi, self.jump_powers) / hj[:, None, None]
                side = (reg[t] == jump[2]).astype(float)
                gj = 2.0 * (psi[:, None] * dpsi)[:, :, None] * m[:, None, :] + (psi * psi)[:, None, None] * dm
                G = np.concatenate([G, gj * side[:, None, None]], -1)
            self._lazy.append((gi, node[t], j, G * fac[t][:, None, None]))

    def nodal(self, values):
        """Recovered gradients of nodal ``values`` (nd,) or (nd, nf): (nrec, 3) or (nrec, 3, nf)."""
        v = np.asarray(values, dtype=float)
        single = v.ndim == 1
        v = v[:, None] if single else v
        nf = v.shape[1]
        out = np.zeros((self.nrec, 3, nf))
        for gi, node, j, G in self._lazy:
            idx, C = self._groups[gi][:2]
            coef = np.einsum("mcn,mnf->mcf", C, v[idx])                                  # the patches' fits
            g = np.einsum("tac,tcf->taf", G, coef[j])                                    # (nt, 3, nf)
            for a in range(3):
                for f in range(nf):
                    out[:, a, f] += np.bincount(node, g[:, a, f], minlength=self.nrec)
        return out[..., 0] if single else out
