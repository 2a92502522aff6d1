"""The constitutive law and derived quantities for a general 3×3 deformation gradient.
(Scratch reconstruction, from the other engineer's module as read at 15:55, for testing fem3d only.)
"""
from __future__ import annotations

import numpy as np

__all__ = ["transpose", "fill3", "eye_like", "cofactor", "det", "minors2", "det_minus_one", "inverse_transpose",
           "first_piola", "cauchy", "frame", "derived", "cylindrical_to_cartesian", "DERIVED_KEYS"]


def _m(x):
    return np.asarray(x)[..., None, None]


def transpose(A):
    return np.swapaxes(A, -1, -2)


def fill3(entries: dict, shape) -> np.ndarray:
    vals = [np.asarray(v) for v in entries.values()]
    A = np.zeros(tuple(shape) + (3, 3), dtype=np.result_type(*vals))
    for (i, j), v in zip(entries, vals):
        A[..., i, j] = v
    return A


def _stack3(rows):
    vals = [np.asarray(v) for r in rows for v in r]
    shape = np.broadcast_shapes(*(v.shape for v in vals))
    return fill3({(i, j): vals[3 * i + j] for i in range(3) for j in range(3)}, shape)


def eye_like(H):
    H = np.asarray(H)
    I = np.zeros(H.shape, dtype=H.dtype)
    for i in range(3):
        I[..., i, i] = 1
    return I


def cofactor(A):
    a = lambda i, j: A[..., i, j]
    c = lambda i, j, k, l: a(i, j) * a(k, l) - a(i, l) * a(k, j)
    return _stack3([[c(1, 1, 2, 2), -c(1, 0, 2, 2), c(1, 0, 2, 1)],
                    [-c(0, 1, 2, 2), c(0, 0, 2, 2), -c(0, 0, 2, 1)],
                    [c(0, 1, 1, 2), -c(0, 0, 1, 2), c(0, 0, 1, 1)]])


def det(A):
    C = cofactor(A)
    return A[..., 0, 0] * C[..., 0, 0] + A[..., 0, 1] * C[..., 0, 1] + A[..., 0, 2] * C[..., 0, 2]


def minors2(H):
    h = lambda i, j: H[..., i, j]
    return (h(0, 0) * h(1, 1) - h(0, 1) * h(1, 0) + h(0, 0) * h(2, 2) - h(0, 2) * h(2, 0)
            + h(1, 1) * h(2, 2) - h(1, 2) * h(2, 1))


def trace(H):
    return H[..., 0, 0] + H[..., 1, 1] + H[..., 2, 2]


def det_minus_one(H):
    return trace(H) + minors2(H) + det(H)


def inverse_transpose(H):
    return cofactor(eye_like(H) + H) / _m(1 + det_minus_one(H))


def _strain(H):
    return 0.5 * (H + transpose(H))


def first_piola(H, lam, mu, kinematics):
    if kinematics == "small":
        e = _strain(H)
        return lam * _m(trace(e)) * eye_like(H) + 2 * mu * e
    I = eye_like(H)
    Jm1 = det_minus_one(H)
    J = 1 + Jm1
    FmFiT = H + (_m(minors2(H) + det(H)) * I + transpose(H) - cofactor(H)) / _m(J)
    FiT = cofactor(I + H) / _m(J)
    return mu * FmFiT + _m(lam * J * Jm1) * FiT


def cauchy(H, lam, mu, kinematics):
    P = first_piola(H, lam, mu, kinematics)
    if kinematics == "small":
        return P
    J = 1 + det_minus_one(H)
    return np.matmul(P, transpose(eye_like(H) + H)) / _m(J)


def frame(X):
    X = np.asarray(X, dtype=float)
    x, y, z = X[..., 0], X[..., 1], X[..., 2]
    rho = np.hypot(x, y)
    R = np.hypot(rho, z)
    on_axis = rho == 0
    c = np.where(on_axis, 1.0, x / np.where(on_axis, 1.0, rho))
    s = np.where(on_axis, 0.0, y / np.where(on_axis, 1.0, rho))
    centre = R == 0
    ct = np.where(centre, 1.0, z / np.where(centre, 1.0, R))
    st = np.where(centre, 0.0, rho / np.where(centre, 1.0, R))
    er = np.stack([st * c, st * s, ct], axis=-1)
    et = np.stack([ct * c, ct * s, -st], axis=-1)
    ep = np.stack([-s, c, 0.0 * c], axis=-1)
    return er, et, ep


def cylindrical_to_cartesian(X, u_rho, u_z, G, hoop, grad_p=None):
    X = np.asarray(X, dtype=float)
    rho = np.hypot(X[..., 0], X[..., 1])
    on_axis = rho == 0
    c = np.where(on_axis, 1.0, X[..., 0] / np.where(on_axis, 1.0, rho))
    s = np.where(on_axis, 0.0, X[..., 1] / np.where(on_axis, 1.0, rho))
    z0 = 0.0 * c
    u = np.stack([u_rho * c, u_rho * s, u_z], axis=-1)
    Q = _stack3([[c, -s, z0], [s, c, z0], [z0, z0, z0 + 1.0]])
    Gc = _stack3([[G[..., 0, 0], z0, G[..., 0, 1]], [z0, hoop + z0, z0], [G[..., 1, 0], z0, G[..., 1, 1]]])
    grad_u = np.matmul(np.matmul(Q, Gc), transpose(Q))
    if grad_p is None:
        return u, grad_u
    gp = np.stack([grad_p[..., 0] * c, grad_p[..., 0] * s, grad_p[..., 1]], axis=-1)
    return u, grad_u, gp


DERIVED_KEYS = ("p", "f", "u", "u_theta", "J",
                "strain_r", "strain_t", "strain_phi", "stretch_r", "stretch_t", "stretch_phi",
                "sigma_rr", "sigma_tt", "sigma_pp",
                "compressive_stress_r", "compressive_stress_t", "compressive_stress_phi",
                "principal_stretch", "principal_compressive_stress")


def _along(e, H, sigma, kinematics):
    He = np.einsum("...ij,...j->...i", H, e)
    eHe = np.einsum("...i,...i->...", e, He)
    if kinematics == "small":
        return eHe, np.einsum("...i,...ij,...j->...", e, sigma, e)
    q = 2 * eHe + np.einsum("...i,...i->...", He, He)
    L = (1 + q) ** 0.5
    n = (e + He) / L[..., None]
    return q / (1 + L), np.einsum("...i,...ij,...j->...", n, sigma, n)


def derived(X, u, grad_u, p, lam, mu, kinematics) -> dict:
    X = np.asarray(X, dtype=float)
    H = np.asarray(grad_u, dtype=float)
    u = np.asarray(u, dtype=float)
    p = np.asarray(p, dtype=float)
    er, et, ep = frame(X)
    sigma = cauchy(H, lam, mu, kinematics)
    out = {"p": p, "f": np.linalg.norm(X + u, axis=-1), "u": np.einsum("...i,...i->...", u, er),
           "u_theta": np.einsum("...i,...i->...", u, et),
           "J": 1 + (trace(H) if kinematics == "small" else det_minus_one(H))}
    for tag, e in (("r", er), ("t", et), ("phi", ep)):
        strain, s_nn = _along(e, H, sigma, kinematics)
        out["strain_" + tag] = strain
        out["stretch_" + tag] = 1 + strain
        out["compressive_stress_" + tag] = p - s_nn
        out[{"r": "sigma_rr", "t": "sigma_tt", "phi": "sigma_pp"}[tag]] = s_nn
    if kinematics == "small":
        out["principal_stretch"] = 1 + np.linalg.eigvalsh(_strain(H))[..., -1]
    else:
        F = eye_like(H) + H
        out["principal_stretch"] = np.sqrt(np.linalg.eigvalsh(np.matmul(transpose(F), F))[..., -1])
    sym = 0.5 * (sigma + transpose(sigma))
    out["principal_compressive_stress"] = np.linalg.eigvalsh(p[..., None, None] * eye_like(H) - sym)[..., -1]
    return out
