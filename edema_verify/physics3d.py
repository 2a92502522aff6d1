"""The constitutive law and derived quantities for a general 3×3 deformation gradient.

This is the tensor form of the law whose spherical reduction is :mod:`edema_verify.physics`
(that module's functions take the two principal stretches of a radial field and do
not apply to a general F). Every function takes the displacement gradient
H = ∇u = F − I (trailing axes (..., 3, 3), ``H[..., i, j] = ∂u_i/∂X_j``) rather than F,
so that tiny deformations lose no digits (J − 1, F − F⁻ᵀ are formed from H), and uses
only indexing, sums, products and ``** 0.5`` on the trailing axes, so it runs on float,
complex (complex step) and object arrays of sympy expressions alike (the manufactured
forcing of :mod:`edema_verify.manufactured.axisym` is built with these very functions).

Finite strain, compressible neo-Hookean (2.11)::

    P = μ (F − F⁻ᵀ) + λ J (J − 1) F⁻ᵀ,     σ_e = P Fᵀ / J

Small strain (2.12): ε = sym H, σ = λ tr ε I + 2μ ε (P = σ).

Derived quantities (:func:`derived`) at Cartesian points X, about the ball's centre:
e_r = X/|X|, e_θ (polar angle from +z), e_φ; on the z axis φ = 0 is taken (e_θ = ±e_x,
e_φ = e_y: in an axisymmetric field every φ gives the same values there) and at the
centre the limit along +z (e_r = e_z, e_θ = e_x, e_φ = e_y). Stretch along e is |F e|
(small strain: 1 + e·ε·e), strain = stretch − 1; compressive stress along e is
p − n·σ_e·n with n = F e/|F e| (small strain: n = e); the principal ones are the
largest stretch √λ_max(FᵀF) (small: 1 + λ_max(ε)) and the largest eigenvalue of
p I − σ_e.
"""
from __future__ import annotations

import numpy as np

__all__ = ["transpose", "fill3", "eye_like", "cofactor", "det", "minors2", "det_minus_one", "inverse_transpose",
           "first_piola", "cauchy", "frame", "derived", "cylindrical_to_cartesian", "DERIVED_KEYS"]


def _m(x):
    """A scalar field as (..., 1, 1), for products with (..., 3, 3) (sympy scalars included)."""
    return np.asarray(x)[..., None, None]


def transpose(A):
    return np.swapaxes(A, -1, -2)


def fill3(entries: dict, shape) -> np.ndarray:
    """A (shape + (3, 3)) array with the given {(i, j): value} entries, zero elsewhere (the dtype
    of the values: float, complex or object)."""
    vals = [np.asarray(v) for v in entries.values()]
    A = np.zeros(tuple(shape) + (3, 3), dtype=np.result_type(*vals))
    for (i, j), v in zip(entries, vals):
        A[..., i, j] = v
    return A


def _stack3(rows):
    """A (..., 3, 3) array from nested lists of (...)-shaped entries."""
    vals = [np.asarray(v) for r in rows for v in r]
    shape = np.broadcast_shapes(*(v.shape for v in vals))
    return fill3({(i, j): vals[3 * i + j] for i in range(3) for j in range(3)}, shape)


def eye_like(H):
    """The identity with the shape and dtype of H (..., 3, 3)."""
    H = np.asarray(H)
    I = np.zeros(H.shape, dtype=H.dtype)
    for i in range(3):
        I[..., i, i] = 1
    return I


def cofactor(A):
    """cof A (= det A · A⁻ᵀ), entrywise."""
    a = lambda i, j: A[..., i, j]
    c = lambda i, j, k, l: a(i, j) * a(k, l) - a(i, l) * a(k, j)
    return _stack3([[c(1, 1, 2, 2), -c(1, 0, 2, 2), c(1, 0, 2, 1)],
                    [-c(0, 1, 2, 2), c(0, 0, 2, 2), -c(0, 0, 2, 1)],
                    [c(0, 1, 1, 2), -c(0, 0, 1, 2), c(0, 0, 1, 1)]])


def det(A):
    C = cofactor(A)
    return A[..., 0, 0] * C[..., 0, 0] + A[..., 0, 1] * C[..., 0, 1] + A[..., 0, 2] * C[..., 0, 2]


def minors2(H):
    """Sum of the principal 2×2 minors of H (the second invariant)."""
    h = lambda i, j: H[..., i, j]
    return (h(0, 0) * h(1, 1) - h(0, 1) * h(1, 0) + h(0, 0) * h(2, 2) - h(0, 2) * h(2, 0)
            + h(1, 1) * h(2, 2) - h(1, 2) * h(2, 1))


def trace(H):
    return H[..., 0, 0] + H[..., 1, 1] + H[..., 2, 2]


def det_minus_one(H):
    """J − 1 = det(I + H) − 1 = tr H + I₂(H) + det H, without cancellation."""
    return trace(H) + minors2(H) + det(H)


def inverse_transpose(H):
    """F⁻ᵀ for F = I + H."""
    return cofactor(eye_like(H) + H) / _m(1 + det_minus_one(H))


def _strain(H):
    return 0.5 * (H + transpose(H))


def first_piola(H, lam, mu, kinematics):
    """P(F), F = I + H (module docstring); the linear σ(ε) in small strain."""
    if kinematics == "small":
        e = _strain(H)
        return lam * _m(trace(e)) * eye_like(H) + 2 * mu * e
    I = eye_like(H)
    Jm1 = det_minus_one(H)
    J = 1 + Jm1
    # F − F⁻ᵀ = H + [(I₂ + det H) I + Hᵀ − cof H] / J  (no 1 − 1 cancellation)
    FmFiT = H + (_m(minors2(H) + det(H)) * I + transpose(H) - cofactor(H)) / _m(J)
    FiT = cofactor(I + H) / _m(J)
    return mu * FmFiT + _m(lam * J * Jm1) * FiT


def cauchy(H, lam, mu, kinematics):
    """Effective Cauchy stress σ_e = P Fᵀ / J (small strain: σ)."""
    P = first_piola(H, lam, mu, kinematics)
    if kinematics == "small":
        return P
    J = 1 + det_minus_one(H)
    return np.matmul(P, transpose(eye_like(H) + H)) / _m(J)


def frame(X):
    """(e_r, e_θ, e_φ), each (..., 3), at Cartesian points X (module docstring for the axis and centre)."""
    X = np.asarray(X, dtype=float)
    x, y, z = X[..., 0], X[..., 1], X[..., 2]
    rho = np.hypot(x, y)
    R = np.hypot(rho, z)
    on_axis = rho == 0
    c = np.where(on_axis, 1.0, x / np.where(on_axis, 1.0, rho))
    s = np.where(on_axis, 0.0, y / np.where(on_axis, 1.0, rho))
    centre = R == 0
    ct = np.where(centre, 1.0, z / np.where(centre, 1.0, R))          # cos θ
    st = np.where(centre, 0.0, rho / np.where(centre, 1.0, R))        # sin θ
    er = np.stack([st * c, st * s, ct], axis=-1)
    et = np.stack([ct * c, ct * s, -st], axis=-1)
    ep = np.stack([-s, c, 0.0 * c], axis=-1)
    return er, et, ep


def cylindrical_to_cartesian(X, u_rho, u_z, G, hoop, grad_p=None):
    """Cartesian u (..., 3) and ∇u (..., 3, 3) of an axisymmetric, torsion-free field at X from its
    cylindrical parts: u_ρ, u_z, the meridian gradient G (..., 2, 2) = [[∂ρu_ρ, ∂z u_ρ], [∂ρu_z, ∂z u_z]]
    and the hoop strain u_ρ/ρ (its limit ∂ρu_ρ on the axis, supplied by the caller). With
    ``grad_p`` (..., 2) = (∂ρ p, ∂z p) also the Cartesian ∇p."""
    X = np.asarray(X, dtype=float)
    rho = np.hypot(X[..., 0], X[..., 1])
    on_axis = rho == 0
    c = np.where(on_axis, 1.0, X[..., 0] / np.where(on_axis, 1.0, rho))
    s = np.where(on_axis, 0.0, X[..., 1] / np.where(on_axis, 1.0, rho))
    z0 = 0.0 * c
    u = np.stack([u_rho * c, u_rho * s, u_z], axis=-1)
    # ∇u = Q G_cyl Qᵀ, Q = [e_ρ e_φ e_z], G_cyl in (e_ρ, e_φ, e_z)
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
    """(strain, normal stress) along the reference unit vector e."""
    He = np.einsum("...ij,...j->...i", H, e)
    eHe = np.einsum("...i,...i->...", e, He)
    if kinematics == "small":
        return eHe, np.einsum("...i,...ij,...j->...", e, sigma, e)
    q = 2 * eHe + np.einsum("...i,...i->...", He, He)          # |F e|² − 1
    L = (1 + q) ** 0.5
    n = (e + He) / L[..., None]
    return q / (1 + L), np.einsum("...i,...ij,...j->...", n, sigma, n)


def derived(X, u, grad_u, p, lam, mu, kinematics) -> dict:
    """Every field of :data:`DERIVED_KEYS` at Cartesian points X (..., 3) from u (..., 3),
    ∇u (..., 3, 3) and p (...). Includes the radial keys of ``quantities.AT_KEYS`` ("u" is
    u·e_r, "f" is |X + u|), so a spherically symmetric field compares one-to-one with
    :func:`edema_verify.physics.derived`."""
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
