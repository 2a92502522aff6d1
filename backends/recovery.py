"""Polynomial-preserving gradient recovery on meridian meshes (per region, parity at the axis).

For a Lagrange P_k field (k = 1 … 4) with nodal values v, the recovered gradient G_h v is a
continuous P_k field *per region*, built from patch fits (Zhang–Naga PPR):

* for every vertex x_v, the polynomial φ of degree k + 1 that fits the nodal values of a patch
  by least squares (Gaussian weights of width ``WIDTH`` × the patch radius h_v, coordinates
  scaled by h_v): the nodes of one ring of elements around x_v in its region; two rings when
  x_v lies on the outer circle or the axis (one-sided patches) or one ring has fewer than
  ``ncoef + 6`` nodes; one more when a fit is ill-conditioned. G_h v(x_v) = ∇φ(x_v);
* P2 edge nodes: the mean of the two end vertices' ∇φ at the edge node (P3, P4: every edge node
  likewise, interior nodes the mean of the three vertices' ∇φ at the node);
* a vertex on a lesion circle ψ = |x − c|² − a² = 0 is fitted from both sides (two rings of
  the lesion's and the tissue's elements) with φ = P + χ ψ̃² m: P of degree k + 1, m of degree
  k − 1, χ = 1 inside the lesion, ψ̃ = ψ/(2ah_v). The fields are C¹ across the circle and only
  their second derivatives jump (the Lp jump), which χψ̃²m represents; its gradient vanishes on
  the circle, so both sides get the same ∇φ there and the lesion side adds ∇(ψ̃²m) off it;
* on the axis the parity of the field is imposed at the nodes: ∂ρ = 0 for the even fields p
  and u_z, ∂z u_ρ = 0 for the odd u_ρ. (Fitting a patch together with its mirror image instead
  widened the near-axis patches and was 4–5× less accurate next to the lesion's poles.)

The fit reproduces polynomials of degree k + 1 (piecewise, across a circle: checked to
rounding in tests/test_axisym.py), so G_h of the interpolant of a smooth field converges at
order k + 1. For the Galerkin solution that needs supercloseness to the interpolant, which on
these meshes (uniform refinements of an unstructured coarse mesh) fails at the coarse mesh's
vertices: there G_h u_h converges at order k in the max norm (P2: 2.0–2.2 measured), with a
constant 5–10× below the element gradient's; at P1 the recovered gradient converges at 2.
The map v ↦ G_h v is linear: one sparse matrix, built once per mesh.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from edema_verify.meshing import AXIS, OUTER, grad_monomials, monomials

__all__ = ["PatchRecovery", "fit_patches", "layout", "patch_weights", "recovery_nodes", "weighted_pinv"]

_EDGES = ((0, 1), (1, 2), (0, 2))         # scikit-fem's local edges of a triangle (P2 edge dofs 3, 4, 5)
_COND = 1e-8                              # smallest singular value ratio of an accepted fit
WIDTH = 0.5                               # Gaussian weights exp(−d²/(2 (WIDTH h)²)) of the patch nodes


def recovery_nodes(dofs, region):
    """The recovery nodes, one per (dof, region) pair (a dof on an interface has one per side): for
    ``dofs`` (nloc, nel) and the elements' ``region`` (nel,), (element_nodes (nloc, nel) indexing
    them, node_dof, node_region)."""
    nreg = int(np.max(region)) + 1
    key = np.asarray(dofs, dtype=np.int64) * nreg + np.asarray(region)[None, :]
    uniq, inv = np.unique(key.ravel(), return_inverse=True)
    return inv.reshape(np.shape(dofs)), uniq // nreg, uniq % nreg


def layout(rec, dofs, region, nd: int, degree: int, powers) -> int:
    """The attributes a patch recovery in any dimension shares: degree, nd, the recovery nodes
    (:func:`recovery_nodes`), nrec, the fit's monomial ``powers`` of degree k + 1 and the jump
    term's of degree k − 1. Returns the number of regions."""
    rec.degree, rec.nd = degree, nd
    rec.element_nodes, rec.node_dof, rec.node_region = recovery_nodes(dofs, region)
    rec.nrec = rec.node_dof.size
    rec.powers, rec.jump_powers = powers(degree + 1), powers(degree - 1)
    return int(np.max(region)) + 1


def patch_weights(dist, h):
    """Square roots of the Gaussian patch weights exp(−d²/(2 (WIDTH h)²)) of nodes at distances
    ``dist`` (m, n) from their patch centres, patch radii ``h`` (m,) (any dimension)."""
    return np.exp(-0.5 * (dist / (WIDTH * h[:, None])) ** 2)


def weighted_pinv(V, sw):
    """Batched weighted least-squares fits (any dimension): for basis values V (m, n, ncoef) at the n
    nodes of m patches and square-root weights sw (m, n), the maps C (m, ncoef, n) from nodal values
    to fit coefficients, and which fits are well conditioned (smallest singular value of the
    weighted V ≥ ``_COND`` × the largest)."""
    U, s, Wt = np.linalg.svd(sw[..., None] * V, full_matrices=False)
    good = s[:, -1] >= _COND * s[:, 0]
    C = np.einsum("mji,mj,mnj->min", Wt, 1.0 / s, U) * sw[:, None, :]
    return C, good


def fit_patches(rec, X, nodes, verts, regions, jump) -> np.ndarray:
    """The weighted least-squares fits of a patch recovery ``rec`` in any dimension d for ``verts``,
    row i of the CSR ``nodes`` the patch nodes of verts[i], batched by patch size. Each
    well-conditioned batch becomes a group (node indices, the map C to fit coefficients, centres,
    radii h, jump) of ``rec._groups``, indexed by ``rec._where[vertex, region]`` for each of
    ``regions``; ``rec._basis(D, h, P, jump)`` is the fit basis at offsets D and nodes P (m, n, d).
    Returns which fits are well conditioned."""
    sizes = np.diff(nodes.indptr)
    ok = np.zeros(verts.size, bool)
    nc = len(rec.powers) + (0 if jump is None else len(rec.jump_powers))
    for n in np.unique(sizes):
        g = np.flatnonzero(sizes == n)
        if n < nc:
            continue
        idx = nodes.indices[nodes.indptr[g][:, None] + np.arange(n)[None, :]]             # (m, n)
        c0 = X[:, verts[g]].T                                                             # (m, d)
        P = X[:, idx].transpose(1, 2, 0)                                                  # (m, n, d)
        D = P - c0[:, None, :]
        dist = np.linalg.norm(D, axis=-1)
        h = np.max(dist, axis=1)
        C, good = weighted_pinv(rec._basis(D, h, P, jump), patch_weights(dist, h))
        j = np.flatnonzero(good)
        for r in regions:
            rec._where[verts[g[j]], r] = np.stack([np.full(j.size, len(rec._groups)), np.arange(j.size)], -1)
        rec._groups.append((idx[j], C[j], c0[j], h[j], jump))
        ok[g] = good
    return ok


def _powers(k):
    return [(a, n - a) for n in range(k + 1) for a in range(n, -1, -1)]


class PatchRecovery:
    """Recovered gradients (module docstring) of P_k fields on the dofs of ``basis`` (a scikit-fem
    Basis of ElementTriP1/P2 on ``mesh``, a :class:`~edema_verify.meshing.MeridianMesh`).
    :meth:`nodal` gives (∂ρ, ∂z) at every recovery node (a dof as seen from one region);
    ``element_nodes`` (nloc, nel) indexes them per element, so the recovered gradient in element
    e is Σ_l N_l · nodal[:, element_nodes[l, e]] with the element's own shape functions N_l."""

    def __init__(self, mesh, basis, degree: int):
        self._ref = np.asarray(basis.elem.doflocs, dtype=float)     # (nloc, 2) reference nodes
        dofs = np.asarray(basis.element_dofs)                       # (nloc, nel)
        X = np.asarray(basis.doflocs, dtype=float)                  # (2, nd)
        nd, nel = X.shape[1], dofs.shape[1]
        region = np.asarray(mesh.region)
        nreg = layout(self, dofs, region, nd, degree, _powers)
        nc = len(self.powers)
        f, curve = np.asarray(mesh.facets), np.asarray(mesh.facet_curve)
        outer = np.zeros(nd, bool)
        outer[f[:, curve == OUTER].ravel()] = True
        lesion_of = np.full(nd, -1)                                 # vertex on lesion circle i -> region i + 1
        for c in np.unique(curve[curve > AXIS]):
            lesion_of[f[:, curve == c].ravel()] = c - 1
        axis = X[0] <= 0.0
        B = sp.csr_matrix((np.ones(dofs.size), (np.tile(np.arange(nel), dofs.shape[0]), dofs.ravel())),
                          shape=(nel, nd))                          # element -> its dofs
        self._groups = []        # per fitted batch: (idx, C, centre, h, jump); jump: (zc, a, lesion region)
        self._where = np.full((nd, nreg, 2), -1, dtype=np.int64)    # (v, r) -> (group, row)

        def rings(el):
            V = sp.csr_matrix((np.ones(3 * el.size), (np.tile(el, 3), dofs[:3, el].ravel())), shape=(nel, nd))
            out = [sp.csr_matrix(V.T)]                              # vertex -> its elements in ``el``
            for _ in range(2):
                out.append(sp.csr_matrix((out[-1] @ V) @ V.T))
            return [sp.csr_matrix(R @ B) for R in out], np.flatnonzero(np.diff(out[0].indptr) > 0)

        for r in range(nreg):
            sets, verts = rings(np.flatnonzero(region == r))
            verts = verts[lesion_of[verts] < 0]                     # interface vertices: two-sided, below
            level = np.where(outer[verts] | axis[verts] | (np.diff(sets[0].indptr)[verts] < nc + 6), 1, 0)
            self._fit_all(X, sets, verts, level, [r], None)
        for les in np.unique(lesion_of[lesion_of >= 0]):
            circle = mesh.curves[les + 1]
            sets, _ = rings(np.flatnonzero((region == 0) | (region == les)))
            verts = np.flatnonzero(lesion_of == les)
            self._fit_all(X, sets, verts, np.ones(verts.size, int), [0, les], (circle.zc, circle.r, les))
        self._operators(X, dofs, region)

    # ---- the fits ---------------------------------------------------------------
    def _fit_all(self, X, sets, verts, level, regions, jump):
        """Fit every vertex at its ring level, moving ill-conditioned ones one ring out."""
        while verts.size:
            bad = np.zeros(verts.size, bool)
            for lev in np.unique(level):
                sel = np.flatnonzero(level == lev)
                bad[sel] = ~fit_patches(self, X, sets[lev][verts[sel]], verts[sel], regions, jump)
            verts, level = verts[bad], level[bad] + 1
            if np.any(level > 2):
                raise ValueError(f"gradient recovery: no well-conditioned patch around vertices "
                                 f"{X[:, verts[level > 2][:3]].T.tolist()}")

    def _basis(self, D, h, P, jump):
        """Fit basis at the patch nodes (m, n, ncoef): monomials of the scaled offsets D (m, n, 2),
        and for an interface patch χψ̃²·(monomials of degree k − 1) at the node positions P."""
        xi, eta = D[..., 0] / h[:, None], D[..., 1] / h[:, None]
        V = monomials(xi, eta, self.powers)
        if jump is None:
            return V
        zc, a, _ = jump
        psi = (P[..., 0] ** 2 + (P[..., 1] - zc) ** 2 - a * a) / (2.0 * a * h[:, None])
        chi = (psi < 0).astype(float)
        return np.concatenate([V, (chi * psi * psi)[..., None] * monomials(xi, eta, self.jump_powers)], -1)

    def _target_gradients(self, x, c0, h, jump, lesion_side):
        """∇ of the fit basis at targets x (nt, 2) of patches (c0, h): (nt, 2, ncoef)."""
        xi = (x - c0) / h[:, None]
        g = grad_monomials(xi[:, 0], xi[:, 1], self.powers) / h[:, None, None]
        if jump is None:
            return g
        zc, a, _ = jump
        psi = (x[:, 0] ** 2 + (x[:, 1] - zc) ** 2 - a * a) / (2.0 * a * h)
        dpsi = np.stack([x[:, 0], x[:, 1] - zc], -1) / (a * h)[:, None]                # (nt, 2)
        m = monomials(xi[:, 0], xi[:, 1], self.jump_powers)                          # (nt, nj)
        dm = grad_monomials(xi[:, 0], xi[:, 1], self.jump_powers) / h[:, None, None]   # (nt, 2, nj)
        gj = 2.0 * (psi[:, None] * dpsi)[:, :, None] * m[:, None, :] + (psi * psi)[:, None, None] * dm
        return np.concatenate([g, gj * lesion_side[:, None, None]], -1)

    def _operators(self, X, dofs, region):
        """The sparse maps nodal values -> recovered gradients at the recovery nodes, per parity."""
        targets = []                                                # (recovery node, patch vertex, factor)
        for l in range(3):
            targets.append((self.element_nodes[l], dofs[l], 1.0))
        if dofs.shape[0] == 6:
            for l, (a, b) in zip(range(3, 6), _EDGES):
                targets.append((self.element_nodes[l], dofs[a], 0.5))
                targets.append((self.element_nodes[l], dofs[b], 0.5))
        elif dofs.shape[0] > 6:                                     # P3, P4: edge and interior nodes
            lam = np.stack([1.0 - self._ref[:, 0] - self._ref[:, 1], self._ref[:, 0], self._ref[:, 1]], -1)
            for l in range(3, dofs.shape[0]):
                on = np.flatnonzero(lam[l] > 1e-12)                 # the vertices of its edge or of the element
                for a in on:
                    targets.append((self.element_nodes[l], dofs[a], 1.0 / on.size))
        node, vert, fac = (np.concatenate([np.broadcast_to(t[i], t[0].shape).ravel() for t in targets])
                           for i in range(3))
        reg = np.tile(region, len(targets))
        _, first = np.unique(node * (X.shape[1] + 1) + vert, return_index=True)   # one per (node, patch)
        node, vert, fac, reg = node[first], vert[first], fac[first], reg[first]
        xn = X[:, self.node_dof[node]].T
        loc = self._where[vert, reg]                                # (ntarget, 2)
        rows, cols, vals = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)], [np.zeros(0)]
        self._lazy = []
        order = np.argsort(loc[:, 0], kind="stable")                # the targets of each group, in one sort
        bounds = np.searchsorted(loc[order, 0], np.arange(len(self._groups) + 1))
        for gi, (idx, C, c0, h, jump) in enumerate(self._groups):
            t = order[bounds[gi]:bounds[gi + 1]]
            if t.size == 0:
                continue
            t = t[np.argsort(loc[t, 1], kind="stable")]                                 # by patch
            j = loc[t, 1]
            side = np.zeros(t.size) if jump is None else (reg[t] == jump[2]).astype(float)
            g = self._target_gradients(xn[t], c0[j], h[j], jump, side)                  # (nt, 2, nc)
            if self.degree >= 3:
                # P3, P4: a matrix entry per (target, patch node) would be up to 1e8 entries; keep the
                # fits' coefficient maps and the targets' monomial gradients instead (nodal() applies both)
                self._lazy.append((gi, node[t], j, g * fac[t][:, None, None]))
                continue
            w = np.einsum("tac,tcn->tan", g, C[j]) * fac[t][:, None, None]             # (nt, 2, n)
            rows.append(np.broadcast_to((2 * node[t])[:, None, None] + np.arange(2)[None, :, None], w.shape).ravel())
            cols.append(np.broadcast_to(idx[j][:, None, :], w.shape).ravel())
            vals.append(w.ravel())
        self._weights = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                                      shape=(2 * self.nrec, self.nd))
        self._on_axis = X[0, self.node_dof] <= 0.0

    # ---- use ------------------------------------------------------------------------
    def nodal(self, values, parity: int):
        """Recovered (∂ρ, ∂z), shape (2, nrec), of the nodal ``values`` (nd,) of a field of the given
        parity in ρ (+1 even: ∂ρ = 0 on the axis; −1 odd: ∂z = 0 there, set at the axis nodes)."""
        values = np.asarray(values, dtype=float)
        g = (self._weights @ values).reshape(self.nrec, 2).T
        for gi, node, j, G in self._lazy:
            idx, C = self._groups[gi][:2]
            coef = np.einsum("mcn,mn->mc", C, values[idx])                        # the patches' polynomials
            v = np.einsum("tac,tc->at", G, coef[j])
            g[0] += np.bincount(node, v[0], minlength=self.nrec)
            g[1] += np.bincount(node, v[1], minlength=self.nrec)
        g[0 if parity > 0 else 1, self._on_axis] = 0.0
        return g
