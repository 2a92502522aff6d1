"""Element helpers shared by the steady and dynamic Galerkin backends (fem.py, fem_dynamic.py).

* :class:`LagrangeMesh`: scikit-fem supplies the line mesh, the Lagrange P1/P2
  element, its basis functions and the quadrature; the arrays are kept for direct
  (vectorised) assembly of the nonlinear residual and its Jacobian.
* :func:`element_values`: values and derivatives of P1/P2 fields at any points.
* :class:`DerivativeRecovery`: superconvergent patch recovery of u′ and p′.

Why recovery: the element derivative of a P^k solution is one order worse than its
values (O(h^k) at a generic point), and every strain, J and stress needs u′.
In 1D the Galerkin derivative is superconvergent, O(h^{k+1}), at the k
Gauss–Legendre points of each element. :class:`DerivativeRecovery` fits, for each
element, a polynomial of degree k + 1 by least squares to the Gauss-point derivatives
of the element and its two neighbours in the same layer (one-sided at a layer end:
R = 0, an interface, R = 1), so the recovered derivative is O(h^{k+1}) everywhere,
ends included (degree k, the textbook choice, leaves a fit error O((3h)^{k+1}) whose
constant was 25× the superconvergent data's error on fig3; degree k + 1 makes the fit
error O(h^{k+2}), and the recovered derivative then beats the raw Gauss-point values): derived fields converge at the order of the values (measured on
fig3: P2 3.0, P1 2.0 in every field, with the centre graded, grids.py). Patches never
cross an Lp interface, where p″ jumps.
"""
from __future__ import annotations

import numpy as np

__all__ = ["at", "element_of", "element_values", "LagrangeMesh", "DerivativeRecovery", "GAUSS"]

#: superconvergent derivative points of P1 / P2 on the reference element [0, 1]
GAUSS = {1: np.array([0.5]), 2: (1.0 + np.array([-1.0, 1.0]) / np.sqrt(3.0)) / 2.0}


def at(x, v):
    """Exactly-placed end nodes (graded meshes put nodes within 1e-5 of R = 1, so
    np.isclose's default tolerance would pin several of them)."""
    return np.abs(np.asarray(x) - v) <= 1e-13


def element_of(verts, R):
    """Index of the element [verts[e], verts[e+1]] holding each R (left element at a node)."""
    return np.clip(np.searchsorted(verts, R, side="left") - 1, 0, verts.size - 2)


def shape_functions(degree, xi, h):
    """Lagrange shape functions (local dofs: left vertex, right vertex, midpoint) and R-derivatives."""
    if degree == 1:
        return np.array([1 - xi, xi]), np.array([-np.ones_like(xi), np.ones_like(xi)]) / h
    return (np.array([(1 - xi) * (1 - 2 * xi), xi * (2 * xi - 1), 4 * xi * (1 - xi)]),
            np.array([4 * xi - 3, 4 * xi - 1, 4 - 8 * xi]) / h)


def element_values(verts, edofs, degree, vals, R, elem=None):
    """Values and R-derivatives of Lagrange P1/P2 fields ``vals`` (k, ndofs) at R,
    in element ``elem`` (default: the element holding R); returns two (k, len(R)) arrays."""
    R = np.asarray(R, dtype=float)
    e = element_of(verts, R) if elem is None else elem
    h = verts[e + 1] - verts[e]
    N, dN = shape_functions(degree, (R - verts[e]) / h, h)
    loc = vals[:, edofs[:, e]]                 # (k, nloc, len(R))
    return (loc * N).sum(axis=1), (loc * dN).sum(axis=1)


class LagrangeMesh:
    """A P1/P2 Lagrange discretisation of [0, 1] on sorted vertices (scikit-fem), as arrays:
    ``X``, ``dx`` (nel, nq) quadrature points and weights, ``phi``, ``dphi`` (nloc, nel, nq),
    ``edofs`` (nloc, nel), ``locs`` (ndofs,) dof positions, ``nd`` the number of dofs."""

    def __init__(self, verts, degree, intorder=None):
        from skfem import Basis, ElementLineP1, ElementLineP2, MeshLine
        self.verts = np.asarray(verts, dtype=float)
        self.degree = degree
        el = ElementLineP2() if degree == 2 else ElementLineP1()
        self.basis = b = Basis(MeshLine(self.verts), el, intorder=2 * degree + 3 if intorder is None else intorder)
        self.edofs = b.element_dofs
        self.locs = b.doflocs[0]
        self.nd = b.N
        self.X = np.asarray(b.global_coordinates())[0]
        self.dx = b.dx
        self.phi = np.array([np.asarray(f[0]) for f in b.basis])
        self.dphi = np.array([f[0].grad[0] for f in b.basis])
        self.nel = self.verts.size - 1

    def at_quadrature(self, vals):
        """(value, derivative) of a nodal field at the quadrature points, each (nel, nq)."""
        loc = vals[self.edofs]                                    # (nloc, nel)
        return np.einsum("ie,ieq->eq", loc, self.phi), np.einsum("ie,ieq->eq", loc, self.dphi)

    def integrate(self, integrand_phi, integrand_dphi=None):
        """Σ_e Σ_q dx (a φ_i + b φ_i′) assembled into a global vector (a, b are (nel, nq))."""
        w = self.dx
        loc = np.einsum("ieq,eq->ie", self.phi, w * integrand_phi)
        if integrand_dphi is not None:
            loc = loc + np.einsum("ieq,eq->ie", self.dphi, w * integrand_dphi)
        return np.bincount(self.edofs.ravel(), loc.ravel(), minlength=self.nd)

    def block(self, c_dd=None, c_dv=None, c_vd=None, c_vv=None):
        """Local matrices (nloc, nloc, nel) of Σ_q dx [c_dd φ_j′φ_i′ + c_dv φ_jφ_i′ + c_vd φ_j′φ_i + c_vv φ_jφ_i]
        (test i, trial j)."""
        out = 0.0
        w = self.dx
        for c, ti, tj in ((c_dd, self.dphi, self.dphi), (c_dv, self.dphi, self.phi),
                          (c_vd, self.phi, self.dphi), (c_vv, self.phi, self.phi)):
            if c is not None:
                out = out + np.einsum("ieq,jeq,eq->ije", ti, tj, w * c)
        return out

    def layer_of_elements(self, scene):
        mid = 0.5 * (self.verts[:-1] + self.verts[1:])
        return np.searchsorted(np.array(scene.edges), mid)


class DerivativeRecovery:
    """Superconvergent patch recovery (module docstring) of the derivatives of nodal
    fields ``vals`` (k, ndofs) on a :class:`LagrangeMesh`; call with R to evaluate.

    ``parity`` (k,) gives each derivative's symmetry at R = 0 (+1 even, −1 odd: u odd
    makes u′ even, p even makes p′ odd). A patch that touches the centre is fitted
    together with its mirror image (−R, ±D), so the recovered derivative has that
    parity exactly there: p′(0) = 0 and u″(0) = 0, as the symmetry requires."""

    def __init__(self, mesh: LagrangeMesh, layer, vals, parity=None):
        v, d = mesh.verts, mesh.degree
        nel = mesh.nel
        self.v, self.h = v, np.diff(v)
        self.m = 0.5 * (v[:-1] + v[1:])
        g = GAUSS[d]
        el = np.repeat(np.arange(nel), g.size)
        Xg = (v[:-1, None] + self.h[:, None] * g[None, :]).ravel()
        _, D = element_values(v, mesh.edofs, d, vals, Xg, elem=el)          # (k, nel·G)
        D = D.reshape(vals.shape[0], nel, g.size)
        Xg = Xg.reshape(nel, g.size)
        # patch: the element and its neighbours within the layer (shifted inwards at a layer end)
        e = np.arange(nel)
        first = np.r_[0, np.flatnonzero(np.diff(layer)) + 1]
        start = first[np.searchsorted(first, e, side="right") - 1]
        stop = np.r_[first[1:], nel][np.searchsorted(first, e, side="right") - 1] - 1
        centre = np.clip(e, np.minimum(start + 1, stop), np.maximum(stop - 1, start))
        patch = np.clip(centre[:, None] + np.array([-1, 0, 1])[None, :], start[:, None], stop[:, None])
        xs = ((Xg[patch] - self.m[:, None, None]) / self.h[:, None, None]).reshape(nel, -1)    # (nel, 3G)
        V = np.cumprod(np.concatenate([np.ones(xs.shape + (1,)), np.repeat(xs[..., None], d + 1, axis=-1)],
                                      axis=-1), axis=-1)                                        # (nel, 3G, d+2): x^j
        ys = D[:, patch].reshape(vals.shape[0], nel, -1)                                        # (k, nel, 3G)
        distinct = (1 + np.count_nonzero(np.diff(patch, axis=1), axis=1)) * g.size     # patch rows ascend
        full = distinct >= d + 2
        self.coef = np.zeros((vals.shape[0], nel, d + 2))
        Vf = V[full]
        Vt = Vf.transpose(0, 2, 1)
        A = np.matmul(Vt, Vf)                                                                   # normal equations
        rhs = np.matmul(Vt, ys[:, full].transpose(1, 2, 0))                                     # (nel, d+2, k)
        self.coef[:, full] = np.linalg.solve(A, rhs).transpose(2, 0, 1)                         # (k, nel, d+2)
        for e in np.flatnonzero(~full):          # a layer too thin for the full fit: lower the degree
            m = distinct[e]
            for c in range(vals.shape[0]):
                self.coef[c, e, :m] = np.linalg.lstsq(V[e][:, :m], ys[c, e], rcond=None)[0]
        if parity is not None and v[0] == 0.0:
            for e0 in np.flatnonzero(patch[:, 0] == 0):
                xm = np.concatenate([xs[e0], (-Xg[patch[e0]].ravel() - self.m[e0]) / self.h[e0]])
                Vm = xm[:, None] ** np.arange(min(d + 2, 2 * distinct[e0]))
                for c in range(vals.shape[0]):
                    ym = np.concatenate([ys[c, e0], parity[c] * ys[c, e0]])
                    self.coef[c, e0] = 0.0
                    self.coef[c, e0, :Vm.shape[1]] = np.linalg.lstsq(Vm, ym, rcond=None)[0]

    def __call__(self, R):
        """Recovered derivatives at R, shape (k, len(R))."""
        R = np.asarray(R, dtype=float)
        e = element_of(self.v, R)
        xi = (R - self.m[e]) / self.h[e]
        c = self.coef[:, e]                                                     # (k, len(R), d+2)
        out = c[..., -1].copy()
        for j in range(c.shape[-1] - 2, -1, -1):                                # Horner
            out *= xi
            out += c[..., j]
        return out
