"""The weak forms of the lesion problem, written once in terms of a 3×3 displacement gradient.
(Scratch reconstruction of the other engineer's module as read at 15:55, for testing fem3d only.)
"""
from __future__ import annotations

import numpy as np

from edema_verify import physics3d as ph

__all__ = ["axisym_gradient", "axisym_vector", "flux", "dflux", "source", "dsource", "stress", "dstress",
           "robin_factor", "drobin_factor", "contract", "dot"]


def _s(x):
    return np.asarray(x)[..., None, None]


def contract(A, B):
    return np.sum(np.sum(A * B, axis=-1), axis=-1)


def dot(a, b):
    return np.sum(a * b, axis=-1)


def _mv(A, x):
    return np.sum(A * np.asarray(x)[..., None, :], axis=-1)


def axisym_gradient(u_rho, u_z, grad_rho, grad_z, rho):
    entries = {(0, 0): grad_rho[0], (0, 1): grad_rho[1], (1, 0): grad_z[0], (1, 1): grad_z[1], (2, 2): u_rho / rho}
    return ph.fill3(entries, np.shape(u_rho / rho))


def axisym_vector(a_rho, a_z):
    a_rho, a_z = np.asarray(a_rho), np.asarray(a_z)
    out = np.zeros(np.broadcast_shapes(a_rho.shape, a_z.shape) + (3,), dtype=np.result_type(a_rho, a_z))
    out[..., 0], out[..., 1] = a_rho, a_z
    return out


def _dcof(F, dF):
    return ph.cofactor(F + dF) - ph.cofactor(F) - ph.cofactor(dF)


def _F(H):
    return ph.eye_like(H) + H


def flux(H, gp, kinematics):
    if kinematics == "small":
        return gp
    C = ph.cofactor(_F(H))
    return _mv(ph.transpose(C), _mv(C, gp)) / np.asarray(1 + ph.det_minus_one(H))[..., None]


def dflux(H, gp, dH, dgp, kinematics):
    if kinematics == "small":
        return dgp
    F = _F(H)
    C = ph.cofactor(F)
    J = 1 + ph.det_minus_one(H)
    dC = _dcof(F, dH)
    dJ = contract(C, dH)
    Cg = _mv(C, gp)
    out = _mv(ph.transpose(dC), Cg) + _mv(ph.transpose(C), _mv(dC, gp)) + _mv(ph.transpose(C), _mv(C, dgp))
    return out / np.asarray(J)[..., None] - _mv(ph.transpose(C), Cg) * np.asarray(dJ / J ** 2)[..., None]


def source(H, p, Lp, Y, kinematics):
    if kinematics == "small":
        return Lp * (Y - p)
    return (1 + ph.det_minus_one(H)) * Lp * (Y - p)


def dsource(H, p, Lp, Y, dH, dp, kinematics):
    if kinematics == "small":
        return -Lp * dp
    J = 1 + ph.det_minus_one(H)
    dJ = contract(ph.cofactor(_F(H)), dH)
    return Lp * (dJ * (Y - p) - J * dp)


def stress(H, p, lam, mu, kinematics):
    P = ph.first_piola(H, lam, mu, kinematics)
    if kinematics == "small":
        return P - _s(p) * ph.eye_like(H)
    return P - _s(p) * ph.cofactor(_F(H))


def dstress(H, p, lam, mu, dH, dp, kinematics):
    if kinematics == "small":
        return ph.first_piola(dH, lam, mu, "small") - _s(dp) * ph.eye_like(dH)
    F = _F(H)
    C = ph.cofactor(F)
    dC = _dcof(F, dH)
    Jm1 = ph.det_minus_one(H)
    J = 1 + Jm1
    dJ = contract(C, dH)
    dP = mu * dH - mu * (dC / _s(J) - C * _s(dJ / J ** 2)) + lam * (C * _s(dJ) + _s(Jm1) * dC)
    return dP - _s(dp) * C - _s(p) * dC


def robin_factor(H, N, kinematics):
    if kinematics == "small":
        return 1 + 0 * N[..., 0]
    CN = _mv(ph.cofactor(_F(H)), N)
    return dot(CN, CN) ** 0.5


def drobin_factor(H, N, dH, kinematics):
    if kinematics == "small":
        return 0 * N[..., 0]
    F = _F(H)
    CN = _mv(ph.cofactor(F), N)
    return dot(CN, _mv(_dcof(F, dH), N)) / dot(CN, CN) ** 0.5
