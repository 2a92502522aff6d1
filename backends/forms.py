"""The weak forms of the lesion problem, written once in terms of a 3×3 displacement gradient.

With H = ∇u (F = I + H, J = det F, trailing axes (..., 3, 3)), ∇p (..., 3), test
functions q (mass) and v (momentum), the residual convention of
:mod:`edema_verify.lesions` becomes, in the reference configuration,

    R_p(q) = ∫ Q·∇q − (s + q_m) q dV + ∮ Γ R (p − p_outer) q dS,
    R_u(v) = ∫ T : ∇v − b·v dV,

    Q = J F⁻¹F⁻ᵀ ∇p = cof(F)ᵀ cof(F) ∇p / J    (Lagrangian Darcy flux; small strain ∇p)
    s = J Lp (Y − p)                           (capillary source; small strain Lp (Y − p))
    T = P − p J F⁻ᵀ = P − p cof F              (total first Piola stress; small strain σ − p I)
    R = J |F⁻ᵀN| = |cof(F) N|                  (area ratio of the Robin flux; small strain 1)

P is :func:`edema_verify.physics3d.first_piola` (the one place of the law). Every
function here also has a directional derivative (``d*``: the Newton tangent, in the
directions dH, dp, d∇p), so the small-strain solve (linear: one Newton step from
zero) and a finite-strain Newton use the same pieces. A backend supplies H and ∇p
from its own geometry: :func:`axisym_gradient` for the meridian plane (frame (ρ, z, φ),
hoop strain u_ρ/ρ in slot (2, 2), dV = ρ dρ dz up to 2π), Cartesian gradients in 3-D.
The functions use only indexing and arithmetic, so they accept sympy object arrays
(the manufactured forcing is derived from them).
"""
from __future__ import annotations

import numpy as np

from edema_verify import physics3d as ph

__all__ = ["axisym_gradient", "axisym_vector", "at_state", "flux", "dflux", "source", "dsource", "stress", "dstress",
           "robin_factor", "drobin_factor", "contract", "dot"]


def _s(x):
    return np.asarray(x)[..., None, None]


def contract(A, B):
    """A : B over the trailing 3×3 axes."""
    return np.sum(np.sum(A * B, axis=-1), axis=-1)


def dot(a, b):
    return np.sum(a * b, axis=-1)


def _mv(A, x):
    return np.sum(A * np.asarray(x)[..., None, :], axis=-1)


def axisym_gradient(u_rho, u_z, grad_rho, grad_z, rho):
    """H (..., 3, 3) of an axisymmetric, torsion-free displacement in the frame (ρ, z, φ):
    [[∂ρu_ρ, ∂z u_ρ, 0], [∂ρu_z, ∂z u_z, 0], [0, 0, u_ρ/ρ]] (grad_* = (∂ρ, ∂z) pairs; ρ > 0)."""
    entries = {(0, 0): grad_rho[0], (0, 1): grad_rho[1], (1, 0): grad_z[0], (1, 1): grad_z[1], (2, 2): u_rho / rho}
    return ph.fill3(entries, np.shape(u_rho / rho))


def axisym_vector(a_rho, a_z):
    """A meridian vector (a_ρ, a_z) as (..., 3) in the frame (ρ, z, φ)."""
    a_rho, a_z = np.asarray(a_rho), np.asarray(a_z)
    out = np.zeros(np.broadcast_shapes(a_rho.shape, a_z.shape) + (3,), dtype=np.result_type(a_rho, a_z))
    out[..., 0], out[..., 1] = a_rho, a_z
    return out


def _dcof(F, dF):
    """Directional derivative of cof at F along dF (cof is quadratic: exact polarisation)."""
    return ph.cofactor(F + dF) - ph.cofactor(F) - ph.cofactor(dF)


def _F(H):
    return ph.eye_like(H) + H


def at_state(H, dH=None) -> dict:
    """The kinematic pieces the finite-strain forms share at H: F, cof F =: C, J − 1, J, and along
    ``dH`` (any leading axes broadcasting against H's) dC and dJ = C : dH. Computed once and passed
    as ``at`` to :func:`dflux`, :func:`dsource`, :func:`dstress`, which compute them otherwise."""
    F = _F(H)
    C = ph.cofactor(F)
    Jm1 = ph.det_minus_one(H)
    out = {"F": F, "C": C, "Jm1": Jm1, "J": 1 + Jm1}
    if dH is not None:
        out["dC"], out["dJ"] = _dcof(F, dH), contract(C, dH)
    return out


# ---- mass ---------------------------------------------------------------
def flux(H, gp, kinematics):
    """Q = J F⁻¹F⁻ᵀ ∇p (small strain: ∇p)."""
    if kinematics == "small":
        return gp
    C = ph.cofactor(_F(H))
    return _mv(ph.transpose(C), _mv(C, gp)) / np.asarray(1 + ph.det_minus_one(H))[..., None]


def dflux(H, gp, dH, dgp, kinematics, at=None):
    """dQ along (dH, d∇p) (``at``: :func:`at_state` of (H, dH))."""
    if kinematics == "small":
        return dgp
    at = at_state(H, dH) if at is None else at
    C, J, dC, dJ = at["C"], at["J"], at["dC"], at["dJ"]
    Cg = _mv(C, gp)
    out = _mv(ph.transpose(dC), Cg) + _mv(ph.transpose(C), _mv(dC, gp)) + _mv(ph.transpose(C), _mv(C, dgp))
    return out / np.asarray(J)[..., None] - _mv(ph.transpose(C), Cg) * np.asarray(dJ / J ** 2)[..., None]


def source(H, p, Lp, Y, kinematics):
    """s = J Lp (Y − p) (small strain: Lp (Y − p))."""
    if kinematics == "small":
        return Lp * (Y - p)
    return (1 + ph.det_minus_one(H)) * Lp * (Y - p)


def dsource(H, p, Lp, Y, dH, dp, kinematics, at=None):
    """ds along (dH, dp) (``at``: :func:`at_state` of (H, dH))."""
    if kinematics == "small":
        return -Lp * dp
    at = at_state(H, dH) if at is None else at
    J, dJ = at["J"], at["dJ"]
    return Lp * (dJ * (Y - p) - J * dp)


# ---- momentum -----------------------------------------------------------
def stress(H, p, lam, mu, kinematics):
    """T = P − p cof F (small strain: σ(ε) − p I)."""
    P = ph.first_piola(H, lam, mu, kinematics)
    if kinematics == "small":
        return P - _s(p) * ph.eye_like(H)
    return P - _s(p) * ph.cofactor(_F(H))


def dstress(H, p, lam, mu, dH, dp, kinematics, at=None):
    """dT along (dH, dp) (``at``: :func:`at_state` of (H, dH)). Finite: P = μ F − μ cof F / J
    + λ (J − 1) cof F, so dP = μ dH − μ (dcof/J − cof dJ/J²) + λ (dJ cof + (J − 1) dcof)."""
    if kinematics == "small":
        return ph.first_piola(dH, lam, mu, "small") - _s(dp) * ph.eye_like(dH)
    at = at_state(H, dH) if at is None else at
    C, dC, Jm1, J, dJ = at["C"], at["dC"], at["Jm1"], at["J"], at["dJ"]
    dP = mu * dH - mu * (dC / _s(J) - C * _s(dJ / J ** 2)) + lam * (C * _s(dJ) + _s(Jm1) * dC)
    return dP - _s(dp) * C - _s(p) * dC


# ---- Robin outflow --------------------------------------------------------
def robin_factor(H, N, kinematics):
    """R = J |F⁻ᵀN| = |cof(F) N| (small strain: 1)."""
    if kinematics == "small":
        return 1 + 0 * N[..., 0]
    CN = _mv(ph.cofactor(_F(H)), N)
    return dot(CN, CN) ** 0.5


def drobin_factor(H, N, dH, kinematics):
    """dR along dH."""
    if kinematics == "small":
        return 0 * N[..., 0]
    F = _F(H)
    CN = _mv(ph.cofactor(F), N)
    return dot(CN, _mv(_dcof(F, dH), N)) / dot(CN, CN) ** 0.5
