"""Vectorised assembly of pointwise-contracted forms from scikit-fem's basis arrays.

scikit-fem supplies the mesh, the elements, their basis functions at the quadrature
points and the dofs; the forms of :mod:`~edema_verify.backends.forms` are contractions

    R_i = Σ_e Σ_q w_eq ⟨τ(φ_i), S⟩,      K_ij = Σ_e Σ_q w_eq ⟨τ(φ_i), D(φ_j)⟩

of a *test map* τ and a state S (residual) or a linear *trial map* D (a tangent), all
packed along a trailing axis (e.g. T : ∇v as 9 numbers, Q·∇q − s q as 3 + 1). Each map is
evaluated once per local basis function and element chunk, and the contraction over
quadrature points and packed components is one batched matrix product per chunk,
instead of one Python kernel per pair of local basis functions (144 for vector P2, which
dominated the run time with ``skfem.asm``). Chunks of elements bound the memory.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = ["Local", "assemble_vector", "assemble_matrix", "gram", "Pattern", "CHUNK"]

CHUNK = 8192       # elements per chunk


class Local:
    """The local basis functions of a scikit-fem basis as arrays: ``value[i]`` and ``grad[i]``
    (component axes first, then (nel, nq), scikit-fem's layout), and ``dofs`` (nloc, nel)."""

    def __init__(self, basis):
        self.value = [np.asarray(b[0]) for b in basis.basis]
        self.grad = [np.asarray(b[0].grad) for b in basis.basis]
        self.dofs = basis.element_dofs
        self.N = basis.N
        self.nloc = len(self.value)
        self.nel = self.dofs.shape[1]

    def chunk(self, i, sl):
        """(value, grad) of local function i on the elements ``sl``."""
        return self.value[i][..., sl, :], self.grad[i][..., sl, :]


def _chunks(nel, size=CHUNK):
    for a in range(0, nel, size):
        yield slice(a, min(a + size, nel))


def assemble_vector(test: Local, tau, S, w):
    """R_i = Σ w ⟨τ(φ_i), S⟩: ``tau(value, grad, sl)`` → (nc, nq, k), S (nel, nq, k), w (nel, nq)."""
    out = np.zeros(test.N)
    for sl in _chunks(test.nel):
        Sw = S[sl] * w[sl][..., None]
        loc = np.stack([np.einsum("eqk,eqk->e", tau(*test.chunk(i, sl), sl), Sw) for i in range(test.nloc)])
        out += np.bincount(test.dofs[:, sl].ravel(), loc.ravel(), minlength=test.N)
    return out


def assemble_matrix(test: Local, trial: Local, tau, D, w):
    """K_ij = Σ w ⟨τ(φ_i), D(φ_j)⟩ as CSR (rows: test dofs): ``tau``/``D(value, grad, sl)`` → (nc, nq, k)."""
    data, rows, cols = [], [], []
    for sl in _chunks(test.nel):
        A = np.stack([tau(*test.chunk(i, sl), sl) for i in range(test.nloc)])             # (nt, nc, nq, k)
        B = np.stack([D(*trial.chunk(j, sl), sl) for j in range(trial.nloc)])             # (ns, nc, nq, k)
        nt, nc, nq, k = A.shape
        A = (A * w[sl][None, :, :, None]).reshape(nt, nc, nq * k)
        loc = np.matmul(A.transpose(1, 0, 2), B.reshape(B.shape[0], nc, nq * k).transpose(1, 2, 0))  # (nc, nt, ns)
        r = test.dofs[:, sl].T                                                               # (nc, nt)
        c = trial.dofs[:, sl].T
        data.append(loc.ravel())
        rows.append(np.broadcast_to(r[:, :, None], loc.shape).ravel())
        cols.append(np.broadcast_to(c[:, None, :], loc.shape).ravel())
    K = sp.coo_matrix((np.concatenate(data), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(test.N, trial.N))
    return K.tocsr()


def gram(A):
    """The weighted Gram blocks of local functions on a chunk of elements: M (nc, K, nloc, K, nloc)
    with M[e, k, i, l, j] = Σ_q A[e, k, i, q] A[e, l, j, q], for ``A`` (nc, K, nloc, nq) holding K
    pointwise maps of each local basis function (e.g. ∂ρφ, ∂zφ, φ/ρ, φ) times √w at the quadrature
    points: one batched matrix product. The element matrices of every constant-coefficient
    bilinear form of these maps are linear combinations of its blocks."""
    nc, K, nloc, nq = A.shape
    A = A.reshape(nc, K * nloc, nq)
    return np.matmul(A, A.transpose(0, 2, 1)).reshape(nc, K, nloc, K, nloc)


class Pattern:
    """The global sparsity of element matrices on scalar dofs ``dofs`` (nel, nloc), computed once:
    each entry (e, i, j) of an element matrix has its slot in the CSR arrays, so a matrix is one
    ``bincount`` per component instead of a COO → CSR conversion (which dominated at 1e6
    unknowns). Vector blocks (interleaved components) come out as BSR and are converted to CSR."""

    def __init__(self, dofs, N):
        dofs = np.asarray(dofs, dtype=np.int64)
        key = (dofs[:, :, None] * N + dofs[:, None, :]).ravel()
        uniq, self.slot = np.unique(key, return_inverse=True)
        rows = uniq // N
        self.indices = (uniq - rows * N).astype(np.int32 if N < 2 ** 31 - 1 else np.int64)
        self.indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=N))]).astype(self.indices.dtype)
        self.N, self.nnz = N, uniq.size

    def matrix(self, loc):
        """The summed matrix of element blocks ``loc``: (nel, nloc, nloc) (CSR, N × N) or
        (nel, nloc, b1, nloc, b2) (rows i·b1 + c, columns j·b2 + d; CSR, N b1 × N b2)."""
        if loc.ndim == 3:
            data = np.bincount(self.slot, loc.ravel(), minlength=self.nnz)
            return sp.csr_matrix((data, self.indices, self.indptr), shape=(self.N, self.N))
        nel, nl, b1, _, b2 = loc.shape
        data = np.empty((self.nnz, b1, b2))
        for c in range(b1):
            for d in range(b2):
                data[:, c, d] = np.bincount(self.slot, loc[:, :, c, :, d].ravel(), minlength=self.nnz)
        return sp.bsr_matrix((data, self.indices, self.indptr), shape=(self.N * b1, self.N * b2)).tocsr()
