"""The paper's claims (MODEL.md §6, plus claims 8 and 9): one verdict function per claim.

Each function takes the measured numbers and returns the claims-table row
``{claim, paper, measured, verdict, evidence}``; the thresholds are stated in the
function, and tests feed every function numbers on both sides of them. The
verdict is one of ``holds``, ``holds only in part``, ``does not hold``: a claim
the model does not bear out is a finding, reported with its numbers.
"""
from __future__ import annotations

import numpy as np

__all__ = ["claim1", "claim2", "claim3", "claim4a", "claim4b", "claim4c", "claim4d", "claim4e", "claim5",
           "claim6", "claim7", "claim8", "claim9", "VERDICTS"]

VERDICTS = ("holds", "holds only in part", "does not hold")


def _row(num, words, measured, verdict, evidence):
    assert verdict in VERDICTS
    return {"claim": num, "paper": words, "measured": measured, "verdict": verdict, "evidence": evidence}


def claim1(max_p_minus_Y, min_p, n_cases):
    """p ≤ Ȳ and p ≥ 0 everywhere (to 1e-10 of Ȳ)."""
    return _row("1", "Steady p ≤ Ȳ everywhere; p ≥ 0 for Ȳ ≥ 0",
                f"max(p − Ȳ) = {max_p_minus_Y:.2e}, min p = {min_p:.2e} over {n_cases} scenes "
                "(fig3 at Γ̄ = 0.01…100 in both kinematics, stiff cases with Lp̄ to 1e6, Γ̄ 0…∞, Ȳ to 3)",
                "holds" if max_p_minus_Y <= 1e-10 and min_p >= -1e-10 else "does not hold", "claims.csv, fig3.png")


def claim2(small_ratio, large_gap):
    """Lp̄ ≤ 1e-2: max p/(Lp̄ Ȳ) < 0.2 (the small-Lp̄ limit with p(1) = 0 is 1/6);
    Lp̄ ≥ 1e2: 1 − p(0)/Ȳ < 0.25."""
    ok_s, ok_l = small_ratio < 0.2, large_gap < 0.25
    return _row("2", "Lp̄ ≪ 1: p stays O(Lp̄ Ȳ); Lp̄ ≫ 1: p approaches Ȳ",
                f"max p/(Lp̄ Ȳ) = {small_ratio:.4f} for Lp̄ ≤ 1e-2 (1/6 is the small-Lp̄ limit with p(1) = 0); "
                f"1 − p(0)/Ȳ ≤ {large_gap:.2e} for Lp̄ ≥ 1e2 (constant Lp̄, Γ̄ = ∞)",
                "holds" if ok_s and ok_l else ("holds only in part" if ok_s or ok_l else "does not hold"), "claims.csv")


def claim3(gammas, p1):
    """p(1) falls monotonically with Γ̄ and is < 1e-6 at the largest Γ̄."""
    order = np.argsort(gammas)
    g, p = np.asarray(gammas)[order], np.asarray(p1)[order]
    mono = bool(np.all(np.diff(p) < 0))
    return _row("3", "Γ̄ → ∞ reduces (3.7) to p(1) = 0", "; ".join(f"Γ̄={a:g}: p(1)={b:.3e}" for a, b in zip(g, p)),
                "holds" if mono and p[-1] < 1e-6 else "does not hold", "claims.csv")


def claim4a(gammas, max_strain):
    mono = bool(np.all(np.diff(np.asarray(max_strain)[np.argsort(gammas)]) > 0))
    return _row("4a", "Fig 3: larger Γ̄ gives larger strains",
                "max |strain| over Γ̄ = " + ", ".join(f"{s:.4f}" for s in np.asarray(max_strain)[np.argsort(gammas)]),
                "holds" if mono else "does not hold", "fig3.png")


def claim4b(gammas, max_compressive):
    order = np.argsort(gammas)
    c = np.asarray(max_compressive)[order]
    g = np.asarray(gammas)[order]
    mono = bool(np.all(np.diff(c) <= 0))
    falls = c[-1] < c[0]
    return _row("4b", "Fig 3/4: larger Γ̄ gives smaller compressive stress",
                f"periphery max radial compressive stress from {c[0]:.4f} (Γ̄={g[0]:g}) to {c[-1]:.4f} "
                f"(Γ̄={g[-1]:g}), monotone: {mono}",
                "holds" if mono else ("holds only in part" if falls else "does not hold"), "fig4.png")


def claim4c(J0, J1):
    centre, outer = all(j > 1 for j in J0), all(j < 1 for j in J1)
    return _row("4c", "the centre swells (J > 1), the outer region is compressed (J < 1)",
                "J(0) = " + ", ".join(f"{j:.4f}" for j in J0) + "; J(1) = " + ", ".join(f"{j:.4f}" for j in J1),
                "holds" if centre and outer else ("holds only in part" if centre or outer else "does not hold"),
                "fig3.png")


def claim4d(min_hoop_strain):
    return _row("4d", "the whole tissue is stretched circumferentially",
                "min over 0<R<1 of f/R − 1: " + ", ".join(f"{s:.2e}" for s in min_hoop_strain),
                "holds" if all(s > 0 for s in min_hoop_strain) else "does not hold", "fig3.png")


def claim4e(gammas, p0_over_Y):
    lo, hi = min(p0_over_Y), max(p0_over_Y)
    return _row("4e", "regardless of Γ̄, p approaches Ȳ in the centre",
                "p(0)/Ȳ = " + ", ".join(f"{p:.4f}" for p in p0_over_Y) + " for Γ̄ = " + ", ".join(f"{g:g}" for g in gammas),
                "holds" if lo > 0.9 else ("holds only in part" if hi > 0.9 else "does not hold"),
                "fig3.png (the damaged core R < 0.2 with Lp̄ = 10 has √Lp̄·0.2 ≈ 0.63, too small for p to reach Ȳ)")


def claim5(early):
    """``early``: (Lp̄, exact e(0,t)/(Lp̄Ȳt) at t = 1e-7, 1e-6, 1e-5, t where the ratio falls below 0.9).
    Holds if the ratio is within 1 % of 1 at t = 1e-7 for every Lp̄."""
    return _row("5", "Early times: e = Lp̄ Ȳ t (A.5)",
                "; ".join(f"Lp̄={L:g}: exact e(0,t)/(Lp̄Ȳt) = {q[0]:.4f}, {q[1]:.4f}, {q[2]:.4f} at t = 1e-7, 1e-6, "
                          f"1e-5; below 0.9 from t ≈ {tb:.2g}" for L, q, tb in early),
                "holds" if all(abs(q[0] - 1) < 0.01 for _, q, _ in early) else "does not hold",
                "fig5.png: the linear regime holds as t → 0 but shrinks as Lp̄ grows")


def claim6(low_slope, high_slope, tss_times_Lp, t_ss_low, agreement):
    """Constant for Lp̄ ≪ 1: |slope of log t_ss| < 0.05; 1.25/Lp̄ for Lp̄ ≫ 1: slope within 0.2 of
    −1 and t_ss·Lp̄ within 0.25 of 1.25."""
    const_ok = abs(low_slope) < 0.05
    scal_ok = abs(high_slope + 1) < 0.2 and all(abs(x - 1.25) < 0.25 for x in tss_times_Lp)
    return _row("6", "t_ss is constant for Lp̄ ≪ 1 and t_ss ≈ 1.25/Lp̄ for Lp̄ ≫ 1",
                f"slope of log t_ss over Lp̄ ≤ 0.1: {low_slope:.3f} (t_ss ≈ {t_ss_low:.4f}); over Lp̄ ≥ 100: "
                f"{high_slope:.2f}, with t_ss·Lp̄ = " + ", ".join(f"{x:.3g}" for x in tss_times_Lp) +
                f"; method of lines and the exact reference agree to {agreement:.1e}",
                "holds" if const_ok and scal_ok else ("holds only in part" if const_ok or scal_ok else "does not hold"),
                "fig6.png: for Lp̄ ≫ 1 the model's t_ss falls faster than 1/Lp̄ (the confined sphere barely "
                "dilates, so p equilibrates on a faster scale); the paper's 1.25/Lp̄ fit is not reproduced"
                if not scal_ok else "fig6.png")


def claim7(max_strain, max_rel_diff):
    """Qualitative agreement: the finite/small-strain difference of stretch − 1 and of the
    compressive stresses stays below 50 % of the small-strain value."""
    return _row("7", "Fig 7: finite and small-strain models agree qualitatively at strains above 5 %",
                f"max strain {max_strain:.3f}; max relative difference of stretch−1 / compressive stress between "
                f"the models {max_rel_diff:.2f} (Γ̄ = 0.01, 1, 100)",
                "holds" if max_rel_diff < 0.5 else "holds only in part", "fig7.png")


def claim8(H, stress, stretch):
    """With Γ, K, R_d/H and the dimensional Lp fixed, as H grows the dominant damage moves
    from stress to stretch: holds if the periphery max compressive stress falls and the
    max stretch − 1 rises monotonically in H (so their ratio moves from stress to stretch);
    in part if only the ratio (stretch − 1)/compressive stress rises monotonically."""
    H, s, e = (np.asarray(v, dtype=float) for v in (H, stress, stretch))
    order = np.argsort(H)
    H, s, e = H[order], s[order], e[order] - 1.0
    falls, rises = bool(np.all(np.diff(s) < 0)), bool(np.all(np.diff(e) > 0))
    ratio = e / np.where(np.abs(s) > 0, np.abs(s), np.nan)
    ratio_up = bool(np.all(np.diff(ratio) > 0))
    verdict = "holds" if falls and rises else ("holds only in part" if ratio_up or falls or rises else "does not hold")
    return _row("8", "Γ, K and the relative damage fixed: as H grows the dominant damage moves from stress to "
                     "stretch (Discussion)",
                f"H = {H[0] * 1e3:g}…{H[-1] * 1e3:g} mm: max compressive stress {s[0]:.3g} → {s[-1]:.3g} "
                f"(monotone fall: {falls}); max stretch − 1 {e[0]:.3g} → {e[-1]:.3g} (monotone rise: {rises})",
                verdict, "claim8.csv (the H sweep)")


def claim9(t_ss_seconds, labels, days=3 * 86400.0):
    """Swelling evolves over 1e2–1e4 s (1 min – 1 h), far faster than the days of maximal edema:
    holds if every t_ss is within [1e2, 1e4] s, in part if all are below 6 h but not all in
    that band, does not hold otherwise."""
    t = np.asarray(t_ss_seconds, dtype=float)
    band = bool(np.all((t >= 1e2) & (t <= 1e4)))
    fast = bool(np.all(t < 6 * 3600.0))
    return _row("9", "With Table 2 values swelling evolves over 1e2–1e4 s (1 min – 1 h), far faster than the "
                     "days to maximal edema: biology, not mechanics, sets the rate (§3.2, App. A)",
                "t_ss = " + "; ".join(f"{lab}: {x:.3g} s" for lab, x in zip(labels, t)) +
                f" (max {t.max() / 3600:.2g} h, against {days / 86400:g} days)",
                "holds" if band and fast else ("holds only in part" if fast else "does not hold"), "claims.csv")
