"""Constitutive law and derived quantities: the one place they live.

Strains are written with displacement gradients so that tiny deformations
lose no digits: ``er = u′ = f′ − 1`` and ``et = u/R = f/R − 1``; the stretches
are ``b = f′ = 1 + er`` and ``a = f/R = 1 + et``, the dilation ``J = a² b``.

Finite strain, compressible neo-Hookean (2.11) → (4.4), (4.5)::

    S_RR = [μ (b² − 1) + λ J (J − 1)] / b,    S_ΘΘ = [μ (a² − 1) + λ J (J − 1)] / a

Small strain (2.12)::

    σ_rr = λ (er + 2 et) + 2 μ er,            σ_θθ = λ (er + 2 et) + 2 μ et

Fluid coefficients (MODEL.md §1, divided by R²): mobility m̂ = R²J/(f′² R²) = a²/b,
capacity Ĵ = J = a² b and pressure coupling ĉ = f²/R² = a²; all three are 1 in
small strain. Every function is complex-step safe (no branches on values).
"""
from __future__ import annotations

import numpy as np

__all__ = ["CENTRE", "centre_regular", "strains", "stresses", "stress_derivatives", "radial_strain_from_stress", "fluid_coefficients",
           "fluid_derivatives", "cauchy_stresses", "derived", "periphery_maxima", "DERIVED_KEYS"]


def strains(R, u, du):
    """(er, et) = (u′, u/R) with the regular limit u/R → u′(0) at R = 0."""
    R = np.asarray(R, dtype=float)
    safe = np.where(R > 0, R, 1.0)
    return du, np.where(R > 0, u / safe, du)


#: below this radius u/R is taken from the regular expansion (:func:`centre_regular`)
CENTRE = 1e-4


def centre_regular(R, u, du, du0):
    """u with u/R replaced, for 0 < R < CENTRE, by the regular expansion of an odd u:
    u/R = (2u′(0) + u′(R))/3 + O(R⁴) (u = aR + bR³ + …). A quotient of two tiny numbers
    would carry the evaluation's absolute rounding ÷ R (1e-10 of the strain at R ≈ 1e-7)."""
    R = np.asarray(R, dtype=float)
    near = (R > 0) & (R < CENTRE)
    if not np.any(near):
        return u
    return np.where(near, R * (2.0 * du0 + du) / 3.0, u)


def _dilation_minus_one(er, et):
    return er + et * (2.0 + et) * (1.0 + er)


def stresses(er, et, lam, mu, kinematics):
    """Radial and hoop stress: first Piola–Kirchhoff (finite) or linear Cauchy (small)."""
    if kinematics == "small":
        tr = er + 2.0 * et
        return lam * tr + 2.0 * mu * er, lam * tr + 2.0 * mu * et
    a, b = 1.0 + et, 1.0 + er
    Jm1 = _dilation_minus_one(er, et)
    g = lam * (1.0 + Jm1) * Jm1
    return (mu * er * (2.0 + er) + g) / b, (mu * et * (2.0 + et) + g) / a


def stress_derivatives(er, et, lam, mu, kinematics):
    """∂(S_RR, S_ΘΘ)/∂(er, et) as ``(dSrr_der, dSrr_det, dStt_der, dStt_det)``."""
    if kinematics == "small":
        one = np.ones_like(np.asarray(er, dtype=float) + np.asarray(et, dtype=float))
        return (lam + 2 * mu) * one, 2 * lam * one, lam * one, (2 * lam + 2 * mu) * one
    a, b = 1.0 + et, 1.0 + er
    Jm1 = _dilation_minus_one(er, et)
    J = 1.0 + Jm1
    g = lam * J * Jm1
    dg = lam * (2.0 * J - 1.0)
    Srr_num = mu * er * (2.0 + er) + g
    Stt_num = mu * et * (2.0 + et) + g
    dSrr_db = (2.0 * mu * b + dg * a * a) / b - Srr_num / (b * b)
    dSrr_da = dg * 2.0 * a
    dStt_da = (2.0 * mu * a + dg * 2.0 * a * b) / a - Stt_num / (a * a)
    dStt_db = dg * a
    return dSrr_db, dSrr_da, dStt_db, dStt_da


def radial_strain_from_stress(et, Srr, lam, mu, kinematics):
    """Invert S_RR(er, et) = Srr for er (the physical root, f′ > 0).

    Finite strain: with a = 1 + et, A = μ + λa⁴, B = S + λa², the stretch solves
    A b² − B b − μ = 0; in er = b − 1 this is A er² + (2A − B) er + C = 0 with
    C = λa² et (2 + et) − S, solved without cancellation. Small strain: linear.
    """
    if kinematics == "small":
        return (Srr - 2.0 * lam * et) / (lam + 2.0 * mu)
    a2 = (1.0 + et) ** 2
    A = mu + lam * a2 * a2
    B = Srr + lam * a2
    C = lam * a2 * et * (2.0 + et) - Srr
    beta = 2.0 * A - B
    sq = np.sqrt(B * B + 4.0 * A * mu)
    pos = np.real(beta) > 0
    return np.where(pos, -2.0 * C / np.where(pos, beta + sq, 1.0), (sq - beta) / (2.0 * A))


def fluid_coefficients(er, et, kinematics):
    """(m̂, Ĵ, ĉ) = (a²/b, a²b, a²) for finite strain, (1, 1, 1) for small strain."""
    if kinematics == "small":
        one = 1.0 + 0.0 * (er + et)
        return one, one, one
    a, b = 1.0 + et, 1.0 + er
    return a * a / b, a * a * b, a * a


def fluid_derivatives(er, et, kinematics):
    """∂(m̂, Ĵ, ĉ)/∂(er, et) as ``((dm_der, dm_det), (dJ_der, dJ_det), (dc_der, dc_det))``."""
    z = np.zeros_like(np.asarray(er) + np.asarray(et))
    if kinematics == "small":
        return (z, z), (z, z), (z, z)
    a, b = 1.0 + et, 1.0 + er
    return (-a * a / (b * b), 2.0 * a / b), (a * a, 2.0 * a * b), (z, 2.0 * a)


def cauchy_stresses(er, et, lam, mu, kinematics):
    """Effective Cauchy stresses σ_rr = S_RR f′/J, σ_θθ = S_ΘΘ (f/R)/J (small strain: σ itself)."""
    Srr, Stt = stresses(er, et, lam, mu, kinematics)
    if kinematics == "small":
        return Srr, Stt
    a, b = 1.0 + et, 1.0 + er
    J = a * a * b
    return Srr * b / J, Stt * a / J


DERIVED_KEYS = ("p", "f", "u", "J", "strain_r", "strain_t", "stretch_r", "stretch_t",
                "sigma_rr", "sigma_tt", "compressive_stress_r", "compressive_stress_t")


def derived(R, u, du, p, lam, mu, kinematics):
    """All derived fields of MODEL.md §4 from (R, u, u′, p).

    Compressive stresses are −e·σ·e = p − σ_e (positive = compressive). In small
    strain the dilation is 1 + ∇·u.
    """
    R = np.asarray(R, dtype=float)
    er, et = strains(R, u, du)
    srr, stt = cauchy_stresses(er, et, lam, mu, kinematics)
    J = 1.0 + (er + 2.0 * et if kinematics == "small" else _dilation_minus_one(er, et))
    return {"p": p, "f": R + u, "u": u, "J": J, "strain_r": er, "strain_t": et,
            "stretch_r": 1.0 + er, "stretch_t": 1.0 + et, "sigma_rr": srr, "sigma_tt": stt,
            "compressive_stress_r": p - srr, "compressive_stress_t": p - stt}


def periphery_maxima(fields_at, R_lo: float, R_hi: float = 1.0, samples: int = 801, zooms: int = 4,
                     points: int = 41) -> dict:
    """Fig 4 maxima over the periphery R_lo < R ≤ R_hi (the value at R_lo is the limit from the right).

    ``fields_at(R)`` returns the :func:`derived` dict. Each maximum is located on a
    sample grid and, when interior, polished by ``zooms`` rounds of a finer grid
    around the best point (all four maxima share one evaluation per round): the
    bracket shrinks ×20 per round, to 1.6e-8 (R_hi − R_lo) after four, so the located
    maximum is exact to |f″| · 3e-17 (R_hi − R_lo)².
    """
    keys = (("compressive_stress_r", "max_compressive_stress_r"), ("compressive_stress_t", "max_compressive_stress_t"),
            ("stretch_r", "max_stretch_r"), ("stretch_t", "max_stretch_t"))
    Rs = np.linspace(R_lo, R_hi, samples)
    base = fields_at(Rs)
    best, brackets = {}, {}
    for key, name in keys:
        v = np.asarray(base[key])
        k = int(np.argmax(v))
        best[name] = float(v[k])
        if 0 < k < samples - 1:
            brackets[name] = (key, Rs[k - 1], Rs[k + 1])
    for _ in range(zooms if brackets else 0):
        grids = {name: np.linspace(lo, hi, points) for name, (key, lo, hi) in brackets.items()}
        allx = np.concatenate(list(grids.values()))
        F = fields_at(allx)
        off = 0
        for name, x in grids.items():
            key = brackets[name][0]
            f = np.asarray(F[key])[off:off + points]
            off += points
            j = int(np.argmax(f))
            best[name] = max(best[name], float(f[j]))
            brackets[name] = (key, x[max(j - 1, 0)], x[min(j + 1, points - 1)])
    return best
