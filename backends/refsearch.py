"""Maxima of a finite-element answer's fields, polished inside their elements: one pattern search in
reference coordinates shared by the meridian (triangles) and the 3-D (tetrahedra) backends."""
from __future__ import annotations

import numpy as np

__all__ = ["onto_simplex", "polish_maxima"]


def onto_simplex(P):
    """Reference points P (dim, k) moved onto the unit simplex ξ_i ≥ 0, Σ ξ_i ≤ 1 (in place; returned)."""
    np.clip(P, 0.0, 1.0, out=P)
    over = P.sum(axis=0) - 1.0
    P[:, over > 0] -= over[over > 0] / P.shape[0]
    np.clip(P, 0.0, 1.0, out=P)
    return P


def polish_maxima(cands, fields_ref, offs, step, shrink, rounds):
    """Pattern search from the candidates ``[name, key, elem, ref (dim,), value]`` (each the field
    ``key`` at reference point ``ref`` of element ``elem``): ``rounds`` times, every candidate tries
    ``ref + step·offs`` (offsets (dim, m)) on its element's simplex and keeps the best, then the
    step shrinks by ``shrink``. ``fields_ref(elem, ref) -> (fields, X)``. Returns (value per name,
    Cartesian point per name) of the best candidate of each name."""
    for _ in range(rounds):
        pts = [onto_simplex(c[3][:, None] + step * offs) for c in cands]
        elem = np.concatenate([np.full(P.shape[1], c[2]) for c, P in zip(cands, pts)])
        G, _ = fields_ref(elem, np.hstack(pts))
        off = 0
        for c, P in zip(cands, pts):
            v = np.asarray(G[c[1]])[off:off + P.shape[1]]
            off += P.shape[1]
            j = int(np.argmax(v))
            if v[j] >= c[4]:
                c[3], c[4] = P[:, j].copy(), float(v[j])
        step /= shrink
    vals, locs = {}, {}
    for c in cands:
        if c[0] not in vals or c[4] > vals[c[0]]:
            vals[c[0]] = c[4]
            _, X = fields_ref(np.array([c[2]]), c[3][:, None])
            locs[c[0]] = X[0]
    return vals, locs
