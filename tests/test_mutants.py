"""Tests written to kill surviving mutants of the mutation run (issue #25, item 3; ``tools/mutation.py``).

Each test checks numbers that follow from the model, written down independently of the code under
test (linear elasticity, the Cauchy stress of the compressible neo-Hookean solid, hand-integrable
integrals, exact power laws), and its docstring names the mutants it kills (mutmut 3.10 names, as
``module.x_function__mutmut_N``) and why the bug would matter. The material constants avoid
λ + 2μ = 1 and other coincidences under which a wrong operator gives the right number.
"""
import math
import re
import types

import numpy as np
import pytest

from edema_verify import norms, physics

LAM, MU = 2.3, 0.7            # λ + 2μ = 3.7, λ/μ irrational-looking: no accidental identities


def _neo_hookean_cauchy(er, et, lam, mu):
    """σ = (μ/J)(B − I) + λ(J − 1) I for the compressible neo-Hookean solid (B = F Fᵀ), in the
    principal directions: σ_rr = μ(b² − 1)/J + λ(J − 1), σ_θθ = μ(a² − 1)/J + λ(J − 1)."""
    a, b = 1.0 + et, 1.0 + er
    J = a * a * b
    return mu * (b * b - 1) / J + lam * (J - 1), mu * (a * a - 1) / J + lam * (J - 1)


# ----------------------------------------------------------------------------------- physics

ER = np.array([0.12, -0.05, 0.3, 1e-3])
ET = np.array([-0.04, 0.08, 0.2, -2e-3])


def test_small_strain_cauchy_stresses_are_linear_elasticity():
    """Kills physics.x_cauchy_stresses__mutmut_6, _13, _14 (small strain returning the finite-strain
    stresses, or the linear stresses rescaled by b/J and a/J). Small-strain runs report σ, and the
    compressive stresses p − σ of Fig 4; the existing test only compares both kinematics in the
    ε → 0 limit, where the wrong branch agrees to first order."""
    tr = ER + 2 * ET
    srr, stt = physics.cauchy_stresses(ER, ET, LAM, MU, "small")
    np.testing.assert_allclose(srr, LAM * tr + 2 * MU * ER, rtol=1e-14, atol=0)
    np.testing.assert_allclose(stt, LAM * tr + 2 * MU * ET, rtol=1e-14, atol=0)


def test_finite_cauchy_stresses_are_neo_hookean():
    """Kills physics.x_cauchy_stresses__mutmut_18 (b = 1 − er), _25 (σ_θθ = S_ΘΘ a J) and _26
    (σ_θθ = S_ΘΘ / a / J): the finite-strain Cauchy stresses against σ = (μ/J)(B − I) + λ(J − 1)I,
    which the Piola conversion must reproduce. The existing hand value is isotropic (a = b), where
    only the radial component was checked."""
    srr, stt = physics.cauchy_stresses(ER, ET, LAM, MU, "finite")
    ref_rr, ref_tt = _neo_hookean_cauchy(ER, ET, LAM, MU)
    np.testing.assert_allclose(srr, ref_rr, rtol=1e-13, atol=1e-16)
    np.testing.assert_allclose(stt, ref_tt, rtol=1e-13, atol=1e-16)


@pytest.mark.parametrize("kin", ["small", "finite"])
def test_derived_fields_from_a_known_displacement(kin):
    """Kills physics.x_derived__mutmut_2, _7 (R lost: u/R replaced by u′ everywhere, f = NaN),
    _27, _29, _31, _33, _34 (small-strain dilation wrong: J = 1 + er + 2et is the linearised
    volume change), _43 (f = R − u), _54, _55, _58, _59 (the stretches 1 + er, 1 + u/R), _60–_63
    (σ under the wrong key) and _69 (hoop compressive stress p + σ_θθ). Every derived field of
    MODEL.md §4 is checked for u = 0.05R − 0.02R³, p = 1 − R²; these are the fields of Fig 4 and of
    the result files, so any of these bugs would publish a wrong number."""
    R = np.array([0.0, 0.1, 0.35, 0.6, 1.0])
    u = 0.05 * R - 0.02 * R ** 3
    du = 0.05 - 0.06 * R ** 2
    p = 1.0 - R ** 2
    d = physics.derived(R, u, du, p, LAM, MU, kin)
    er = du
    et = np.where(R > 0, u / np.where(R > 0, R, 1.0), du)        # u/R → u′(0) at the centre
    assert et[0] == 0.05
    J = 1 + er + 2 * et if kin == "small" else (1 + et) ** 2 * (1 + er)
    if kin == "small":
        srr, stt = LAM * (er + 2 * et) + 2 * MU * er, LAM * (er + 2 * et) + 2 * MU * et
    else:
        srr, stt = _neo_hookean_cauchy(er, et, LAM, MU)
    expect = {"p": p, "f": R + u, "u": u, "J": J, "strain_r": er, "strain_t": et, "stretch_r": 1 + er,
              "stretch_t": 1 + et, "sigma_rr": srr, "sigma_tt": stt, "compressive_stress_r": p - srr,
              "compressive_stress_t": p - stt}
    assert set(d) == set(physics.DERIVED_KEYS) == set(expect)
    for k, v in expect.items():
        np.testing.assert_allclose(d[k], v, rtol=1e-13, atol=1e-15, err_msg=k)


def test_small_strain_radial_strain_inverts_the_linear_law():
    """Kills physics.x_radial_strain_from_stress__mutmut_4 ((S − 2λet)·(λ + 2μ) instead of ÷): the
    inversion used for the traction boundary condition must return the er whose σ_rr is S. It
    survived because the suite's constants have λ + 2μ = 1."""
    S, _ = physics.stresses(ER, ET, LAM, MU, "small")
    np.testing.assert_allclose(physics.radial_strain_from_stress(ET, S, LAM, MU, "small"), ER, rtol=1e-14)


def test_finite_radial_strain_keeps_its_digits_for_tiny_strain():
    """Kills physics.x_radial_strain_from_stress__mutmut_45 (switching to the (√ − β)/2A root for
    0 < β ≤ 1): with λ + 2μ < 1 and er ~ 1e-12 that form cancels and loses ~4 digits, which the
    docstring's 'solved without cancellation' rules out. Tiny strains are the small-Γ̄ and
    early-time regime of the model."""
    lam, mu = 0.2, 0.3                               # β ≈ λ + 2μ = 0.8
    er = np.array([1e-12, -3e-12, 5e-11])
    et = np.zeros(3)
    S, _ = physics.stresses(er, et, lam, mu, "finite")
    np.testing.assert_allclose(physics.radial_strain_from_stress(et, S, lam, mu, "finite"), er, rtol=1e-10)


def test_strains_at_the_centre_raise_no_floating_point_error():
    """Kills physics.x_strains__mutmut_13 (R ≥ 0 as the safe divisor test: 0/0 at the centre). The
    value is discarded by np.where, but the division is still evaluated: every solve that
    evaluates at R = 0 would emit 'invalid value' warnings, and raise under np.errstate('raise')."""
    R = np.array([0.0, 0.5, 1.0])
    with np.errstate(all="raise"):
        er, et = physics.strains(R, 0.1 * R, np.full(3, 0.1))
    np.testing.assert_array_equal(et, [0.1, 0.1, 0.1])


def _peaks(R):
    """Four smooth fields with known maxima: two interior quadratic peaks, one interior peak on a
    third bracket, and one field increasing to its maximum at R = 1."""
    R = np.asarray(R, dtype=float)
    return {"compressive_stress_r": 1.0 - 5.0 * (R - 0.31371) ** 2,
            "compressive_stress_t": 2.0 - 3.0 * (R - 0.60713) ** 2,
            "stretch_r": 1.5 - 4.0 * (R - 0.45289) ** 2,
            "stretch_t": 1.0 + 0.2 * R}


def test_periphery_maxima_are_polished_to_rounding():
    """Kills physics.x_periphery_maxima__mutmut_1 (default R_hi = 2: maxima taken outside the
    tissue), _20, _21 (max_stretch_t reported under another name), _59 and _72 (the zoom grids
    misaligned with their evaluations once several maxima are polished together). The sampled
    maximum alone is off by up to |f″|h²/8 ≈ 1e-6; the polished one must be exact to ~1e-15."""
    m = physics.periphery_maxima(_peaks, 0.0)
    assert set(m) == {"max_compressive_stress_r", "max_compressive_stress_t", "max_stretch_r", "max_stretch_t"}
    assert m["max_compressive_stress_r"] == pytest.approx(1.0, abs=1e-13)
    assert m["max_compressive_stress_t"] == pytest.approx(2.0, abs=1e-13)
    assert m["max_stretch_r"] == pytest.approx(1.5, abs=1e-13)
    assert m["max_stretch_t"] == pytest.approx(1.2, abs=1e-15)


@pytest.mark.parametrize("where", ["first", "last"])
def test_periphery_maximum_next_to_the_ends_is_polished(where):
    """Kills physics.x_periphery_maxima__mutmut_39 (1 < k) and _43 (k < samples − 2): a maximum
    whose best sample is the second or the second-to-last one is interior and must still be
    polished; without it the reported maximum is low by w(0.4h)² ≈ 1.3e-6 of the peak. Maxima
    close to the lesion boundary or the skull are the ones Fig 4 reports."""
    h = 1.0 / 800
    r0 = 1.4 * h if where == "first" else 1.0 - 1.4 * h
    f = lambda R: {k: 3.0 - 5.0 * (np.asarray(R) - r0) ** 2 for k in
                   ("compressive_stress_r", "compressive_stress_t", "stretch_r", "stretch_t")}
    m = physics.periphery_maxima(f, 0.0, 1.0)
    for v in m.values():
        assert v == pytest.approx(3.0, abs=1e-13)


# ------------------------------------------------------------------------------------- norms

def test_relative_max_divides_by_the_reference_scale():
    """Kills norms.x_relative_max__mutmut_8, _9, _10, _11, _12 (the division dropped, turned into a
    product, or applied for scale ≤ 1 / scale = 0): a relative error of 1e-3 on a field of size 40
    must read 1e-3, not 4e-2 or 1.6; on a zero reference it is the absolute error."""
    ref = np.array([0.0, -40.0, 10.0])
    assert norms.relative_max(ref * (1 + 1e-3), ref) == pytest.approx(1e-3, rel=1e-12)
    small = np.array([0.5, -0.25])
    assert norms.relative_max(small + 1e-4, small) == pytest.approx(2e-4, rel=1e-10)
    assert norms.relative_max(np.array([3e-9, 0.0]), np.zeros(2)) == 3e-9


def test_max_abs_of_nothing_is_zero():
    """Kills norms.x_max_abs__mutmut_10 (np.max of an empty array: ValueError) and _14 (1.0 for an
    empty difference): an empty probe set has no error, not an error of 1."""
    assert norms.max_abs(np.array([])) == 0.0
    assert norms.max_abs(np.array([]), np.array([])) == 0.0


def test_field_and_scalar_scales_follow_the_floor_convention():
    """Kills norms.x_field_scale__mutmut_6, _8 and norms.x_scalar_scale__mutmut_5, _6, _9, _11: the
    scale is max(|value|, 1e-4 max|p|, 1e-300) (module docstring). With the floor divided instead
    of multiplied a zero field would be measured against 1e-4/max|p|; without it against nothing
    (ZeroDivisionError or an error divided by rounding); with 1.0 instead of 1e-300 every small
    scalar's error would be absolute."""
    p = np.array([0.0, 200.0, -50.0])
    assert norms.field_scale(np.zeros(3), p) == pytest.approx(0.02, rel=1e-15)
    assert norms.field_scale(np.array([0.5, -3.0]), p) == 3.0
    assert norms.field_scale(np.zeros(2), np.zeros(2)) == 1e-300
    assert norms.scalar_scale(0.0, p) == pytest.approx(0.02, rel=1e-15)
    assert norms.scalar_scale(-7e-3, np.array([1.0])) == 7e-3
    assert norms.scalar_scale(0.0, np.zeros(2)) == 1e-300


def test_relative_fields_divide_by_the_field_scale():
    """Kills norms.x_relative_fields__mutmut_1 (× instead of ÷ the scale): p off by 1e-6 of its
    size 4 reads 1e-6; u ≡ 0 off by 2e-9 is measured against the floor 1e-4·4."""
    ref = {"p": np.array([4.0, 1.0, 0.0]), "u": np.zeros(3)}
    a = {"p": ref["p"] + 4e-6, "u": np.full(3, 2e-9)}
    r = norms.relative_fields(a, ref)
    assert r["p"] == pytest.approx(1e-6, rel=1e-9)
    assert r["u"] == pytest.approx(2e-9 / 4e-4, rel=1e-9)


def test_weighted_l2_integrates_r_squared_v_squared():
    """Kills the norms.x_weighted_l2 mutants (no test in the fast selection calls it; the FEM
    convergence study does). (∫₀¹ w R² v² dR)^{1/2}: v = 1 gives √(1/3), v = R gives √(1/5),
    a weight w = R gives √(1/4); the trapezoidal error on 20001 points is < 1e-8."""
    R = np.linspace(0.0, 1.0, 20001)
    assert norms.weighted_l2(R, np.ones_like(R)) == pytest.approx(math.sqrt(1 / 3), rel=1e-8)
    assert norms.weighted_l2(R, R) == pytest.approx(math.sqrt(1 / 5), rel=1e-8)
    assert norms.weighted_l2(R, 3 * R) == pytest.approx(3 * math.sqrt(1 / 5), rel=1e-8)
    assert norms.weighted_l2(R, np.ones_like(R), w=R) == pytest.approx(0.5, rel=1e-8)
    assert norms.weighted_l2(list(R), list(np.ones_like(R)), w=2.0) == pytest.approx(math.sqrt(2 / 3), rel=1e-8)


def test_observed_orders_of_an_exact_power_law():
    """Kills the norms.x_fit_order and norms.x_pairwise_orders mutants (no fast test calls them;
    the manufactured-convergence check of a fixed-resolution backend does): the order of
    e = 3h² + 0·h is 2 in a least-squares fit and between every pair; a wrong slope, intercept or
    index would let a first-order scheme pass as second order."""
    h = [0.1, 0.05, 0.025, 0.0125]
    e = [3 * x ** 2 for x in h]
    assert norms.fit_order(h, e) == pytest.approx(2.0, abs=1e-12)
    assert norms.fit_order(np.array(h[:3]), np.array([7 * x ** 4 for x in h[:3]])) == pytest.approx(4.0, abs=1e-12)
    assert norms.pairwise_orders(h, e) == pytest.approx([2.0, 2.0, 2.0], abs=1e-12)
    mixed = [0.1, 0.05, 0.02]
    assert norms.pairwise_orders(mixed, [x ** 1.5 for x in mixed]) == pytest.approx([1.5, 1.5], abs=1e-12)


# -------------------------------------------------------------------------------- quantities

@pytest.fixture(scope="module")
def fd_fig3_small():
    from edema_verify.api import solve
    from edema_verify.scene import named_scene
    return solve(named_scene("fig3", kinematics="small", gamma=1.0), "fd", n=40)


def test_probe_is_nodes_bounds_and_three_interior_points_per_interval(fd_fig3_small):
    """Kills quantities.x_probe__mutmut_23 (a = R[:+1]: every 'interior' point measured from the
    first node, so the probe clusters instead of covering each interval): the probe is the
    answer's nodes, the layer bounds, the extra points, and the quarter points of every interval."""
    sol = fd_fig3_small
    extra = (0.123456,)
    R = np.unique(np.concatenate([sol.R, sol.scene.bounds, extra]))
    a, b = R[:-1], R[1:]
    expect = np.unique(np.concatenate([R, a + 0.25 * (b - a), a + 0.5 * (b - a), a + 0.75 * (b - a)]))
    from edema_verify.quantities import probe
    got = probe(sol, extra)
    assert got.shape == expect.shape == (4 * len(R) - 3,)
    np.testing.assert_array_equal(got, expect)


def test_probe_defers_to_an_answer_with_its_own_points():
    """Kills quantities.x_probe__mutmut_1, _2, _7, _8, _9, _10 (the answer's own probe_points
    ignored, or called without the extra points): an answer on another geometry (the axisymmetric
    backend's meridian mesh) has no 1-D node vector to probe, so its own points, with the extra
    ones requested by the caller, must be used."""
    from edema_verify.quantities import probe

    class OwnPoints:
        def probe_points(self, extra=()):
            return np.concatenate([[0.0, 0.5, 1.0], np.asarray(extra, float)])
    np.testing.assert_array_equal(probe(OwnPoints(), (0.7, 0.8)), [0.0, 0.5, 1.0, 0.7, 0.8])


def test_steady_quantities_report_fields_maxima_outflow_and_their_scales(fd_fig3_small):
    """Kills quantities.x__steady__mutmut_8, _9 (the outflow reported under another key) and guards
    the scale convention of every steady quantity (norms docstring): fields against their own max,
    periphery maxima against the field they maximise, the outflow against max(|outflow|, 1e-4 max|p|).
    The outflow is one of the quantities --tol certifies and the kit compares."""
    from edema_verify.quantities import PERIPHERY, steady_quantities
    sol = fd_fig3_small
    P = np.linspace(0.0, 1.0, 57)
    q = steady_quantities(sol, P)
    F = sol.fields(P)
    assert set(q.scalars) == set(PERIPHERY) | {"outflow"}
    assert q.scalars["outflow"] == sol.outflow() and q.scalars["outflow"] > 0
    for k, v in sol.periphery().items():
        assert q.scalars[k] == v
        assert q.scales[k] == q.scales[PERIPHERY[k]] == norms.field_scale(F[PERIPHERY[k]], F["p"])
    for k in ("p", "u", "J", "strain_t", "compressive_stress_t", "stretch_r"):
        np.testing.assert_array_equal(q.fields[k], F[k])
        assert q.scales[k] == norms.field_scale(F[k], F["p"])
    assert q.scales["outflow"] == norms.scalar_scale(sol.outflow(), F["p"])


class _Dynamic:
    """A dynamic answer with closed-form fields p = e^{−t}(1 − R²), u = 0.01 t R (small strain):
    just enough of the DynamicSolution interface for :func:`dynamic_quantities`."""

    def __init__(self, t_ss):
        self._t = t_ss

    def fields(self, R, t):
        R, t = np.asarray(R)[None, :], np.asarray(t)[:, None]
        u, du, p = 0.01 * t * R + 0 * R, 0.01 * t + 0 * R, np.exp(-t) * (1 - R * R)
        return physics.derived(R + 0 * t, u, du, p, LAM, MU, "small")

    def t_ss(self):
        return self._t


def test_dynamic_quantities_fields_t_ss_and_its_scale():
    """Kills the quantities.x_dynamic_quantities mutants and quantities.x__scales__mutmut_12–_22
    (no dynamic test is in the fast selection): the fields over (t, R), t_ss when it is reached
    (and no t_ss entry when it is not), and t_ss measured against |t_ss| itself (a time has no
    pressure floor), so that a t_ss off by 1 % reads 1e-2 and not 1e-2·t_ss or 1e-2/1e-4."""
    from edema_verify.quantities import dynamic_quantities, relative_differences
    R, t = np.linspace(0, 1, 11), np.array([0.0, 0.5, 2.0])
    q = dynamic_quantities(_Dynamic(3.7), R, t)
    assert q.fields["p"].shape == (3, 11)
    np.testing.assert_allclose(q.fields["p"], np.exp(-t)[:, None] * (1 - R * R), rtol=1e-15)
    np.testing.assert_allclose(q.fields["u"], 0.01 * t[:, None] * R[None, :], rtol=1e-15)
    assert q.scalars == {"t_ss": 3.7}
    assert q.scales["t_ss"] == 3.7
    assert q.scales["u"] == pytest.approx(0.02, rel=1e-15) and q.scales["p"] == 1.0
    late = dynamic_quantities(_Dynamic(3.7 * 1.01), R, t)
    assert relative_differences(late, q)["t_ss"] == pytest.approx(0.01, rel=1e-9)
    never = dynamic_quantities(_Dynamic(None), R, t)
    assert never.scalars == {} and "t_ss" not in never.scales
    assert relative_differences(never, q)["t_ss"] == math.inf


# ----------------------------------------------------------------------------------- certify

def test_richardson_estimate_of_a_second_order_sequence():
    """certify.richardson_estimates, the error bar of every --tol answer: for an order-2 sequence
    with ratio ρ = 4 the finest error is d₂/(ρ − 1) and the estimate SAFETY·d₂/3 = 5e-5 for
    d₂ = 1e-4; the quantity is asymptotic (ρ ≥ 2^{1.5}). A faster ratio is clipped at 2^p (never
    trusted beyond theory), a missing coarse difference reads ρ = ∞."""
    from edema_verify.certify import SAFETY, richardson_estimates
    est, asym, rho = richardson_estimates({"p": 4e-4, "u": 8e-4}, {"p": 1e-4, "u": 1e-4, "J": 1e-4}, 2.0, 1e-3)
    assert SAFETY == 1.5
    assert rho == {"p": 4.0, "u": 8.0, "J": math.inf}
    assert est["p"] == pytest.approx(5e-5, rel=1e-14)
    assert est["u"] == pytest.approx(5e-5, rel=1e-14) and est["J"] == pytest.approx(5e-5, rel=1e-14)
    assert asym == {"p": True, "u": True, "J": True}


def test_richardson_quantity_orders_raise_only_their_own_cap():
    """``quantity_orders`` (a P2 answer's values at order 3): the ratio of such a quantity is trusted up
    to 2^3, the others stay capped at 2^2, an order below the base one never lowers the cap, and the
    asymptotic test stays at the base order (ρ = 3 ≥ 2^1.5 is asymptotic for p too)."""
    from edema_verify.certify import SAFETY, richardson_estimates
    d1 = {"p": 8e-4, "u": 8e-4, "J": 8e-4, "s": 3e-4}
    d2 = {"p": 1e-4, "u": 1e-4, "J": 1e-4, "s": 1e-4}
    est, asym, rho = richardson_estimates(d1, d2, 2.0, 1e-3, quantity_orders={"p": 3.0, "J": 1.0, "s": 3.0})
    assert est["p"] == pytest.approx(SAFETY * 1e-4 / 7.0, rel=1e-14)         # ρ = 8 = 2^3: trusted
    assert est["u"] == pytest.approx(SAFETY * 1e-4 / 3.0, rel=1e-14)         # capped at 2^2
    assert est["J"] == pytest.approx(SAFETY * 1e-4 / 3.0, rel=1e-14)         # 1 < 2: the base cap
    assert est["s"] == pytest.approx(SAFETY * 1e-4 / 2.0, rel=1e-14)         # ρ = 3 below its cap
    assert asym == {"p": True, "u": True, "J": True, "s": True}
    est16, _, _ = richardson_estimates({"p": 3.2e-3}, {"p": 1e-4}, 2.0, 1e-3, quantity_orders={"p": 3.0})
    assert est16["p"] == pytest.approx(SAFETY * 1e-4 / 7.0, rel=1e-14)       # ρ = 32 capped at 8
    assert richardson_estimates(d1, d2, 2.0, 1e-3)[0]["p"] == pytest.approx(SAFETY * 1e-4 / 3.0, rel=1e-14)


def test_richardson_slow_ratio_is_not_asymptotic_and_floored_at_1_5():
    """A ratio below 2^{p−½} is pre-asymptotic: the flag is False (the answer is refined further)
    and the ratio used in the estimate is floored at 1.5, so ρ = 1.2 gives 1.5·d₂/0.5 = 3e-4. With
    rho_min (the dynamic rule) the bar is rho_min itself: ρ = 1.6 ≥ 1.5 is asymptotic."""
    from edema_verify.certify import richardson_estimates
    est, asym, rho = richardson_estimates({"p": 1.2e-4}, {"p": 1e-4}, 2.0, 1e-3)
    assert rho["p"] == pytest.approx(1.2, rel=1e-14)
    assert est["p"] == pytest.approx(3e-4, rel=1e-12)
    assert asym["p"] is False
    est, asym, _ = richardson_estimates({"p": 1.6e-4}, {"p": 1e-4}, 2.0, 1e-3, rho_min=1.5)
    assert asym["p"] is True and est["p"] == pytest.approx(1.5e-4 / 0.6, rel=1e-12)
    _, asym, _ = richardson_estimates({"p": 1.4e-4}, {"p": 1e-4}, 2.0, 1e-3, rho_min=1.5)
    assert asym["p"] is False
    _, asym, _ = richardson_estimates({"p": 2.7e-4}, {"p": 1e-4}, 2.0, 1e-3)     # 2.7 < 2^1.5 = 2.83
    assert asym["p"] is False
    _, asym, _ = richardson_estimates({"p": 2.9e-4}, {"p": 1e-4}, 2.0, 1e-3)
    assert asym["p"] is True


def test_richardson_rounding_floor_and_noise_rules():
    """A finest difference at the rounding floor max(1e-11, 1e-3 tol) counts as converged whatever
    its ratio; two differences far below tol/(10·SAFETY) with an erratic ratio are rounding noise,
    accepted with the noise amplitude SAFETY·max(d₁, d₂) as the estimate (e.g. u ≡ 0 at Γ̄ = 0)."""
    from edema_verify.certify import richardson_estimates
    est, asym, _ = richardson_estimates({"p": 5e-7}, {"p": 5e-7}, 2.0, 1e-3)      # floor 1e-6
    assert asym["p"] is True and est["p"] == pytest.approx(1.5 * 5e-7 / 0.5, rel=1e-12)
    est, asym, _ = richardson_estimates({"p": 8e-12}, {"p": 9e-12}, 2.0, 1e-10)   # floor 1e-11, noise bar 6.7e-12
    assert asym["p"] is True
    est, asym, _ = richardson_estimates({"p": 1.2e-5}, {"p": 2e-5}, 2.0, 1e-3)    # tol/15 = 6.7e-5
    assert asym["p"] is True and est["p"] == pytest.approx(1.5 * 2e-5, rel=1e-12)
    est, asym, _ = richardson_estimates({"p": 1.2e-4}, {"p": 1e-4}, 2.0, 1e-3)    # above tol/15: no
    assert asym["p"] is False and est["p"] == pytest.approx(3e-4, rel=1e-12)
    est, asym, rho = richardson_estimates({"p": 1e-9}, {"p": 0.0}, 4.0, 1e-6)
    assert rho["p"] == math.inf and est["p"] == 0.0 and asym["p"] is True


def test_periphery_maximum_at_an_asymmetric_kink_is_polished():
    """Kills physics.x_periphery_maxima__mutmut_98 (upper bracket end x[min(j+1, points−2)]): a
    maximum at a kink (a layer interface, where p′ and the stresses jump in slope) with a gentle
    left and a steep right flank puts the best zoom point at j = 39, and the mutant's bracket
    [x₃₈, x₃₉] then excludes the kink: the reported maximum stays low by 0.6 of a zoom spacing
    (4e-5), where the four rounds bring the original within 1e-9."""
    h = 1.0 / 800
    k = 400
    r0 = k * h + 0.98 * h                         # between samples k and k+1, nearer k+1
    f = lambda R: {key: 1.0 - np.where(np.asarray(R) < r0, r0 - np.asarray(R), 1000.0 * (np.asarray(R) - r0))
                   for key in ("compressive_stress_r", "compressive_stress_t", "stretch_r", "stretch_t")}
    m = physics.periphery_maxima(f, 0.0, 1.0)
    for v in m.values():
        assert 1.0 - 1e-9 < v <= 1.0


def test_relative_differences_use_the_given_scales_and_reject_one_sided_scalars():
    """Kills quantities.x_relative_differences__mutmut_3 (explicit scales ignored: the certifier's
    differences are taken in the *fine* answer's scales, passed explicitly) and _11 (a scalar that
    only one answer has, t_ss reached by one run and not the other, silently skipped instead of
    reading as no agreement, ∞)."""
    from edema_verify.quantities import AT_KEYS, Quantities, relative_differences
    ones = {k: np.array([1.0, 2.0]) for k in AT_KEYS}
    a = Quantities({k: v + 0.02 for k, v in ones.items()}, {"outflow": 1.1}, {})
    b = Quantities(ones, {"outflow": 1.0, "t_ss": 2.0}, {**{k: 2.0 for k in AT_KEYS}, "outflow": 1.0, "t_ss": 2.0})
    own = relative_differences(a, b)
    assert own["p"] == pytest.approx(0.01, rel=1e-12) and own["outflow"] == pytest.approx(0.1, rel=1e-12)
    assert own["t_ss"] == math.inf
    given = relative_differences(a, b, scales={**{k: 4.0 for k in AT_KEYS}, "outflow": 0.5, "t_ss": 1.0})
    assert given["u"] == pytest.approx(0.005, rel=1e-12) and given["outflow"] == pytest.approx(0.2, rel=1e-12)


def test_worst_and_the_error_estimate_record():
    """Kills quantities.x_worst__mutmut_2, _4 (the worst of no estimates raising, or reading 1.0:
    a scene with no reported scalar would fail every tolerance) and quantities.x_estimate_record
    __mutmut_7–_12 and x_estimated__mutmut_1–_7 (the ``diagnostics.error_estimate`` record losing
    or misnaming ``method``/``details``, or ``estimated`` returning the bookkeeping entries instead
    of the per-quantity estimates). The record is what ``--tol`` answers publish."""
    from edema_verify.quantities import estimate_record, estimated, worst
    assert worst({}) == 0.0
    assert worst({"p": 1e-4, "u": 3e-4}) == 3e-4
    rec = estimate_record({"p": 1e-4, "u": np.float64(3e-4)}, "richardson", history=[1, 2], rtol=1e-6)
    assert rec == {"p": 1e-4, "u": 3e-4, "relative": 3e-4, "method": "richardson",
                   "details": {"history": [1, 2], "rtol": 1e-6}}
    assert type(rec["u"]) is float
    assert estimated(rec) == {"p": 1e-4, "u": 3e-4}




def _check_dynamic_history(sol):
    """The published history (``error_estimate.details.history``, carried by the reports and the
    CLI's JSON): a space step names its grid, level, worst estimate and the quantity it belongs to,
    its ratio and whether it is asymptotic; the time step names the grid, rtol, time estimate and
    the total, which is the reported estimate."""
    est = sol.error_estimate
    h = est["details"]["history"]
    space, timed = [x for x in h if "rtol" not in x], [x for x in h if "rtol" in x]
    assert timed and space
    for x in space:
        assert set(x) == {"n", "level", "estimate", "worst", "rho", "asymptotic"}
        assert x["level"] >= 2 and x["n"] > 0 and x["estimate"] > 0 and x["rho"] > 0
        assert x["worst"] in est and isinstance(x["asymptotic"], bool)
    assert space[-1]["asymptotic"] and space[-1]["estimate"] == est["details"]["space"]
    last = timed[-1]
    assert set(last) == {"n", "rtol", "time_estimate", "estimate", "worst"}
    assert last["n"] == sol.resolution["n"] == space[-1]["n"] and last["rtol"] == est["details"]["rtol"]
    assert last["time_estimate"] == est["details"]["time"] and last["estimate"] == est["relative"]
    assert est[last["worst"]] == est["relative"]


def _fd_fig5_tol():
    from edema_verify.api import solve
    from edema_verify.scene import named_scene
    import time as _time
    sc = named_scene("fig5", Lp=1.0, t_end=1.0)
    out = []
    for tol in (1e-3, 1e-4, 1e-5):
        t0 = _time.perf_counter()
        sol = solve(sc, "fd", tol=tol)
        out.append((sol, _time.perf_counter() - t0))
    return out


def test_certified_dynamic_answer_is_honest_against_the_laplace_reference():
    """Kills certify.x_certify_dynamic mutants (the fast selection has no dynamic ``--tol`` solve,
    so every certify_dynamic mutant had no test): fig 5 (Lp̄ = 1) at tol 1e-3 and 1e-4 on fd. The
    estimate must meet tol, bound the true error of p(0, t) (in p's scale) and of t_ss against the
    Laplace-inversion reference, be the space estimate plus the time error measured against
    rtol/16 (so at least each of them), and the tighter tol must refine the grid. At tol 1e-5
    the first asymptotic triple is not accurate enough, so the grid predicted from its observed
    constant (est ∝ n^−2) is solved directly: that jump must also give an honest answer. The time
    error is part of the estimate (it is added to every quantity's space estimate, so the total
    exceeds the space part), and setup and solve times split the measured wall time. The history
    of each is checked by _check_dynamic_history (kills the mutants that garble it). The solves
    are made here, not in a shared fixture, so that mutmut associates this test with
    certify_dynamic."""
    from edema_verify.exact import LaplaceReference
    ref = LaplaceReference(1.0)
    fd_fig5_tol = _fd_fig5_tol()
    for (sol, wall), tol in zip(fd_fig5_tol, (1e-3, 1e-4, 1e-5)):
        est = sol.error_estimate
        d = est["details"]
        assert est["method"].startswith("richardson in space plus the time error")
        assert est["relative"] <= tol
        assert max(d["space"], d["time"]) < est["relative"] <= d["space"] + d["time"] * (1 + 1e-12)
        assert 0.0 <= sol.setup_time and 0.0 <= sol.solve_time and sol.setup_time + sol.solve_time <= wall
        assert d["rtol"] <= 0.05 * tol and d["time"] > 0
        t = np.asarray(d["times"])
        assert t[0] > 0 and t[-1] == 1.0
        p0 = np.ravel(sol.centre(t)[0])
        p_scale = np.max(np.abs(sol.fields(np.linspace(0, 1, 201), t)["p"]))
        err_p = np.max(np.abs(p0 - ref.p0(t))) / p_scale
        err_tss = abs(sol.t_ss() - ref.t_ss()) / ref.t_ss()
        assert 0 < err_p <= est["p"] and 0 < err_tss <= est["t_ss"], (err_p, est["p"], err_tss, est["t_ss"])
        _check_dynamic_history(sol)
    (a, _), (b, _), (c, _) = fd_fig5_tol
    assert c.resolution["n"] > b.resolution["n"] > a.resolution["n"]
    h = c.error_estimate["details"]["history"]
    space = [x for x in h if "rtol" not in x]
    assert len(space) >= 2 and space[-1]["n"] > 2 * space[0]["n"] and space[-1]["estimate"] <= 1e-5



def _true_and_estimated(sol, scene):
    from edema_verify.exact import exact_solution
    from edema_verify.quantities import estimated, probe, relative_differences, steady_quantities
    P = probe(sol)
    true = relative_differences(steady_quantities(sol, P), steady_quantities(exact_solution(scene), P))
    return true, estimated(sol.error_estimate)


@pytest.mark.parametrize("backend,tol", [("fem", 1e-6), ("fem-p1", 1e-4)])
def test_certified_steady_answer_on_a_predicted_pair(backend, tol):
    """Kills certify.x_certify_steady mutants of the predicted-pair route (taken by the
    non-extrapolating backends, fem and fem-p1, which no fast test solved with --tol): the
    pair's difference, its agreement with the prediction, the answer returned (the finer of the
    pair), the grids and history recorded, and the timing split. Fig 3 small strain against the
    closed form: every quantity's true error is within its estimate, and the estimate meets tol."""
    import time as _time
    from edema_verify.api import solve
    from edema_verify.scene import named_scene
    sc = named_scene("fig3", kinematics="small", gamma=1.0)
    t0 = _time.perf_counter()
    sol = solve(sc, backend, tol=tol)
    wall = _time.perf_counter() - t0
    est = sol.error_estimate
    assert est["method"] == "richardson (pair at the predicted grid; ratio verified on the coarser triple)"
    true, per = _true_and_estimated(sol, sc)
    assert set(true) == set(per)
    for k in per:
        assert true[k] <= per[k], (k, true[k], per[k])
    assert est["relative"] == max(per.values()) <= tol
    h = est["details"]["history"]
    assert [x["kind"] for x in h[:-1]] == ["triple"] * (len(h) - 1) and h[-1]["kind"] == "predicted pair"
    assert h[-1]["agrees_with_prediction"] is True and h[-1]["level"] == 1
    assert h[-1]["estimate"] == est["relative"] and per[h[-1]["worst"]] == est["relative"]
    assert est["details"]["grids"] == [h[-1]["n"], 2 * h[-1]["n"]]
    assert sol.resolution["n"] * 2 ** sol.resolution["level"] == 2 * h[-1]["n"]
    assert all(x["n"] == h[0]["n"] and x["level"] == i + 2 for i, x in enumerate(h[:-1]))
    assert 0.0 <= sol.setup_time and 0.0 <= sol.solve_time and sol.setup_time + sol.solve_time <= wall


def test_certified_steady_extrapolated_answer_records_its_triple():
    """Kills certify.x_certify_steady mutants of the extrapolated route (fd): the answer is the
    extrapolation of the finest triple, n·(1, 2, 4) with n the last triple's base, whose
    extrapolated estimate is the one reported; every quantity's true error is within it."""
    from edema_verify.api import solve
    from edema_verify.scene import named_scene
    sc = named_scene("fig3", kinematics="small", gamma=1.0)
    sol = solve(sc, "fd", tol=1e-6)
    est = sol.error_estimate
    assert est["method"] == "richardson-extrapolated (error from the next-coarser extrapolation)"
    true, per = _true_and_estimated(sol, sc)
    for k in per:
        assert true[k] <= per[k], (k, true[k], per[k])
    assert est["relative"] == max(per.values()) <= 1e-6
    h = est["details"]["history"]
    assert all(x["kind"] == "triple" and x["level"] == 2 and x["asymptotic"] for x in h)
    assert h[-1]["extrapolated_estimate"] == est["relative"] < h[-1]["estimate"]
    n = h[-1]["n"]
    assert est["details"]["grids"] == [n, 2 * n, 4 * n] and n > h[0]["n"]


def test_a_short_t_ss_is_measured_against_itself_not_the_pressure_floor():
    """Kills quantities.x__scales__mutmut_12, _13, _14 (t_ss given the pressure-floored scalar
    scale max(|t_ss|, 1e-4 max|p|)): at large Lp̄ the steady state is reached at t_ss ~ 1/Lp̄,
    far below 1e-4 max|p|, and a 1 % error in t_ss = 2e-6 would read as 0.02 %. A time has no
    pressure floor (quantities._scales)."""
    from edema_verify.quantities import dynamic_quantities, relative_differences
    R, t = np.linspace(0, 1, 11), np.array([0.0, 1e-6, 1e-5])
    q = dynamic_quantities(_Dynamic(2e-6), R, t)
    assert q.scales["t_ss"] == 2e-6
    late = dynamic_quantities(_Dynamic(2e-6 * 1.01), R, t)
    assert relative_differences(late, q)["t_ss"] == pytest.approx(0.01, rel=1e-9)


@pytest.mark.parametrize("backend,tol", [("fem", 1e-4), ("fem-p1", 1e-3)])
def test_certified_steady_answer_on_a_doubling_triple(backend, tol):
    """Kills certify.x_certify_steady__mutmut_306 (the middle answer of the triple, seq[+1], returned
    with the finest answer's estimate) and guards the plain-Richardson route: the answer is the
    finest of nested grids n₀·2^ℓ, every quantity's true error is within its estimate, and the
    history holds one triple per level (fem: the first triple suffices; fem-p1: refined by
    doubling to level 4)."""
    from edema_verify.api import solve
    from edema_verify.scene import named_scene
    sc = named_scene("fig3", kinematics="small", gamma=1.0)
    sol = solve(sc, backend, tol=tol)
    est = sol.error_estimate
    assert est["method"] == "richardson"
    true, per = _true_and_estimated(sol, sc)
    for k in per:
        assert true[k] <= per[k], (k, true[k], per[k])
    assert est["relative"] == max(per.values()) <= tol
    g, h = est["details"]["grids"], est["details"]["history"]
    n0, level = sol.resolution["n"], sol.resolution["level"]
    assert g == [n0 * 2 ** i for i in range(level + 1)] and sol.resolution["elements"] == g[-1]
    assert [x["level"] for x in h] == list(range(2, level + 1)) and all(x["kind"] == "triple" for x in h)
    assert h[-1]["asymptotic"] and h[-1]["estimate"] == est["relative"]
    assert all(not x["asymptotic"] or x["estimate"] > tol for x in h[:-1])


# ----------------------------------------------------- certify on synthetic nested grids

class _Steady:
    """``solve_level`` for certify_steady on a synthetic nested-grid method: the answer on
    N = n·2^level cells is fig 3's closed form (small strain, Γ̄ = 1) with u, u′ multiplied by
    1 + eu(N) and p, p′ by 1 + ep(N), so every difference and every true error is known in closed
    form and each branch of the refinement can be steered. Records (n, level, guess) per call."""

    def __init__(self, eu, ep=None):
        from edema_verify.exact import ExactSmallStrain
        from edema_verify.scene import named_scene
        self.scene = named_scene("fig3", kinematics="small", gamma=1.0)
        self.exact = ExactSmallStrain(self.scene, np.float64)
        self.eu, self.ep = eu, (ep or eu)
        self.calls, self.answers = [], []

    def __call__(self, n, level, guess):
        from edema_verify.solution import Solution
        N = n * 2 ** level
        fu, fp = 1.0 + self.eu(N), 1.0 + self.ep(N)

        def interp(R):
            e = self.exact.eval(R)
            return {"u": e["u"] * fu, "du": e["du"] * fu, "p": e["p"] * fp, "dp": e["dp"] * fp}
        R = np.linspace(0.0, 1.0, 9)
        g = interp(R)
        sol = Solution(scene=self.scene, backend="synthetic", R=R, u=g["u"], p=g["p"], interpolant=interp,
                       resolution={"n": n, "level": level}, setup_time=2.0 ** -(8 + len(self.calls)))
        self.calls.append((n, level, guess))
        self.answers.append(sol)
        return sol

    def certify(self, tol, n0=10, extrapolate=False, max_level=12, order=2.0, **kw):
        from edema_verify.certify import certify_steady

        class Backend:
            name = "synthetic"
        return certify_steady(Backend(), self.scene, tol, self, n0=n0, order=order, extrapolate=extrapolate,
                              max_level=max_level, **kw)

    def grids(self):
        return [n * 2 ** level for n, level, _ in self.calls]


def test_certify_steady_never_solves_beyond_the_cell_cap_and_warm_starts_each_level():
    """Kills certify.x_certify_steady__mutmut_20, _21, _22 (the cap n·2^level > max_cells
    miscomputed: a grid beyond the cap solved, or the cap hit a level early), _33 (the error
    message's cell count n·2·level) and _38, _121 (the coarser level's answer no longer passed as
    the warm start; the module docstring's nested grids are warm-started, which the finite-strain
    backends need for their continuation). A first-order sequence (ρ = √2 < 2^1.5) never becomes
    asymptotic: with n₀ = 10 and max_level = 3 the levels 0–3 (10…80 cells) are solved, each from
    the previous answer, and the next grid (160 cells) is refused with the ConvergenceError."""
    from edema_verify.errors import ConvergenceError
    g = _Steady(lambda N: 0.3 * N ** -0.5)
    with pytest.raises(ConvergenceError, match=r"needs about 160 cells, beyond the 80 allowed"):
        g.certify(1e-6, max_level=3)
    assert [(n, lv) for n, lv, _ in g.calls] == [(10, 0), (10, 1), (10, 2), (10, 3)]
    assert g.calls[0][2] is None
    assert all(c[2] is a for c, a in zip(g.calls[1:], g.answers))


def test_certify_steady_jumps_to_the_predicted_pair_from_the_finest_answer():
    """Kills certify.x_certify_steady__mutmut_107, _226 (the triple's recorded ratio lost or
    renamed), _313 (the finest grid of the triple taken as n·3^(level−1): a pair 2.25× too fine)
    and _348 (the pair warm-started from the middle answer of the triple). For an exact order-2
    sequence (e = 0.5 N⁻²) at tol 1e-7 the first triple (10, 20, 40) is asymptotic with ratio 4 but
    not accurate; the pair ends at n* = 40·(2 est/tol)^(1/2) (est ∝ n⁻², aimed at tol/2), its base
    ⌈n*/2⌉, started from the 40-cell answer; the pair then certifies, as the true error confirms."""
    g = _Steady(lambda N: 0.5 * N ** -2.0)
    tol = 1e-7
    sol = g.certify(tol)
    est = sol.error_estimate
    h = est["details"]["history"]
    assert [x["kind"] for x in h] == ["triple", "predicted pair"]
    assert set(h[0]) == {"kind", "n", "level", "estimate", "worst", "rho", "asymptotic"}
    assert h[0]["rho"] == pytest.approx(4.0, rel=1e-3) and h[0]["asymptotic"] is True
    n_b = math.ceil(40 * (h[0]["estimate"] * 2.0 / tol) ** 0.5 / 2.0)
    assert [(n, lv) for n, lv, _ in g.calls] == [(10, 0), (10, 1), (10, 2), (n_b, 0), (n_b, 1)]
    assert g.calls[3][2] is g.answers[2] and g.calls[4][2] is g.answers[3]
    assert sol is g.answers[4] and est["relative"] <= tol
    true_u = 0.5 * (2 * n_b) ** -2.0 / (1 + 0.5 * (2 * n_b) ** -2.0)
    assert true_u <= est["u"]


@pytest.mark.parametrize("dim", [1, 2])
def test_certify_steady_within_one_doubling_pairs_in_2d_and_doubles_in_1d(dim):
    """An exact order-4.5 sequence whose first triple (10, 20, 40) is asymptotic with an estimate 1.1 tol:
    the grid that meets tol/2 lies within one doubling (factor 2.2^(1/4.5) = 1.19). On 2-D grids the pair
    (⌈n*/2⌉, 2⌈n*/2⌉) costs 1.25 factor² = 1.8 of the 40-cell work against 4 for the doubling, so it is
    solved from the 40-cell answer and certifies; in 1-D the doubling to 80 cells is kept."""
    from edema_verify.certify import _doubling_preferred
    assert not _doubling_preferred(1.19, 2, 4.5) and _doubling_preferred(1.19, 1, 4.5)
    assert not _doubling_preferred(1.9, 3, 4.5) and _doubling_preferred(1.95, 3, 4.5)
    c = 1e-3
    g = _Steady(lambda N: c * N ** -4.5)
    est1 = 1.5 * c * (20.0 ** -4.5 - 40.0 ** -4.5) / (2.0 ** 4.5 - 1.0)      # the first triple's estimate
    tol = est1 / 1.1
    sol = g.certify(tol, order=4.5, dim=dim)
    h = sol.error_estimate["details"]["history"]
    assert h[0]["kind"] == "triple" and h[0]["asymptotic"] and h[0]["estimate"] == pytest.approx(est1, rel=1e-3)
    if dim == 2:
        n_b = math.ceil(40 * (2.0 * h[0]["estimate"] / tol) ** (1 / 4.5) / 2.0)
        assert [(n, lv) for n, lv, _ in g.calls] == [(10, 0), (10, 1), (10, 2), (n_b, 0), (n_b, 1)]
        assert g.calls[3][2] is g.answers[2] and h[-1]["kind"] == "predicted pair"
    else:
        assert [(n, lv) for n, lv, _ in g.calls] == [(10, 0), (10, 1), (10, 2), (10, 3)]
    assert sol.error_estimate["relative"] <= tol and c * g.grids()[-1] ** -4.5 <= sol.error_estimate["u"]


@pytest.mark.parametrize("dim, ratio", [(1, 18.0), (2, 18.0), (2, 21.2)])
def test_certify_steady_doubles_in_2d_where_the_doubled_grid_meets_tol_for_less(dim, ratio):
    """The first triple's estimate 18 tol (order 4.5): the grid for tol/2 is a factor 36^(1/4.5) = 2.22
    beyond the 40-cell one, past one doubling, so 1-D jumps to the predicted pair; on 2-D grids the
    doubled grid is predicted at 18 tol/2^4.5 = 0.8 tol and costs 4 against the pair's 1.25·2.22² = 6.2,
    so it doubles, and the triple (20, 40, 80) certifies. At 21.2 tol (factor 2.30, the doubled grid
    at 0.94 tol) it still doubles: the bound 2·MARGIN^(1/order) is 2.33 at the plain answer's order
    4.5 (2.27 at 5.5, the extrapolated answer's order + 1). The answer's setup time is the sum over
    every grid solved."""
    from edema_verify.certify import _doubling_preferred
    assert _doubling_preferred(2.22, 2, 4.5) and not _doubling_preferred(2.22, 1, 4.5)
    assert not _doubling_preferred(2.4, 2, 4.5)                       # the doubled grid would miss tol
    assert _doubling_preferred(2.30, 2, 4.5) and not _doubling_preferred(2.30, 2, 5.5)
    c = 1e-3
    g = _Steady(lambda N: c * N ** -4.5)
    tol = 1.5 * c * (20.0 ** -4.5 - 40.0 ** -4.5) / (2.0 ** 4.5 - 1.0) / ratio
    sol = g.certify(tol, order=4.5, dim=dim)
    assert sol.setup_time == sum(2.0 ** -(8 + i) for i in range(len(g.calls)))
    kinds = [x["kind"] for x in sol.error_estimate["details"]["history"]]
    if dim == 2:
        assert [(n, lv) for n, lv, _ in g.calls] == [(10, 0), (10, 1), (10, 2), (10, 3)] and kinds == ["triple"] * 2
    else:
        assert g.calls[3][0] != 10 and kinds[-1] == "predicted pair"
    assert sol.error_estimate["relative"] <= tol


def test_certify_steady_a_pair_keeps_the_noise_amplitude_of_a_noisy_quantity():
    """u converges at order 4.5 and drives a predicted pair within one doubling (2-D); p carries only
    noise: erratic differences of 1e-6, far below tol (ratio 1), so the triple estimates it at the
    noise amplitude 1.5e-6. Noise does not fall with the grid: the pair keeps that amplitude for p
    (scaled by (40/48)^4.5 and halved, as a converging quantity's prediction is, it would be 3.3e-7)."""
    c = 1e3
    ep = {10: 2e-6, 20: 1e-6, 40: 2e-6}
    g = _Steady(lambda N: c * N ** -4.5, lambda N: ep.get(N, 1.5e-6 + 1e-7 * math.sin(N)))
    est1 = 1.5 * c * (20.0 ** -4.5 - 40.0 ** -4.5) / (2.0 ** 4.5 - 1.0)
    sol = g.certify(est1 / 1.1, order=4.5, dim=2)
    h = sol.error_estimate["details"]["history"]
    assert [x["kind"] for x in h] == ["triple", "predicted pair"] and g.calls[3][0] != 10
    assert sol.error_estimate["p"] >= 1.5 * 1e-6 * (1 - 1e-6)


def test_certify_steady_a_regular_quantity_under_asymptotic_order_is_scaled_in_the_prediction():
    """With asymptotic_order 4 (ρ ≥ 2^3.5 = 11.3) a small p whose differences fall at ratio 13 is
    asymptotic, not noise, also where the pair is predicted: its estimate 1.5 d₂/12 is scaled to the
    pair's grid and halved (8.3e-9 here). Classified by the order's own 2^4 = 16 instead it would be
    noise there and keep 1.5 d₂/12 = 3.75e-8 unscaled."""
    c = 1e3
    ep = {10: 4.2e-6, 20: 3e-7, 40: 0.0}
    g = _Steady(lambda N: c * N ** -4.5, lambda N: ep.get(N, 0.0))
    est1 = 1.5 * c * (20.0 ** -4.5 - 40.0 ** -4.5) / (2.0 ** 4.5 - 1.0)
    sol = g.certify(est1 / 1.1, order=4.5, dim=2, asymptotic_order=4.0)
    h = sol.error_estimate["details"]["history"]
    assert [x["kind"] for x in h] == ["triple", "predicted pair"] and h[0]["asymptotic"]
    n_b = g.calls[3][0]
    scaled = 1.5 * 3e-7 / 12.0 * (40.0 / (2.0 * n_b)) ** 4.5 / 2.0
    assert sol.error_estimate["p"] == pytest.approx(scaled, rel=1e-3)


def test_certify_steady_asymptotic_order_sets_the_asymptotic_test_only():
    """``asymptotic_order``: with order 4.5 (a measured rate) the asymptotic test is ρ ≥ 2^4 = 16; a
    sequence at ratio 14 (order 3.81) is not asymptotic, so the levels go on to the cap. Stated at
    the theoretical 4 the test is ρ ≥ 2^3.5, the same triple is asymptotic and certifies with the same
    estimate formula, 1.5 d₂/(ρ − 1), which bounds the true error of a sequence that stays at ρ."""
    from edema_verify.errors import ConvergenceError
    c, q = 1e-3, math.log2(14.0)
    tol = 1.5 * c * (20.0 ** -q - 40.0 ** -q) / 13.0 * 1.01
    with pytest.raises(ConvergenceError):
        _Steady(lambda N: c * N ** -q).certify(tol, order=4.5, max_level=3)
    g = _Steady(lambda N: c * N ** -q)
    sol = g.certify(tol, order=4.5, max_level=3, asymptotic_order=4.0)
    h = sol.error_estimate["details"]["history"]
    assert [(n, lv) for n, lv, _ in g.calls] == [(10, 0), (10, 1), (10, 2)] and h[0]["asymptotic"]
    assert h[0]["rho"] == pytest.approx(14.0, rel=1e-3)
    assert c * 40.0 ** -q <= sol.error_estimate["u"] <= tol


def test_certify_steady_extrapolated_estimate_at_order_3():
    """The extrapolated answer's estimate is SAFETY_EXT |E₁ − E₂|/(2^p − 1) at the stated order p
    (p = 3, where 2^p and 2p differ): for S_N = (1 + e(N)) × exact, e = N⁻³ + 10 N⁻⁴, the triple
    (10, 20, 40) is asymptotic (ratio 10.8), E_N = S_N + (S_N − S_{N/2})/7, and u's relative
    difference is |f₁ − f₂|/f₂: 1.2e-5 ≤ tol = 1.5e-5 < 1.25 |f₁ − f₂|/f₂/5."""
    from edema_verify.certify import SAFETY_EXT
    e = lambda N: N ** -3.0 + 10.0 * N ** -4.0
    fE = lambda N: 1.0 + e(N) + (e(N) - e(N / 2)) / 7.0
    g = _Steady(e)
    sol = g.certify(1.5e-5, extrapolate=True, order=3.0)
    est = sol.error_estimate
    assert est["method"].startswith("richardson-extrapolated") and [(n, lv) for n, lv, _ in g.calls] == [
        (10, 0), (10, 1), (10, 2)]
    assert est["u"] == pytest.approx(SAFETY_EXT * abs(fE(20) - fE(40)) / fE(40) / 7.0, rel=1e-6)


def test_certify_steady_a_lucky_pair_is_bounded_by_its_prediction():
    """Kills certify.x_certify_steady__mutmut_376 (the prediction est·(n_fin/(3 n_b))^p: too
    optimistic by (2/3)^p). Where the pair's difference is far below what the verified triple
    predicts (a lucky crossing: here the error constant drops tenfold beyond 40 cells) the
    reported estimate is the prediction / PAIR_SLACK, est_triple·(n_fin/(2 n_b))²/2, not the
    pair's own."""
    e = lambda N: (0.5 if N <= 40 else 0.05) * N ** -2.0
    g = _Steady(e)
    tol = 1e-7
    sol = g.certify(tol)
    h = sol.error_estimate["details"]["history"]
    assert [x["kind"] for x in h] == ["triple", "predicted pair"]
    n_b = g.calls[3][0]
    assert sol.error_estimate["relative"] == pytest.approx(h[0]["estimate"] * (40 / (2.0 * n_b)) ** 2 / 2.0,
                                                           rel=1e-12)


def test_certify_steady_a_pair_off_its_prediction_is_refined_by_doubling():
    """Kills certify.x_certify_steady__mutmut_146 (no rounding floor in the agreement test:
    TypeError), _157, _158 (the agreement bound 4·prediction replaced by 4/prediction or
    5·prediction), _176 (a disagreeing pair accepted because its estimate meets tol) and _193
    (the loop left after a disagreeing pair: no answer at all). Beyond 40 cells the error constant
    of p jumps 4.5×: the pair's p difference is 4.5× its prediction, so the pair is not trusted even
    though its estimate would meet tol; refinement goes on by doubling from the pair and a triple
    on the pair's base certifies, with the true errors within their estimates."""
    eu = lambda N: 0.5 * N ** -2.0
    ep = lambda N: (0.05 if N <= 40 else 0.225) * N ** -2.0
    g = _Steady(eu, ep)
    tol = 1e-7
    sol = g.certify(tol)
    est = sol.error_estimate
    h = est["details"]["history"]
    assert [x["kind"] for x in h] == ["triple", "predicted pair", "triple"]
    assert h[1]["agrees_with_prediction"] is False and h[1]["estimate"] <= tol
    n_b = g.calls[3][0]
    assert [(n, lv) for n, lv, _ in g.calls[3:]] == [(n_b, 0), (n_b, 1), (n_b, 2)]
    assert est["method"] == "richardson" and sol is g.answers[-1] and est["relative"] <= tol
    N = 4 * n_b
    assert ep(N) / (1 + ep(N)) <= est["p"] and eu(N) / (1 + eu(N)) <= est["u"]


def _ext_error(e, N):
    """The relative error of the extrapolated answer E_N = S_N + (S_N − S_{N/2})/3."""
    return e(N) + (e(N) - e(N // 2)) / 3.0


def test_certify_steady_extrapolated_estimate_and_predicted_triple():
    """Kills certify.x_certify_steady__mutmut_261 (the extrapolated estimate multiplied by
    2^p − 1 instead of divided: 9× pessimistic, so a cheaper grid would have sufficed, and the
    published estimate is wrong), _319 and _323 (the extrapolated prediction's exponent
    1/(p + 1) replaced: a grid off by far). e = 0.5 N⁻² + 3 N⁻³: the extrapolated answer
    converges at order 3; at tol 1e-9 the first triple is asymptotic but not accurate, the next
    triple starts at ⌈40·(2 ext/tol)^(1/3)/4⌉ and its extrapolation certifies, with the estimate
    1.25‖E_ℓ − E_{ℓ−1}‖/(2^p − 1) (module docstring) in closed form."""
    e = lambda N: 0.5 * N ** -2.0 + 3.0 * N ** -3.0
    g = _Steady(e)
    tol = 1e-9
    sol = g.certify(tol, extrapolate=True)
    est = sol.error_estimate
    h = est["details"]["history"]
    assert est["method"].startswith("richardson-extrapolated") and len(h) == 2
    n_b = math.ceil(40 * (h[0]["extrapolated_estimate"] * 2.0 / tol) ** (1.0 / 3.0) / 4.0)
    assert [(n, lv) for n, lv, _ in g.calls] == [(10, 0), (10, 1), (10, 2), (n_b, 0), (n_b, 1), (n_b, 2)]
    N = 4 * n_b
    e2, e1 = _ext_error(e, N), _ext_error(e, N // 2)
    assert est["p"] == pytest.approx(1.25 * abs(e2 - e1) / (1 + e2) / 3.0, rel=1e-9)
    assert abs(e2) / (1 + e2) <= est["p"] <= tol


def test_certify_steady_extrapolates_only_when_that_certifies_strictly_better():
    """Kills certify.x_certify_steady__mutmut_278 (the extrapolated answer returned whenever its
    estimate meets tol, even when the plain one certifies better) and _279 (returned on a tie).
    A third-order sequence (e = 2 N⁻³) is over-corrected by the order-2 extrapolation: ‖E_ℓ −
    E_{ℓ−1}‖ exceeds ‖S_ℓ − S_{ℓ−1}‖ and the plain answer certifies better, so it is the one
    returned; an exact method (e ≡ 0: every estimate 0) has nothing to gain from extrapolation."""
    g = _Steady(lambda N: 2.0 * N ** -3.0)
    sol = g.certify(1e-3, extrapolate=True)
    h = sol.error_estimate["details"]["history"]
    assert sol.error_estimate["method"] == "richardson" and sol is g.answers[2]
    assert h[-1]["extrapolated_estimate"] > h[-1]["estimate"]
    g = _Steady(lambda N: 0.0)
    sol = g.certify(1e-3, extrapolate=True)
    assert sol.error_estimate["method"] == "richardson" and sol is g.answers[2]
    assert sol.error_estimate["relative"] == 0.0


def test_certify_steady_an_estimate_equal_to_tol_meets_it():
    """Kills certify.x_certify_steady__mutmut_277, _297 (≤ tol tightened to < tol: an estimate
    equal to tol rejected, against the module docstring's 'every estimate is ≤ tol') and _333 (a
    predicted grid factor of exactly 2 taken as a jump instead of one more doubling). Each run is
    repeated with tol set to the first run's estimate, which the deterministic synthetic method
    reproduces to the bit."""
    e = lambda N: 0.5 * N ** -2.0 + 3.0 * N ** -3.0
    first = _Steady(e).certify(1.0, extrapolate=True)
    v = first.error_estimate["relative"]
    again = _Steady(e).certify(v, extrapolate=True)
    assert again.error_estimate["method"].startswith("richardson-extrapolated")
    assert again.error_estimate["relative"] == v and len(again.error_estimate["details"]["grids"]) == 3
    plain = lambda N: 0.5 * N ** -2.0
    v = _Steady(plain).certify(1.0).error_estimate["relative"]
    again = _Steady(plain).certify(v)
    assert again.error_estimate["method"] == "richardson" and again.error_estimate["details"]["grids"] == [10, 20, 40]
    g = _Steady(plain)
    sol = g.certify(v / 2.0)                # predicted factor (2·est/tol)^(1/2) = 2 exactly: double
    assert sol.error_estimate["method"] == "richardson" and g.grids() == [10, 20, 40, 80]


class _DynamicGrids:
    """``solve_level(n, level, rtol)`` for certify_dynamic on a synthetic method of lines: the
    answer on N = n·2^level cells at integrator tolerance rtol has p = e^{−t}(1 − R²)(1 + e),
    u = 0.01 t R (1 + e/10), t_ss = 3.7 (1 + e/10), e = es(N) + et(rtol) (space and time errors
    chosen by the test). Records (n, level, rtol) per call; setup times are powers of two, so
    their sum is exact."""

    def __init__(self, es, et=lambda rtol: 0.0):
        from edema_verify.scene import named_scene
        self.scene = named_scene("fig3", kinematics="small", gamma=1.0)
        self.es, self.et, self.calls, self.answers, self.setups = es, et, [], [], []

    def __call__(self, n, level, rtol):
        e = self.es(n * 2 ** level) + self.et(rtol)
        grids = self

        class Answer:
            R, scene = np.linspace(0.0, 1.0, 6), grids.scene
            resolution = {"n": n, "level": level, "rtol": rtol}
            setup_time = 2.0 ** -(8 + len(grids.calls))
            error_estimate = None

            def fields(self, R, t):
                R, t = np.asarray(R)[None, :], np.asarray(t)[:, None]
                u, du = 0.01 * t * R * (1 + e / 10) + 0 * R, 0.01 * t * (1 + e / 10) + 0 * R
                p = np.exp(-t) * (1 - R * R) * (1 + e)
                return physics.derived(R + 0 * t, u, du, p, LAM, MU, "small")

            def t_ss(self):
                return 3.7 * (1 + e / 10)
        self.calls.append((n, level, rtol))
        self.answers.append(Answer())
        self.setups.append(Answer.setup_time)
        return self.answers[-1]

    def certify(self, tol, n0=8, max_level=7):
        from edema_verify.certify import certify_dynamic

        class Backend:
            name = "synthetic"
        return certify_dynamic(Backend(), self.scene, tol, self, n0=n0, order=2.0, times=[0.5, 1.0, 2.0],
                               max_level=max_level)


def test_certify_dynamic_tightens_rtol_until_the_time_error_fits():
    """Kills certify.x_certify_dynamic__mutmut_60, _248, _249, _250 (setup times lost or
    miscounted), _78 (the coarse difference of the first triple taken between its ends: ratio 5
    recorded for 4), _138, _140 (the time error measured on a finer grid, or against rtol·16),
    _181 (the time step's worst quantity named by key order), _184 (the time check skipped: an
    answer over tol returned), _212, _216, _221, _226, _228, _229, _230 (the new rtol
    miscomputed or not computed), _232, _234 (the answer not re-solved at the new rtol) and _240,
    _242–_246 (re-solved on another grid or with missing arguments). Space error 0.5 N⁻², time
    error 100·rtol: the space estimate meets tol 1e-3 on 32 cells, the time error at rtol
    0.05·tol does not, so rtol is cut by 0.5(tol − space)/time (< 1/16) and the finest grid is
    solved again at that rtol, against rtol/16, and then fits."""
    g = _DynamicGrids(lambda N: 0.5 * N ** -2.0, lambda rtol: 100.0 * rtol)
    tol = 1e-3
    sol = g.certify(tol)
    est = sol.error_estimate
    d, h = est["details"], est["details"]["history"]
    r0 = 0.05 * tol
    assert h[0]["rho"] == pytest.approx(4.0, rel=1e-2) and h[0]["asymptotic"] is True
    space, t1, t2 = h[0], h[1], h[2]
    assert t1["rtol"] == r0 and t1["estimate"] > tol
    r1 = r0 * 0.5 * (tol - space["estimate"]) / t1["time_estimate"]
    assert r1 < r0 / 16.0
    assert g.calls == [(8, 0, r0), (8, 1, r0), (8, 2, r0), (8, 2, r0 / 16.0), (8, 2, r1), (8, 2, r1 / 16.0)]
    assert sol is g.answers[4] and sol.resolution["rtol"] == d["rtol"] == t2["rtol"] == r1
    assert est["relative"] == t2["estimate"] <= tol and d["time"] == t2["time_estimate"] and d["space"] == space["estimate"]
    assert est[t2["worst"]] == est["relative"] and est[t1["worst"]] == max(est[k] for k in est if k not in ("relative", "method", "details"))
    assert sol.setup_time == sum(g.setups)


def test_certify_dynamic_gives_up_after_four_rtol_cuts():
    """Kills certify.x_certify_dynamic__mutmut_130 (five rtol cuts instead of four). A time
    error that hardly falls with rtol (∝ rtol^0.05, an integrator stuck at its own floor) is not
    brought under tol: four tight solves and four re-solves on the accepted grid, then the
    ConvergenceError naming the time error and the last rtol."""
    from edema_verify.errors import ConvergenceError
    g = _DynamicGrids(lambda N: 0.5 * N ** -2.0, lambda rtol: 0.5 * rtol ** 0.05)
    with pytest.raises(ConvergenceError, match=r"the time error \(.*\) is not brought under tol 0.001 by rtol") as e:
        g.certify(1e-3)
    assert len(g.calls) == 3 + 8 and all(c[:2] == (8, 2) for c in g.calls[3:])
    import re
    assert float(re.search(r"time error \(([^)]*)\)", str(e.value)).group(1)) > 0.0     # the time estimate itself


def test_certify_dynamic_cell_cap_and_its_messages():
    """Kills certify.x_certify_dynamic__mutmut_36 (the cap as n·2·level: grids beyond it solved)
    and _40–_44, _51, _52 (the ConvergenceError's message: the last estimate and the quantity it
    belongs to, or nothing when no triple was formed). A first-order sequence (ρ = √2 < 1.5)
    is never asymptotic: with n₀ = 8, max_level = 4 the levels 0–4 are solved (8…128 cells) and
    the message carries the last triple's estimate; with max_level = 1 there is no triple."""
    from edema_verify.certify import richardson_estimates
    from edema_verify.errors import ConvergenceError
    from edema_verify.quantities import dynamic_quantities, relative_differences, probe
    g = _DynamicGrids(lambda N: 0.3 * N ** -0.5)
    with pytest.raises(ConvergenceError) as err:
        g.certify(1e-6, max_level=4)
    assert [c[:2] for c in g.calls] == [(8, lv) for lv in range(5)]
    a, b, c = g.answers[-3:]
    t = [0.5, 1.0, 2.0]
    Q = lambda s, on: dynamic_quantities(s, probe(on), t)
    est, _, _ = richardson_estimates(relative_differences(Q(a, a), Q(b, a)), relative_differences(Q(b, b), Q(c, b)),
                                     2.0, 1e-6, rho_min=1.5)
    k = max(est, key=est.get)
    assert str(err.value) == (f"synthetic: dynamic tolerance 1e-06 not reached within 128 cells "
                              f"(last estimate {est[k]:.2e} in {k})")
    g = _DynamicGrids(lambda N: 0.3 * N ** -0.5)
    with pytest.raises(ConvergenceError) as err:
        g.certify(1e-6, max_level=1)
    assert str(err.value) == "synthetic: dynamic tolerance 1e-06 not reached within 16 cells"


def test_certify_dynamic_jumps_to_the_predicted_grid():
    """Kills certify.x_certify_dynamic__mutmut_257 (the predicted factor (est·MARGIN·tol)^(1/p):
    never a jump), _262 (no jump for a factor in (2, 3]), _269 (the finest grid of the triple
    taken as n·2^(level−2): the new grid half the prediction) and _271 (the message of a
    prediction beyond the cap lost). Space error 0.5 N⁻² at tol 3e-4: the first triple
    (8, 16, 32) is asymptotic with a predicted factor (2 est/tol)^(1/2) ≈ 2.3, so the next triple
    starts at ⌈32·factor/4⌉; with max_level = 3 (64 cells) that grid is refused up front."""
    from edema_verify.errors import ConvergenceError
    es = lambda N: 0.5 * N ** -2.0
    g = _DynamicGrids(es)
    tol = 3e-4
    sol = g.certify(tol)
    h = sol.error_estimate["details"]["history"]
    f = (h[0]["estimate"] * 2.0 / tol) ** 0.5
    assert 2.0 < f < 3.0 and h[0]["asymptotic"] and h[0]["estimate"] > tol
    n_b = math.ceil(32 * f / 4.0)
    assert [c[:2] for c in g.calls] == [(8, 0), (8, 1), (8, 2), (n_b, 0), (n_b, 1), (n_b, 2), (n_b, 2)]
    assert sol.error_estimate["relative"] <= tol
    with pytest.raises(ConvergenceError) as err:
        _DynamicGrids(es).certify(tol, max_level=3)
    assert str(err.value) == f"synthetic: dynamic tolerance 0.0003 needs about {32 * f:.0f} cells, beyond the 64 allowed"


def test_certify_dynamic_trusts_a_slow_observed_ratio_and_meets_tol_on_a_tie():
    """Kills certify.x_certify_dynamic__mutmut_98 (the dynamic ratio floor rho_min = 1.5 dropped:
    an order-1.2 field, as time-dependent fields are near t = 0, would never be asymptotic) and
    _128, _185 (≤ tol tightened to < tol for the space estimate and for the total: an estimate
    equal to tol is rejected). With no time error the total is the space estimate, reproduced to
    the bit when tol is set to it."""
    g = _DynamicGrids(lambda N: 0.5 * N ** -1.2)
    sol = g.certify(0.2)
    h = sol.error_estimate["details"]["history"]
    assert h[0]["asymptotic"] is True and 2.0 < h[0]["rho"] < 2.5 and len(g.calls) == 4
    es = lambda N: 0.5 * N ** -2.0
    v = _DynamicGrids(es).certify(1e-2).error_estimate["relative"]
    g = _DynamicGrids(es)
    sol = g.certify(v)
    assert sol.error_estimate["relative"] == v and [c[:2] for c in g.calls] == [(8, 0), (8, 1), (8, 2), (8, 2)]


def test_richardson_bars_are_inclusive():
    """Kills certify.x_richardson_estimates__mutmut_49 (ρ ≥ 2^{p−½} tightened to >) and _56
    (max(d₁, d₂) ≤ tol/(10·SAFETY) tightened to <): both bars include equality (module
    docstring). ρ = 2^1.5 exactly (d₁ = 2^1.5, d₂ = 1) is asymptotic; d₁ = 2^-20 = tol/15 for
    tol = 15·2^-20, with ρ = 2 (pre-asymptotic), is rounding noise, accepted with SAFETY·d₁."""
    from edema_verify.certify import richardson_estimates
    _, asym, rho = richardson_estimates({"p": 2.0 ** 1.5}, {"p": 1.0}, 2.0, 1e-3)
    assert rho["p"] == 2.0 ** 1.5 and asym["p"] is True
    tol = 15.0 * 2.0 ** -20
    assert tol / (10.0 * 1.5) == 2.0 ** -20
    est, asym, _ = richardson_estimates({"p": 2.0 ** -20}, {"p": 2.0 ** -21}, 2.0, tol)
    assert asym["p"] is True and est["p"] == 1.5 * 2.0 ** -20


# ------------------------- certify: the memo, REUSE, history records and quantity_orders
# (mutant names of the 2026-12 source: 870 mutants, tools/mutation.py --modules certify)

class _Scripted:
    """certify_steady with scripted differences: the probe, the quantities and
    relative_differences of certify are replaced (``monkeypatch``) so that the difference between
    the answers on N_c and N_f cells is d_k(N_c, N_f) = C_k·(N_c^−q_k − N_f^−q_k), times
    ``boost[k][(N_c, N_f)]`` where given. With N powers of two and C_k, boost powers of two every
    difference, ratio, estimate and prediction is a binary fraction, so ties are ties to the bit."""

    def __init__(self, monkeypatch, C, q, boost=None):
        from edema_verify import certify
        self.C, self.q, self.boost, self.calls = C, q, boost or {}, []
        monkeypatch.setattr(certify, "probe", lambda sol, extra=(): sol)
        monkeypatch.setattr(certify, "steady_quantities", lambda sol, on: (sol, on))
        monkeypatch.setattr(certify, "relative_differences", lambda a, b: self.diff(a[0], b[0]))

    def cells(self, s):
        return s.resolution["n"] * 2 ** s.resolution["level"]

    def diff(self, coarse, fine):
        Nc, Nf = self.cells(coarse), self.cells(fine)
        return {k: self.C[k] * (Nc ** -self.q[k] - Nf ** -self.q[k]) * self.boost.get(k, {}).get((Nc, Nf), 1.0)
                for k in self.C}

    def __call__(self, n, level, guess):
        self.calls.append((n, level))
        return types.SimpleNamespace(resolution={"n": n, "level": level}, setup_time=0.0)

    def certify(self, tol, **kw):
        from edema_verify.certify import certify_steady
        return certify_steady(types.SimpleNamespace(name="scripted"), None, tol, self, n0=8, order=2.0, **kw)


def test_certify_steady_a_pair_at_exactly_four_times_its_prediction_agrees(monkeypatch):
    """Kills certify.x_certify_steady__mutmut_200 (the agreement bound pair ≤ 4·prediction
    tightened to <). p = N⁻², u = N⁻²/16 except that the pair's u difference is 4× the power
    law: the triple (8, 16, 32) has ratio 4, est_p = 1.5·d₂/3 = 1.5/1024; at tol = 2 est_p/3.99²
    the pair is (64, 128) (n_fin/(2 n_b) = 1/4), its u estimate 1.5·d₂/3 is exactly 4× the u
    prediction est_u/16, which still agrees (module docstring: 'within ×4'), and every estimate
    meets tol, so the pair is the answer; the mutant refines on to a triple."""
    s = _Scripted(monkeypatch, C={"p": 1.0, "u": 2.0 ** -4}, q={"p": 2.0, "u": 2.0},
                  boost={"u": {(64, 128): 4.0}})
    est_p = 1.5 / 1024
    sol = s.certify(2.0 * est_p / 3.99 ** 2)
    est = sol.error_estimate
    h = est["details"]["history"]
    assert s.calls == [(8, 0), (8, 1), (8, 2), (64, 0), (64, 1)]
    assert h[-1]["kind"] == "predicted pair" and h[-1]["agrees_with_prediction"] is True
    assert (h[-1]["n"], h[-1]["level"]) == (64, 1) and est["details"]["grids"] == [64, 128]
    assert est["u"] == 4.0 * (2.0 ** -4 * est_p / 16.0) and est["p"] == est_p / 16.0


def test_certify_steady_quantity_orders_cap_the_triple_and_the_pair(monkeypatch):
    """Kills certify.x_certify_steady__mutmut_263 (quantity_orders not passed to the triple's
    richardson_estimates), _184 (the pair's cap looked up under None: a quantity's own order
    ignored) and _189 (the pair's estimate SAFETY·d₂/(2^q − 2)). p = N⁻² (order 2), u = N⁻³ with
    quantity_orders {u: 3}: on the triple (8, 16, 32) u's ratio 8 is trusted, est_u = 1.5·d₂/7
    = 1.5/2^15 (capped at 4: 1.5·d₂/3). At a tighter tol the pair (64, 128) follows: est_p =
    1.5·d₂/3 = 1.5/2^14 (= its prediction); u's own pair estimate 1.5·d₂/7 = 1.5/2^21 is below
    its prediction/PAIR_SLACK = (1.5/2^15)/16/2, which is then the estimate (with the base cap,
    1.5·d₂/3 = 3.5/2^21 would exceed it)."""
    qo = {"u": 3.0}
    s = _Scripted(monkeypatch, C={"p": 1.0, "u": 1.0}, q={"p": 2.0, "u": 3.0})
    est = s.certify(1.5 / 1024, quantity_orders=qo).error_estimate
    assert s.calls == [(8, 0), (8, 1), (8, 2)] and est["method"] == "richardson"
    assert est["p"] == 1.5 / 1024 and est["u"] == 1.5 / 2 ** 15
    s = _Scripted(monkeypatch, C={"p": 1.0, "u": 1.0}, q={"p": 2.0, "u": 3.0})
    est = s.certify(2.0 * (1.5 / 1024) / 3.99 ** 2, quantity_orders=qo).error_estimate
    assert s.calls == [(8, 0), (8, 1), (8, 2), (64, 0), (64, 1)]
    assert est["method"].startswith("richardson (pair at the predicted grid")
    assert est["p"] == 1.5 / 2 ** 14 and est["u"] == 1.5 / 2 ** 15 / 16 / 2
    assert 1.5 * (7 / 2 ** 21) / 3 > est["u"] > 1.5 * (7 / 2 ** 21) / 7


def _reuse_error(N):
    """0.5 N⁻² + 3 N⁻³, with the first grid (23 cells) off the power law: ratio 2 on (23, 46, 92)."""
    base = lambda N: 0.5 * N ** -2.0 + 3.0 * N ** -3.0
    return base(46) + 2.0 * (base(46) - base(92)) if N == 23 else base(N)


def test_certify_steady_reuses_a_level_3_grid_exactly_reuse_above_the_predicted_base():
    """Kills certify.x_certify_steady__mutmut_59 (solved grids keyed by n·2·level: the level-3
    grid filed as 138 cells, not 184) and _425 (the REUSE bar c ≤ 1.15 n_b tightened to <). With
    n₀ = 23 the first triple is pre-asymptotic (ratio 2), the second (46, 92, 184) is, and at
    tol = 2·ext/3.47³ its extrapolation predicts a triple ending at 184·3.47, base
    ⌈184·3.47/4⌉ = 160, with REUSE·160 = 184.0 exactly: the solved 184-cell grid (23, level 3)
    starts the new sequence (warm start of its refinements), 184/368/736, one solve fewer than
    160/320/640. The history's n/level are relative to the sequence's first grid."""
    from edema_verify.certify import REUSE
    assert REUSE * 160 == 184.0
    g = _Steady(_reuse_error)
    sol = g.certify(2.0 * 1.8728094818090603e-06 / 3.47 ** 3, n0=23, extrapolate=True)
    est = sol.error_estimate
    h = est["details"]["history"]
    assert h[1]["extrapolated_estimate"] == pytest.approx(1.8728094818090603e-06, rel=1e-9)
    tol = 2.0 * 1.8728094818090603e-06 / 3.47 ** 3
    assert 159.0 < 184 * (2.0 * h[1]["extrapolated_estimate"] / tol) ** (1.0 / 3.0) / 4.0 <= 160.0
    assert [(n, lv) for n, lv, _ in g.calls] == [(23, lv) for lv in range(6)]
    assert g.calls[4][2] is g.answers[3] and g.calls[5][2] is g.answers[4]
    assert est["method"].startswith("richardson-extrapolated") and est["details"]["grids"] == [184, 368, 736]
    assert [(x["n"], x["level"]) for x in h] == [(23, 2), (23, 3), (184, 2)]
    assert est["relative"] <= tol


def test_certify_steady_default_level_cap_is_n0_times_4096():
    """Kills certify.x_certify_steady__mutmut_2 (max_level's default 12 raised to 13: the cap
    doubled to n₀·2^13). An exact order-2 sequence (e = 0.5 N⁻²) whose first triple predicts a
    60000-cell grid is refused up front with n₀ = 10 and the default cap 10·2^12 = 40960."""
    from edema_verify.certify import certify_steady
    from edema_verify.errors import ConvergenceError
    v = _Steady(lambda N: 0.5 * N ** -2.0).certify(1.0).error_estimate["relative"]
    g = _Steady(lambda N: 0.5 * N ** -2.0)
    with pytest.raises(ConvergenceError, match=r"needs about 60000 cells, beyond the 40960 allowed"):
        certify_steady(types.SimpleNamespace(name="synthetic"), g.scene, 2.0 * v * (40 / 60000.0) ** 2, g,
                       n0=10, order=2.0)
    assert len(g.calls) == 3


class _Bumped(_Steady):
    """_Steady with p multiplied by 1 + (0.5/N)·exp(−((R − 0.3)/1e-6)²): a first-order local error
    (ratio 2, never asymptotic) that no default probe point (multiples of 1/32, the layer bound
    0.2) comes near."""

    def __call__(self, n, level, guess):
        sol = super().__call__(n, level, guess)
        inner, N = sol.interpolant, n * 2 ** level

        def interp(R):
            out = dict(inner(R))
            out["p"] = out["p"] * (1.0 + 0.5 / N * np.exp(-((np.asarray(R) - 0.3) / 1e-6) ** 2))
            return out
        sol.interpolant = interp
        return sol


def test_certify_steady_extra_points_join_every_probe():
    """Kills certify.x_certify_steady__mutmut_8 (extra_points dropped from the evaluator: the
    differences taken on the default probe only). The local error at R = 0.3 is invisible to the
    default probe, where the sequence certifies on its first triple; with extra_points = (0.3,)
    it is seen, never asymptotic, and refinement runs into the cap (10·2³ cells)."""
    from edema_verify.certify import certify_steady
    from edema_verify.errors import ConvergenceError
    be = types.SimpleNamespace(name="synthetic")
    g = _Bumped(lambda N: 0.5 * N ** -2.0)
    sol = certify_steady(be, g.scene, 1e-3, g, n0=10, order=2.0, max_level=3)
    assert g.grids() == [10, 20, 40] and sol.error_estimate["relative"] <= 1e-3
    g = _Bumped(lambda N: 0.5 * N ** -2.0)
    with pytest.raises(ConvergenceError, match=r"needs about 160 cells, beyond the 80 allowed"):
        certify_steady(be, g.scene, 1e-3, g, n0=10, order=2.0, max_level=3, extra_points=(0.3,))
    assert g.grids() == [10, 20, 40, 80]


class _Counted(_Steady):
    """_Steady whose answers log every call of their own interpolant: (cells, the points asked for)."""

    def __init__(self, eu):
        super().__init__(eu)
        self.evaluations = []

    def __call__(self, n, level, guess):
        sol = super().__call__(n, level, guess)
        inner, N = sol.interpolant, n * 2 ** level

        def interp(R):
            self.evaluations.append((N, np.asarray(R).shape, np.asarray(R, dtype=float).tobytes()))
            return inner(R)
        sol.interpolant = interp
        return sol


def test_certify_steady_evaluates_each_answer_once_per_point_set():
    """Kills certify.x_certify_steady__mutmut_53, _54 (the answers' interpolants not wrapped in
    _Memo: the getattr of 'interpolant' misspelt). Module docstring: while an answer is certified
    its evaluations are kept per point set, so the differences, the extrapolations built on it and
    their periphery searches evaluate each answer once per probe. On the extrapolated route the
    middle answer of the triple is the fine answer of one extrapolation and the coarse one of the
    next, both evaluated on the same probe and periphery points: without the memo those are
    evaluated twice. The answer returned is the same either way."""
    e = lambda N: 0.5 * N ** -2.0 + 3.0 * N ** -3.0
    g = _Counted(e)
    sol = g.certify(1.0, extrapolate=True)
    assert sol.error_estimate["method"].startswith("richardson-extrapolated")
    assert len(g.evaluations) > 3 and len(set(g.evaluations)) == len(g.evaluations)
    assert all(callable(a.interpolant) and not hasattr(a.interpolant, "release") for a in g.answers)


def test_memo_evaluates_each_point_set_once_as_floats_and_read_only():
    """Kills certify.xǁ_Memoǁ__call____mutmut_3 (the points not converted to float: [0, 1] and
    [0.0, 1.0] cached as different keys and the interpolant handed integers) and _13 (the cached
    arrays left writeable: a caller editing one would corrupt every later evaluation of that
    answer during certification). release() puts the plain interpolant back."""
    from edema_verify.certify import _Memo
    seen = []

    def interp(R):
        seen.append(R.dtype)
        return {"u": 2.0 * R, "p": R + 1.0}
    sol = types.SimpleNamespace(interpolant=interp)
    m = _Memo(sol)
    assert sol.interpolant is m
    a = m([0, 1])
    b = m(np.array([0.0, 1.0]))
    assert seen == [np.float64] and b is a and a["u"].tolist() == [0.0, 2.0]
    assert not a["u"].flags.writeable and not a["p"].flags.writeable
    with pytest.raises(ValueError):
        a["p"][0] = 5.0
    m.release()
    assert sol.interpolant is interp


def test_certify_dynamic_time_cut_is_at_most_sixteen_and_reuses_the_tight_run():
    """Kills certify.x_certify_dynamic__mutmut_155 (the time estimate SAFETY·d·17/15 instead of
    16/15: error ∝ rtol, so rtol/16 leaves 1/16 of it, d = 15/16 of the error), _222 (the rtol
    cut min(16, …) instead of min(1/16, …): a time error barely over its share cut by 0.34 only)
    and _237 (the rtol/16 run not recognised as the new answer: solved again). Time error
    4·rtol: at rtol = 0.05 tol the total just exceeds tol, 0.5(tol − space)/time = 0.34 > 1/16,
    so rtol is cut by 1/16 exactly, the rtol/16 run already made is the answer, and only its own
    rtol/16 check is solved; the time estimate is 1.5·16/15 × that pair's difference."""
    from edema_verify.quantities import dynamic_quantities, probe, relative_differences, worst
    g = _DynamicGrids(lambda N: 0.5 * N ** -2.0, lambda rtol: 4.0 * rtol)
    tol = 1e-3
    r0 = 0.05 * tol
    sol = g.certify(tol)
    d, h = sol.error_estimate["details"], sol.error_estimate["details"]["history"]
    space, t1 = h[0], h[1]
    assert t1["estimate"] > tol and 0.5 * (tol - space["estimate"]) / t1["time_estimate"] > 1.0 / 16.0
    assert g.calls == [(8, 0, r0), (8, 1, r0), (8, 2, r0), (8, 2, r0 / 16.0), (8, 2, r0 / 256.0)]
    assert sol is g.answers[3] and d["rtol"] == r0 / 16.0
    t = [0.5, 1.0, 2.0]
    Q = lambda s, on: dynamic_quantities(s, probe(on), t)
    dt = relative_differences(Q(g.answers[3], g.answers[3]), Q(g.answers[4], g.answers[3]))
    assert d["time"] == pytest.approx(1.5 * 16.0 / 15.0 * worst(dt), rel=1e-12)
    assert sol.error_estimate["relative"] <= tol


def test_certify_dynamic_records_its_times_as_floats():
    """Kills certify.x_certify_dynamic__mutmut_7 (times not converted to float: integer times
    published as [1, 2] in the record's JSON)."""
    from edema_verify.certify import certify_dynamic
    g = _DynamicGrids(lambda N: 0.5 * N ** -2.0)
    sol = certify_dynamic(types.SimpleNamespace(name="synthetic"), g.scene, 1e-2, g, n0=8, order=2.0, times=[1, 2])
    times = sol.error_estimate["details"]["times"]
    assert times == [1.0, 2.0] and all(type(x) is float for x in times)


# ------------------------------------------------------------------------------------- exact

LAM_E, MU_E = 2.3, 0.7         # λ + 2μ = 3.7


def _exact_scene(**kw):
    from edema_verify.scene import Scene
    base = dict(kinematics="small", edges=(0.2,), Lp=(10.0, 0.1), gamma=1.0, Y=1.7, lam=2.3, mu=0.7)
    base.update(kw)
    return Scene(**base)


def test_exact_fields_are_linear_elasticity_of_its_own_u_and_p():
    """Kills the exact.xǁExactSmallStrainǁfields mutants (no fast test called ``fields`` directly;
    the conformance and the derived checks go through ``solution()``): the closed form's fields are
    the small-strain ones of its own (u, u′, p), with λ + 2μ ≠ 1: er = u′, et = u/R,
    σ_rr = λ(er + 2et) + 2μ er, J = 1 + er + 2et, compressive stress p − σ."""
    from edema_verify.exact import ExactSmallStrain
    sc = _exact_scene()
    ex = ExactSmallStrain(sc)
    R = np.array([0.1, 0.2, 0.45, 0.9])
    e = ex.eval(R)
    f = ex.fields(R)
    er, et = e["du"], e["u"] / R
    srr, stt = LAM_E * (er + 2 * et) + 2 * MU_E * er, LAM_E * (er + 2 * et) + 2 * MU_E * et
    for k, v in {"u": e["u"], "p": e["p"], "strain_r": er, "strain_t": et, "J": 1 + er + 2 * et,
                 "sigma_rr": srr, "sigma_tt": stt, "compressive_stress_r": e["p"] - srr,
                 "compressive_stress_t": e["p"] - stt, "f": R + e["u"]}.items():
        np.testing.assert_allclose(f[k], v, rtol=1e-13, atol=1e-16, err_msg=k)


def test_exact_solution_object_nodes_and_constructor():
    """Kills exact.x_exact_small_strain__mutmut_1, exact.x_exact_solution__mutmut_1 and
    exact.xǁExactSmallStrainǁsolution__mutmut_1, _10, _11, _16, _18, _19, _25, _26, _38, _39 (the
    closed form's Solution on other nodes, none, or under another backend name) and
    xǁExactSmallStrainǁ__init____mutmut_2, _3 (the refusal of a forced scene losing its reason).
    The closed form as a Solution carries the uniform 2001-node grid (the documented default) plus
    the layer bounds, labelled backend 'exact', one per node count; a forced scene is refused."""
    from edema_verify.exact import ExactSmallStrain, exact_small_strain, exact_solution
    from edema_verify.scene import Forcing
    sc = _exact_scene(edges=(0.20005,))
    ex = exact_small_strain(sc)
    assert isinstance(ex, ExactSmallStrain) and ex.scene is sc
    for sol in (ex.solution(), exact_solution(sc)):
        assert sol.backend == "exact"
        np.testing.assert_array_equal(sol.R, np.unique(np.concatenate([np.linspace(0.0, 1.0, 2001), [0.20005]])))
        np.testing.assert_allclose(sol.u, ex.eval(sol.R)["u"], rtol=0, atol=0)
    assert ex.solution() is ex.solution() and ex.solution(11).R.size == 12
    with pytest.raises(ValueError, match=r"^the closed-form solution is for unforced scenes only$"):
        ExactSmallStrain(_exact_scene(forcing=Forcing(p_outer=0.1)))


def test_exact_eval_takes_integer_points_and_raises_no_floating_point_error():
    """Kills exact.xǁExactSmallStrainǁeval__mutmut_3, _5 (R not converted to float: integer
    points give integer output arrays, u(1) and p(0) truncated) and _82 (R ≥ 0 as the safe
    divisor test: 0/0 evaluated at the centre, 'invalid value' warnings, an error under
    np.errstate('raise'))."""
    from edema_verify.exact import ExactSmallStrain
    ex = ExactSmallStrain(_exact_scene())
    a, b = ex.eval([0, 1]), ex.eval(np.array([0.0, 1.0]))
    for k in ("u", "du", "p", "dp"):
        assert a[k].dtype == np.float64
        np.testing.assert_array_equal(a[k], b[k])
    assert b["p"][0] > 0.1
    with np.errstate(all="raise"):
        e = ex.eval(np.array([0.0, 0.5]))
    assert e["u"][0] == 0.0 and e["du"][0] == pytest.approx((e["p"][0] + ex.c) / (ex.scene.lam + 2 * ex.scene.mu) / 3.0, rel=1e-14)


def test_exact_uncertainty_rules():
    """Kills exact.xǁExactSmallStrainǁuncertainty__mutmut_10, _12, _13, _15, _16, _18, _20, _21
    (the rule without extended precision: 10·eps·Ȳ over each quantity's scale, floored at 1e-15)
    and _52 (a stretch no longer given at least its strain's uncertainty). An evaluation in
    float64 is the case of a platform without extended precision; the stretch rule matters where
    float64 cancels (Lp̄ = 1e-6, module docstring), so that the strains carry a real rounding."""
    from edema_verify.exact import ExactSmallStrain
    from edema_verify.quantities import probe, steady_quantities
    sc = _exact_scene(Y=3.0)
    ex = ExactSmallStrain(sc, np.float64)
    P = probe(ex.solution(101))
    out = ex.uncertainty(P)
    sc_q = steady_quantities(ex.solution(), P).scales
    eps = np.finfo(np.float64).eps
    assert set(out) == set(sc_q)
    for k, v in sc_q.items():
        assert out[k] == max(1e-15, 10 * eps * 3.0 / v), k
    assert out["u"] > 1e-15
    tiny = ExactSmallStrain(_exact_scene(Lp=(1e-6, 1e-6)))
    out = tiny.uncertainty(probe(tiny.solution(101)))
    for k in ("r", "t"):
        assert out[f"strain_{k}"] > 1e-15 and out[f"stretch_{k}"] >= out[f"strain_{k}"]


def test_laplace_reference_scales_with_the_time_scale_and_load():
    """Kills the exact.xǁLaplaceReferenceǁe0 and p mutants (no fast test called them) and
    _parts__mutmut_4, _22 (s·M for s/M, Lp/Ȳ for Lp·Ȳ: invisible with the defaults M = Ȳ = 1).
    In Laplace space P(s; M) = G(s/M)/M, so p(r, t; M) = p(r, M t; 1) and e(0, t; M) =
    e(0, M t; 1)/M; every value is ∝ Ȳ; p(0, t) from ``p`` equals ``p0``; and at late times
    p(r, t) and e(0, t) reach the steady closed form (Γ̄ = ∞, constant Lp̄). Likewise t_ss(M) =
    t_ss(1)/M, also where the root lies beyond the first bracket 10/max(Lp̄, 1) (kills
    xǁLaplaceReferenceǁt_ss__mutmut_23: the bracket never widened, brentq's signs equal)."""
    from edema_verify.exact import ExactSmallStrain, LaplaceReference
    from edema_verify.scene import Scene
    one = LaplaceReference(2.0, Y=1.0, lam=0.5, mu=0.25)
    two = LaplaceReference(2.0, Y=3.0, lam=1.0, mu=0.5)             # M = 2
    t = np.array([0.05, 0.3])
    np.testing.assert_allclose(two.p0(t), 3.0 * one.p0(2 * t), rtol=1e-10)
    np.testing.assert_allclose(two.e0(t), 3.0 * one.e0(2 * t) / 2.0, rtol=1e-10)
    np.testing.assert_allclose(two.p([0.0, 0.5], t[:1]), 3.0 * one.p([0.0, 0.5], 2 * t[:1]), rtol=1e-10)
    assert two.p([0.0], t[:1])[0, 0] == pytest.approx(two.p0(t[:1])[0], rel=1e-12)
    ex = ExactSmallStrain(Scene(kinematics="small", Lp=(2.0,), gamma=float("inf"), Y=3.0, lam=1.0, mu=0.5))
    e = ex.eval(np.array([0.0, 0.5]))
    late = [20.0]
    np.testing.assert_allclose(two.p([0.0, 0.5], late)[0], e["p"], rtol=1e-9)
    assert two.e0(late)[0] == pytest.approx(3.0 * e["du"][0], rel=1e-9)        # u′(0) = e(0)/3
    assert two.p0_steady() == pytest.approx(e["p"][0], rel=1e-12)
    slow = LaplaceReference(0.3, lam=0.001, mu=0.001)        # M = 0.003: t_ss ≈ 17, beyond the first bracket 10
    assert slow.t_ss() == pytest.approx(LaplaceReference(0.3).t_ss() / 0.003, rel=1e-8)


def test_exact_closed_form_on_thin_stiff_layers_and_its_derivatives():
    """Kills exact.xǁ_Layerǁ__init____mutmut_15, _16 (the small basis of a layer expanded about
    1.5(a + c) or (a − c)/2 instead of its midpoint: for a thin stiff layer, k·width = 1, the two
    basis functions become nearly parallel and the closed form singular or wrong by 1e10 in u),
    xǁ_Layerǁbasis__mutmut_130 (e^{−k(r+a)} for e^{−k(r−a)}: at Lp̄ = 1e6 on [0.5, 1] the
    unnormalised basis underflows and the system is singular) and _139 (the derivative of the
    rising exponential with c/… for c·…: p′ no longer the derivative of p in an inner stiff
    layer). Checks: the thin-layer closed form's rounding stays at float64 level, the stiff one
    is p = Ȳ deep inside and flat, and p′, u′ are the derivatives of p, u in every layer
    (central differences, h = 1e-6)."""
    from edema_verify.exact import ExactSmallStrain
    from edema_verify.quantities import probe
    thin = ExactSmallStrain(_exact_scene(edges=(0.2, 0.21), Lp=(10.0, 1e4, 0.1)))
    assert max(thin.uncertainty(probe(thin.solution(101))).values()) <= 1e-13
    assert abs(thin.eval(np.array([0.205]))["u"][0]) < 0.1
    stiff = ExactSmallStrain(_exact_scene(edges=(0.5,), Lp=(1.0, 1e6)))
    e = stiff.eval(np.array([0.75]))
    assert e["p"][0] == pytest.approx(1.7, rel=1e-12) and abs(e["dp"][0]) < 1e-12
    assert max(stiff.uncertainty(probe(stiff.solution(101))).values()) <= 1e-13
    ex = ExactSmallStrain(_exact_scene(edges=(0.2, 0.6), Lp=(10.0, 1e3, 0.1)))
    R = np.array([0.1, 0.3, 0.45, 0.55, 0.8])
    h = 1e-6
    lo, mid, hi = ex.eval(R - h), ex.eval(R), ex.eval(R + h)
    for f, df in (("p", "dp"), ("u", "du")):
        np.testing.assert_allclose((hi[f] - lo[f]) / (2 * h), mid[df], rtol=1e-6, atol=1e-9, err_msg=f)


# ---------------------------------------------------------------------------------- backends/fd

def _fd_system(kinematics="finite", gamma=3.0, n=4, forcing=None, R=None):
    from edema_verify.backends import fd
    from edema_verify.grids import layer_grid
    from edema_verify.scene import Scene
    sc = Scene(kinematics=kinematics, edges=(0.3,), Lp=(10.0, 0.5), gamma=gamma, Y=1.3, lam=2.3, mu=0.7,
               forcing=forcing)
    if R is None:
        R = layer_grid(sc, n, 0, graded=True, origin=fd.ORIGIN)
    return fd, sc, fd.FDSystem(sc, R)


def _state(sysm):
    """A smooth admissible state (u = 0 at R = 0, u(1) = u_outer; p arbitrary)."""
    R = sysm.R
    u = 0.04 * R * (1 - R) + sysm.scene.terms.u_outer * R ** 3
    p = 0.8 - 0.5 * R ** 2 + 0.1 * np.sin(3 * R)
    return sysm.pack(u, p)


def _complex_step(F, x):
    J = np.empty((x.size, x.size))
    for j in range(x.size):
        xc = x.astype(complex)
        xc[j] += 1e-200j
        J[:, j] = F(xc).imag / 1e-200
    return J


@pytest.mark.parametrize("case", ["finite-robin", "finite-forced", "finite-dirichlet-N2", "small-dirichlet"])
def test_fd_band_jacobian_is_the_exact_derivative_of_the_residual(case):
    """Kills backends.fd.xǁFDSystemǁjacobian__mutmut_277, _293, _304, _312, _415, _444 and
    xǁFDSystemǁ__init____mutmut_124, _127, _128, _129, _154, _157 (the band Jacobian's
    entries or the node-strain stencils Er, Et it is assembled from) and
    xǁFDSystemǁnode_strains__mutmut_5 (u′(0) = u₁·h₀: the residual no longer what the
    Jacobian differentiates). The module docstring states the Jacobian is exact: against a dense
    complex-step Jacobian of the residual (exact to rounding) on a graded two-layer grid, finite
    strain with Γ̄ = 3 (with and without boundary data u_outer, p_outer), finite strain with
    Γ̄ = ∞ on the smallest grid (N = 2, where the p_N row touches u_0), and small strain. A wrong
    entry costs Newton its quadratic convergence, or its convergence."""
    from edema_verify.scene import Forcing
    if case == "finite-robin":
        fd, sc, sysm = _fd_system()
    elif case == "finite-forced":
        fd, sc, sysm = _fd_system(forcing=Forcing(u_outer=0.01, p_outer=0.2))
    elif case == "finite-dirichlet-N2":
        fd, sc, sysm = _fd_system(gamma=math.inf, R=np.array([0.0, 0.3, 1.0]))
    else:
        fd, sc, sysm = _fd_system(kinematics="small", gamma=math.inf)
    x = _state(sysm)
    J = sysm.jacobian(x).toarray()
    ref = _complex_step(sysm.residual, x)
    np.testing.assert_allclose(J, ref, rtol=1e-11, atol=1e-12 * np.abs(ref).max())
    assert fd._node_pattern(sysm.N).toarray()[ref != 0].all()      # the pattern covers the Jacobian


def test_fd_node_strains_stencils_and_packing():
    """Kills backends.fd.xǁFDSystemǁ__init____mutmut_94, _99 (the one-sided derivative at R = 1
    built from the wrong spacings: not exact for a quadratic on a nonuniform grid) and the
    xǁFDSystemǁpack mutants, x__node_pattern__mutmut_48 (the pattern built out of bounds for
    N ≥ 6) (no fast test packed a state: the unknowns are interleaved
    u₀, p₀, u₁, p₁, …, module docstring). The node strains use the three-point derivative, exact
    for u = aR + bR² at every node but R = 0, where u′ ≈ u₁/h₀ (and et = u′)."""
    fd, sc, sysm = _fd_system(R=np.array([0.0, 0.1, 0.3, 0.45, 0.62, 0.8, 1.0]))
    R = sysm.R
    u = 0.03 * R - 0.02 * R ** 2
    er, et = sysm.node_strains(u)
    np.testing.assert_allclose(er[1:], 0.03 - 0.04 * R[1:], rtol=0, atol=1e-13)
    np.testing.assert_allclose(et[1:], u[1:] / R[1:], rtol=1e-14)
    assert er[0] == et[0] == pytest.approx(u[1] / R[1], rel=1e-14)
    p = 1.0 - R
    x = sysm.pack(u, p)
    assert x.shape == (2 * R.size,)
    np.testing.assert_array_equal(x[0::2], u)
    np.testing.assert_array_equal(x[1::2], p)
    assert fd._node_pattern(30).shape == (62, 62)             # any grid size, not only the small ones
    su, sp_ = sysm.split(x)
    np.testing.assert_array_equal(su, u)
    np.testing.assert_array_equal(sp_, p)


def test_fd_admissible_states():
    """Kills backends.fd.xǁFDSystemǁadmissible__mutmut_2, _4 (small strain has no admissibility
    limit: every state is admissible; the mutants refuse them, or check the finite-strain bound
    −1): a small-strain state with a strain below −1 is admissible, a finite-strain one is not."""
    fd, sc, small = _fd_system(kinematics="small")
    u = -1.5 * small.R * (1 - small.R)                     # er, et < −1 near the centre
    x = small.pack(u, np.zeros_like(u))
    assert small.admissible(x) is True
    _, _, finite = _fd_system()
    assert finite.admissible(finite.pack(u, np.zeros_like(u))) is False
    assert finite.admissible(_state(finite)) is True


def test_fd_answer_record_grid_timing_and_warm_start(monkeypatch):
    """Kills backends.fd.xǁFDBackendǁ_solve__mutmut_2 (ungraded grid by default), _60, _73 (the
    warm start garbled or dropped: a warm start from the answer itself must converge at once),
    _95, _113, _114, _120, _140, _145 (the answer's backend name, message, iteration count and
    diagnostics keys) and _105, _135, _136, _138 (setup and solve times: the clock is scripted,
    t₀…t₃ = 1, 3, 7, 15 s, so setup = (t₁ − t₀) + (t₃ − t₂) = 10 s and solve = t₂ − t₁ = 4 s)."""
    from edema_verify.api import get_backend
    from edema_verify.grids import layer_grid
    from edema_verify.scene import Scene, named_scene
    fdb = get_backend("fd")
    from edema_verify.backends import fd
    sc = named_scene("fig3", Y=3.0)                                 # finite strain, a large load
    sol = fdb._solve(sc, 20)
    stiff = Scene(kinematics="small", edges=(0.2,), Lp=(1e4, 0.1))          # boundary layers: the grid is graded
    graded = layer_grid(stiff, 20, 0, graded=True, origin=fd.ORIGIN)
    assert graded.size != layer_grid(stiff, 20, 0, graded=False, origin=fd.ORIGIN).size or \
        np.any(graded != layer_grid(stiff, 20, 0, graded=False, origin=fd.ORIGIN))
    np.testing.assert_array_equal(fdb._solve(stiff, 20).R, graded)
    assert sol.backend == "fd" and sol.message == "Newton converged" and sol.iterations >= 3
    assert set(sol.diagnostics) == {"newton_step", "continuation", "unknowns"}
    assert sol.diagnostics["unknowns"] == 2 * sol.R.size
    again = fdb._solve(sc, 20, guess=sol)
    assert again.iterations <= 1
    np.testing.assert_allclose(again.p, sol.p, rtol=0, atol=1e-10)
    clock = iter([1.0, 3.0, 7.0, 15.0])
    monkeypatch.setattr(fd, "time", types.SimpleNamespace(perf_counter=lambda: next(clock)))
    timed = fdb._solve(sc, 20, guess=sol)
    assert (timed.setup_time, timed.solve_time) == (10.0, 4.0)


def test_fd_dynamic_default_rtol():
    """Kills backends.fd.xǁFDBackendǁ_solve__mutmut_3 (the dynamic BDF tolerance default 1e-8
    replaced by 1.00000001: an answer with no accuracy at all)."""
    from edema_verify.api import get_backend
    from edema_verify.scene import named_scene
    sol = get_backend("fd")._solve(named_scene("fig5", t_end=0.05), 10)
    assert sol.resolution["rtol"] == 1e-8


# ---------------------------------------------------------------------------- backends/spectral

def _geometric_coefficients(N, rho_u, rho_p, floor_from=None):
    """One piece's Chebyshev coefficients (N+1, 4) for (u, u′, p, p′): |c_k| = ρ^k exactly
    (u′, p′ columns are not read by the decay fit), optionally zero from index floor_from on."""
    k = np.arange(N + 1, dtype=float)
    c = np.zeros((N + 1, 4))
    c[:, 0], c[:, 2] = rho_u ** k, rho_p ** k
    if floor_from is not None:
        c[floor_from:, [0, 2]] = 0.0
    return c


def _system():
    from edema_verify.backends.spectral import SpectralSystem, pieces
    from edema_verify.scene import named_scene
    sc = named_scene("fig3", kinematics="small")
    return SpectralSystem(sc, pieces(sc), 8)


def test_spectral_decay_fit_of_geometric_coefficients():
    """Kills backends.spectral.xǁSpectralSystemǁdecay__mutmut_6 (every set reported as fitted:
    'resolved' never true), _9 (N read from the second piece: a one-piece answer fails), _32,
    _33, _35, _37, _40, _41 (pieces with different N: wrong columns, scales or N), _61 (the fit
    window starting at n/3 instead of ⌊n/3⌋: the tail extrapolated from shifted k), _78 (exactly
    four points above rounding not fitted) and _94 (the weights summed over both fields at once:
    fields with different numbers of points get wrong means). For |c_k| = ρ^k the least-squares
    line through log max_{j≥k}|c_j| is exact: ρ is the slowest field's ratio and the tail the
    largest ρ^N / scale, with scale = Σ|c_k| ≥ max|f| (p's; u's floored at 1e-4 of it). Kills
    _37 too (u′'s column fitted in place of u's when the pieces' N differ)."""
    s = _system()
    N = 16                                   # ⌊16/3⌋ = 5: the fit window k = 5…16
    one = [_geometric_coefficients(N, 0.5, 0.3)]
    rho, tail, resolved = s.decay(one)
    su, sp_ = sum(0.5 ** k for k in range(N + 1)), sum(0.3 ** k for k in range(N + 1))
    assert rho == pytest.approx(0.5, rel=1e-12) and resolved is False
    assert tail == pytest.approx(max(0.5 ** N / su, 0.3 ** N / sp_), rel=1e-10)
    two = [_geometric_coefficients(N, 0.5, 0.3), _geometric_coefficients(10, 0.2, 0.6)]     # N differs
    rho, tail, resolved = s.decay(two)
    su = max(sum(0.5 ** k for k in range(N + 1)), sum(0.2 ** k for k in range(11)))
    sp_ = max(sum(0.3 ** k for k in range(N + 1)), sum(0.6 ** k for k in range(11)))
    assert rho == pytest.approx(0.6, rel=1e-12)
    assert tail == pytest.approx(max(0.5 ** N / su, 0.3 ** N / sp_, 0.2 ** 10 / su, 0.6 ** 10 / sp_), rel=1e-10)
    # p above rounding on k ≤ 8 (four points of the window 5…16), u on k ≤ 12 (eight points);
    # the u′ column (not fitted) decays slowest
    mixed = _geometric_coefficients(N, 0.3, 0.5)
    mixed[9:, 2] = 0.0
    mixed[13:, 0] = 0.0
    mixed[:, 1] = 0.9 ** np.arange(N + 1)
    rho, tail, resolved = s.decay([mixed])
    assert rho == pytest.approx(0.5, rel=1e-12) and resolved is False
    su, sp_ = sum(0.3 ** k for k in range(13)), sum(0.5 ** k for k in range(9))
    assert tail == pytest.approx(max(0.3 ** N / su, 0.5 ** N / sp_), rel=1e-10)
    two[1][:, 1] = 0.95 ** np.arange(11)                  # u′ of the second piece: never fitted
    assert s.decay(two)[0] == pytest.approx(0.6, rel=1e-12)
    flat = [_geometric_coefficients(N, 0.5, 0.3, floor_from=1)]                  # only c_0: rounding level
    assert s.decay(flat) == (0.0, 0.0, True)


def _spectral_tol(scene, tol, **opts):
    """A --tol spectral answer, with the setup time of every solve it made."""
    from edema_verify.api import get_backend
    be = get_backend("spectral")
    setups = []
    orig = be._solve_points

    def recording(*a, **k):
        sol = orig(*a, **k)
        setups.append(sol.setup_time)
        return sol
    be.__dict__["_solve_points"] = recording
    try:
        sol = be._solve_tol(scene, tol, **opts)
    finally:
        del be.__dict__["_solve_points"]
    return sol, setups


def test_spectral_tol_answer_records_its_method_decay_and_history():
    """Kills backends.spectral.xǁSpectralBackendǁ_solve_tol__mutmut_44 (only the last solve's
    setup time counted), _86, _87 (the displacement exponent 1.5 dropped or applied to every
    quantity), _93, _95 (the measured error ratio lost), _155, _156, _162, _168, _169, _171
    (the published method and details: decay, tail ratio, coarse N) and _181, _182 (the
    resolution history). Fig 3 (finite strain) at tol 1e-8 from N₀ = 12: the record names the
    geometric remainder, the decay of the accepted answer's coefficients, the coarse N and a tail
    ratio ≤ 1/2, and the history holds every (N, change) after the first."""
    from edema_verify.scene import named_scene
    sol, setups = _spectral_tol(named_scene("fig3"), 1e-8)
    est = sol.error_estimate
    assert est["method"] == ("geometric remainder of the change from the coarser N (decay fitted to the "
                             "Chebyshev coefficients)")
    d = est["details"]
    assert set(d) == {"decay", "tail_ratio", "coarse_n"}
    assert d["decay"] == sol._decay[0] and 0.0 < d["decay"] < 1.0
    assert 0.0 < d["tail_ratio"] <= 0.5 and d["coarse_n"] == 12
    h = sol.diagnostics["resolution_history"]
    assert len(h) == len(setups) - 1 >= 1 and h[-1][0] == sol.resolution["points_per_piece"]
    assert all(v > 0 for _, v in h)
    assert sol.setup_time == pytest.approx(sum(setups), rel=1e-12)
    assert est["relative"] <= 1e-8


def test_spectral_tol_at_rounding_level_and_newton_options():
    """Kills backends.spectral.xǁSpectralBackendǁ_solve_tol__mutmut_103, _104 (the rule for two
    answers at rounding level: an IndexError, or no estimate so N grows to the cap), _164, _165,
    _172, _174, _175, _176 (its method name) and _23 (the caller's Newton options dropped).
    At Γ̄ = 0 nothing leaves the tissue: p ≡ Ȳ, u ≡ 0, no Chebyshev coefficient above rounding,
    and the answer is certified by its change. maxiter = 1 cannot converge finite strain: the
    loud failure must come through."""
    from edema_verify.errors import ConvergenceError
    from edema_verify.scene import named_scene
    sol, _ = _spectral_tol(named_scene("fig3", gamma=0.0), 1e-8)
    assert sol.error_estimate["method"] == "rounding level (no coefficient above rounding)"
    assert sol.error_estimate["relative"] <= 1e-8
    with pytest.raises(ConvergenceError):
        _spectral_tol(named_scene("fig3", Y=3.0), 1e-6, maxiter=1)


def test_spectral_rounding_noise_record():
    """Kills backends.spectral.xǁSpectralBackendǁrounding__mutmut_13, _17 (the Jacobian not
    rebuilt when Newton kept no factorisation: no rounding floor at all), _44 (a periphery
    maximum's noise multiplied by its scale) and _51 (the outflow's noise under another key).
    A maximum moves by at most its field's largest change, in the same scale, so its noise equals
    that of the field for the compressive stresses."""
    from edema_verify.api import get_backend
    from edema_verify.quantities import probe
    from edema_verify.scene import named_scene
    be = get_backend("spectral")
    sol = be._solve(named_scene("fig3"), 24)
    P = probe(sol)
    out = be.rounding(sol, P)
    assert "outflow" in out and out["outflow"] < 1e-10
    for k in ("r", "t"):
        assert out[f"max_compressive_stress_{k}"] == out[f"compressive_stress_{k}"]
    sol._lu = None
    again = be.rounding(sol, P)
    assert set(again) == set(out) and max(again.values()) < 1e-10


def test_spectral_answer_record_and_warm_start():
    """Kills backends.spectral.xǁSpectralBackendǁ_solve_points__mutmut_74 (p's nodes on later
    pieces misaligned: p shorter than R), _78, _90, _102, _111, _119, _128, _134, _137 (the
    answer's coefficient tail, backward error, iterations, message, resolution and diagnostics
    keys) and xǁSpectralBackendǁ_solve__mutmut_16 (the guess dropped: a warm start from the
    answer itself must converge at once). A stiff layered scene is split into several pieces; the
    answer's nodes are those of every piece, shared ends once."""
    from edema_verify.api import get_backend
    from edema_verify.backends.spectral import pieces
    from edema_verify.scene import Scene
    be = get_backend("spectral")
    sc = Scene(kinematics="finite", edges=(0.2,), Lp=(10.0, 2e3), gamma=1.0, Y=2.0)
    pcs = pieces(sc)
    assert len(pcs) >= 3
    sol = be._solve(sc, 10)
    assert sol.R.size == sol.u.size == sol.p.size == 10 * len(pcs) + 1 and np.all(np.diff(sol.R) > 0)
    np.testing.assert_allclose(sol.p, sol.eval(sol.R)["p"], rtol=0, atol=1e-14)
    assert sol.message == "Newton converged" and sol.iterations >= 2 and 0.0 <= sol.backward_error < 1e-8
    assert sol.resolution == {"points_per_piece": 10, "pieces": len(pcs), "n": 10, "nodes": sol.R.size}
    d = sol.diagnostics
    assert set(d) == {"newton_step", "continuation", "unknowns", "coefficient_tail", "piece_edges"}
    assert d["coefficient_tail"] == sol._system.tail(sol._coef) and d["unknowns"] == 2 * 11 * len(pcs)
    assert d["piece_edges"] == [a for a, _, _ in pcs] + [1.0]
    again = be._solve(sc, 10, guess=sol)
    assert again.iterations <= 1


def test_spectral_next_n_rules():
    """Kills backends.spectral.xǁSpectralBackendǁ_next_n__mutmut_1, _3 (the step N + 4 for an
    answer at rounding level), _5 (the geometric prediction never used), _40 (the floor N + 4 of
    a prediction) and _46 (×2.5 instead of ×1.5 while the decay is not geometric): the rules of
    the docstring, the result even."""
    from edema_verify.backends.spectral import MARGIN, SpectralBackend
    from edema_verify.certify import SAFETY
    nxt = SpectralBackend._next_n
    assert nxt(12, 0.0, 0.0, 1e-8, True) == 16
    assert nxt(12, 0.95, 1e-3, 1e-8, False) == 18 and nxt(13, 0.95, 1e-3, 1e-8, False) == 20
    assert nxt(12, 0.5, 1e-14, 1e-8, False) == 16                    # already predicted below tol: N + 4
    assert nxt(12, 0.85, 1.0, 1e-14, False) == 36                     # capped at 3N
    n = nxt(12, 0.5, 1e-6, 1e-8, False)
    assert n % 2 == 0 and 16 <= n < 36
    pred = lambda m: SAFETY * 0.25 * 1e-6 * 0.5 ** (m - 12) * m * m
    assert pred(n) <= 1e-8 / MARGIN < pred(n - 4)


def test_spectral_tol_below_rounding_fails_at_the_plateau():
    """Kills backends.spectral.xǁSpectralBackendǁ_solve_tol__mutmut_187 (the plateau test never
    true: N grows to the cap) and _196 (its message). tol 1e-16 is below fig 3's rounding: the
    changes stop shrinking and the solve fails loudly, naming the plateau and every (N, change)."""
    from edema_verify.errors import ConvergenceError
    from edema_verify.api import get_backend
    from edema_verify.scene import named_scene
    with pytest.raises(ConvergenceError, match=r"^spectral: tolerance 1e-16 not reached: the solution stopped "
                                               r"improving \(rounding plateau\); \(N, change\): \(\d+, "):
        get_backend("spectral")._solve_tol(named_scene("fig3", kinematics="small"), 1e-16)


@pytest.mark.parametrize("gamma", [3.0, math.inf])
def test_spectral_jacobian_is_the_exact_derivative_of_the_residual(gamma):
    """Kills backends.spectral.xǁSpectralSystemǁjacobian__mutmut_238 (∂(p − p_outer)/∂p = 2 at
    Γ̄ = ∞), _250 and _254 (the Robin row's ĉ′ term with p + p_outer, or p at the wrong node):
    the dense Jacobian against central differences of the residual (h = 1e-6), finite
    strain with boundary data u_outer, p_outer on two pieces."""
    from edema_verify.backends.spectral import SpectralSystem, pieces
    from edema_verify.scene import Forcing, Scene
    sc = Scene(kinematics="finite", edges=(0.3,), Lp=(10.0, 0.5), gamma=gamma, Y=1.3, lam=2.3, mu=0.7,
               forcing=Forcing(u_outer=0.01, p_outer=0.2))
    s = SpectralSystem(sc, pieces(sc), 6)
    x = s.pack(lambda R: (0.04 * R * (1 - R) + 0.01 * R ** 3, 0.8 - 0.5 * R ** 2 + 0.1 * np.sin(3 * R)))
    J = np.asarray(s.jacobian(x))
    ref = np.empty_like(J)
    h = 1e-6
    for j in range(x.size):
        e = np.zeros_like(x)
        e[j] = h
        ref[:, j] = (s.residual(x + e) - s.residual(x - e)) / (2 * h)
    np.testing.assert_allclose(J, ref, rtol=1e-5, atol=1e-6 * np.abs(ref).max())


def test_spectral_admissibility_pieces_and_small_inputs():
    """Kills backends.spectral.xǁSpectralSystemǁadmissible__mutmut_4, _14 (small strain refused;
    et = u·R for u/R), xǁSpectralSystemǁevaluator__mutmut_63 (u returned flat for a 2-D R),
    xǁSpectralBackendǁ_solve__mutmut_8 (N = 2 refused: the docstring's minimum is 2) and
    x_pieces__mutmut_8, _21, _24 (the split rule: a layer with √Lp̄·width = 16 exactly is not
    split; an interior stiff layer is cut at d = 4/k, 16/k, … from both ends while d < 0.75 of its
    half width: k = 125 on [0.2, 0.6] gives cuts 0.032 and 0.128 from each end, k = 80 only
    0.05, as 0.2 is beyond 0.75·0.2)."""
    from edema_verify.api import get_backend
    from edema_verify.backends.spectral import SpectralSystem, pieces
    from edema_verify.scene import Scene
    fin = Scene(kinematics="finite", edges=(0.3,), Lp=(10.0, 0.5))
    s = SpectralSystem(fin, pieces(fin), 6)
    const = s.pack(lambda R: (np.full_like(R, -0.3), np.zeros_like(R)))     # u′ = 0, u/R ≤ −1 near R = 0.3
    assert s.admissible(const) is False
    assert s.admissible(s.pack(lambda R: (0.01 * R, np.zeros_like(R)))) is True
    small = Scene(kinematics="small", edges=(0.3,), Lp=(10.0, 0.5))
    assert SpectralSystem(small, pieces(small), 6).admissible(const) is True
    sol = get_backend("spectral")._solve(small, 2)
    R2 = np.array([[0.1, 0.5], [0.7, 1.0]])
    e = sol.eval(R2)
    assert all(e[k].shape == (2, 2) for k in ("u", "du", "p", "dp"))
    np.testing.assert_array_equal(e["u"].ravel(), sol.eval(R2.ravel())["u"])
    assert pieces(Scene(Lp=(256.0,))) == [(0.0, 1.0, 256.0)]
    cuts = sorted({a for a, _, _ in pieces(Scene(edges=(0.2, 0.6), Lp=(1.0, 15625.0, 1.0)))} | {1.0})
    np.testing.assert_allclose(cuts, [0.0, 0.2, 0.232, 0.328, 0.472, 0.568, 0.6, 1.0], rtol=0, atol=1e-15)
    cuts = sorted({a for a, _, _ in pieces(Scene(edges=(0.2, 0.6), Lp=(1.0, 6400.0, 1.0)))} | {1.0})
    np.testing.assert_allclose(cuts, [0.0, 0.2, 0.25, 0.55, 0.6, 1.0], rtol=0, atol=1e-15)     # k = 80: 0.2 > 0.15


def test_spectral_coefficient_tail_and_scales():
    """Kills backends.spectral.xǁSpectralSystemǁtail__mutmut_11, _22, _34 (the plateau rule's
    envelope: started at 1, over the wrong number of trailing coefficients, or published under
    another key) and xǁSpectralSystemǁ_scales__mutmut_27 (u's scale floored at 1 instead of
    1e-300). The tail is max|c_k| over the last max(3, ⌈N/6⌉) coefficients, relative to
    Σ|c_k| (u's floored at 1e-4 of p's)."""
    s = _system()
    c = _geometric_coefficients(24, 0.5, 0.3)
    c[:, 0] *= 1e-3                                       # a small displacement: scale 2e-3
    est = s.tail([c])
    su, sp_ = 1e-3 * sum(0.5 ** k for k in range(25)), sum(0.3 ** k for k in range(25))
    assert est["u"] == pytest.approx(1e-3 * 0.5 ** 20, rel=1e-14)          # k = ⌈25/6⌉ = 5: c₂₀…c₂₄
    assert est["p"] == pytest.approx(0.3 ** 20, rel=1e-14)
    assert est["u_rel"] == pytest.approx(est["u"] / su, rel=1e-12) and est["p_rel"] == pytest.approx(est["p"] / sp_, rel=1e-12)
    assert set(est) == {"u", "p", "u_rel", "p_rel"}


def test_spectral_tol_estimate_follows_its_formula():
    """Kills backends.spectral.xǁSpectralBackendǁ_solve_tol__mutmut_86, _87 (the growth exponent
    of the displacement quantities, 1.5, and of the rest, 2, swapped for one another): the
    estimate of each quantity is SAFETY·c_k·r_k/(1 − r_k), r_k = (t_N/t_N₀)(N/N₀)^κ_k, from the
    change c_k between the coarse and the accepted answer (docstring), recomputed here from a
    fresh coarse solve."""
    from edema_verify.scene import named_scene
    sol, setups = _spectral_tol(named_scene("fig3"), 1e-8)
    assert len(setups) == 2
    _check_spectral_estimate_formula(sol)


def _check_spectral_estimate_formula(sol):
    """The accepted answer's estimates recomputed from a fresh coarse solve (docstring of _solve_tol);
    returns the largest tail ratio r_k."""
    from edema_verify.api import get_backend
    from edema_verify.backends.spectral import DISPLACEMENT_VALUES
    from edema_verify.certify import SAFETY
    from edema_verify.quantities import probe, relative_differences, steady_quantities
    d = sol.error_estimate["details"]
    coarse = get_backend("spectral")._solve(sol.scene, d["coarse_n"])
    N, Nc = sol.resolution["points_per_piece"], d["coarse_n"]
    tr = sol._decay[1] / coarse._system.decay(coarse._coef)[1]
    assert d["tail_ratio"] == pytest.approx(tr * (N / Nc) ** 2, rel=1e-9)
    P = probe(sol)
    change = relative_differences(steady_quantities(coarse, P), steady_quantities(sol, P))
    noise = 2.0 * np.finfo(float).eps * N * N
    for k, v in change.items():
        r = tr * (N / Nc) ** (1.5 if k in DISPLACEMENT_VALUES else 2.0)
        assert sol.error_estimate[k] == pytest.approx(max(SAFETY * v * r / (1 - r), noise), rel=1e-6), k
    return tr * (N / Nc) ** 2


# ---- spectral, second round (fresh 400-mutant sample of 2026-12-25) --------------------------------
def test_spectral_tol_estimate_follows_its_formula_at_a_large_tail_ratio():
    """Kills backends.spectral.xǁSpectralBackendǁ_solve_tol__mutmut_121 ((1 + r) for (1 − r)): at tol 1e-2
    the accepted pair (N₀ = 12, N = 16) has tail ratio r ≈ 0.05, so the geometric remainder
    SAFETY·c_k·r_k/(1 − r_k) differs from the mutant's by 10 % (at 1e-8, r ≈ 1e-6 hides it)."""
    from edema_verify.scene import named_scene
    sol, _ = _spectral_tol(named_scene("fig3"), 1e-2)
    assert _check_spectral_estimate_formula(sol) > 0.01


def test_spectral_plateau_names_exactly_the_three_solves_that_showed_it():
    """Kills backends.spectral.xǁSpectralBackendǁ_solve_tol__mutmut_184, _185 (the plateau rule from four
    changes on), _191 (the change compared with history[-3]) and _199 (the pairs' separator): at tol 1e-16
    the third change (N = 52) is above a quarter of the second, so the solve stops there and names the
    three (N, change) pairs."""
    from edema_verify.errors import ConvergenceError
    from edema_verify.api import get_backend
    from edema_verify.scene import named_scene
    with pytest.raises(ConvergenceError) as exc:
        get_backend("spectral")._solve_tol(named_scene("fig3", kinematics="small"), 1e-16)
    msg = str(exc.value)
    pairs = msg.split("(N, change): ")[1]
    assert re.fullmatch(r"\(\d+, [0-9.e+-]+\)(, \(\d+, [0-9.e+-]+\)){2}", pairs), pairs


def test_spectral_near_rounding_without_a_rounding_measure(monkeypatch):
    """Kills backends.spectral.xǁSpectralBackendǁ_solve_tol__mutmut_146 (a quantity without a rounding
    measure read as None) and _150 (the final test on None): near the rounding level the estimate is
    floored by ROUNDING_SAFETY × the rounding measure; when that measure is unavailable (the factorisation
    failed: rounding() returns {}) the geometric estimate stands and the answer is still certified."""
    from edema_verify.api import get_backend
    from edema_verify.backends.spectral import SpectralBackend
    from edema_verify.scene import named_scene
    be = get_backend("spectral")
    sc = named_scene("fig3", kinematics="small")
    ref = be._solve_tol(sc, 1e-11)
    assert 1e-11 < 1e3 * np.finfo(float).eps * ref.resolution["points_per_piece"] ** 3   # the rounding branch
    monkeypatch.setattr(SpectralBackend, "rounding", staticmethod(lambda sol, P: {}))
    sol = be._solve_tol(sc, 1e-11)
    assert sol.error_estimate["relative"] <= 1e-11
    assert sol.resolution == ref.resolution
    for k, v in sol.error_estimate.items():
        if isinstance(v, float) and k != "relative":
            assert v <= ref.error_estimate[k], k                   # no rounding floor raised it


def test_spectral_rounding_measure_is_relative_to_each_scale():
    """Kills backends.spectral.xǁSpectralBackendǁrounding__mutmut_52 (the outflow's change multiplied by
    its scale): the rounding measure is the change one more Newton correction makes, relative to each
    quantity's scale, the outflow's included."""
    from dataclasses import replace
    from edema_verify.api import get_backend
    from edema_verify.newton import _factor
    from edema_verify.quantities import probe, steady_quantities
    from edema_verify.scene import named_scene
    be = get_backend("spectral")
    sol = be._solve(named_scene("fig3", gamma=0.3), 24)
    P = probe(sol)
    rnd = be.rounding(sol, P)
    sysm, x = sol._system, sol._x
    dx = -_factor(sysm.jacobian(x), 0).solve(sysm.residual(x))
    other = replace(sol, interpolant=sysm.evaluator(x + dx))
    q = steady_quantities(sol, P)
    assert q.scales["outflow"] < 0.5                              # a scale far enough from 1 to tell
    want = abs(q.scalars["outflow"] - other.outflow()) / q.scales["outflow"]
    assert rnd["outflow"] == pytest.approx(want, rel=1e-6, abs=1e-18)


def test_spectral_admissibility_needs_a_positive_radial_stretch():
    """Kills backends.spectral.xǁSpectralSystemǁadmissible__mutmut_22 (the f′ > 0 test dropped): a state
    whose displacement drops steeply at one node (f′ = 1 + u′ ≤ 0 next to it) while f/R = 1 + u/R stays
    positive is not admissible."""
    from edema_verify.api import get_backend
    from edema_verify.scene import named_scene
    sol = get_backend("spectral")._solve(named_scene("fig3"), 16)
    sysm, x = sol._system, sol._x.copy()
    assert sysm.admissible(x)
    X = x.reshape(sysm.m, 2, sysm.n)
    piece, node = sysm.m - 1, sysm.n // 2
    X[piece, 0, node] -= 0.3                                       # u/R there drops by about 0.5
    y = X.reshape(-1)
    Xy = y.reshape(sysm.m, 2, sysm.n)
    et = Xy[:, 0] * sysm.invR
    if sysm.centre:
        et[0, 0] = 0.0
    assert np.all(et > -1.0)                                       # f/R > 0 everywhere
    assert np.any(np.matmul(sysm.D, Xy[:, 0, :, None]) <= -1.0)    # f' <= 0 next to the node
    assert not sysm.admissible(y)


def test_spectral_rounding_floor_above_tol_is_never_accepted(monkeypatch):
    """Kills backends.spectral.xǁSpectralBackendǁ_solve_tol__mutmut_150 (the final test on None, i.e. 0):
    when the rounding measure floors the estimate above tol the answer is not accepted; with a measure
    of tol itself (floor 4 tol) no N certifies, and the solve fails loudly instead of returning."""
    from edema_verify.api import get_backend
    from edema_verify.backends.spectral import SpectralBackend
    from edema_verify.errors import ConvergenceError
    from edema_verify.scene import named_scene
    tol = 1e-11
    monkeypatch.setattr(SpectralBackend, "rounding", staticmethod(lambda sol, P: _all_keys(tol)))
    with pytest.raises(ConvergenceError, match="not reached"):
        get_backend("spectral")._solve_tol(named_scene("fig3", kinematics="small"), tol)


def _all_keys(v):
    from edema_verify.quantities import AT_KEYS, PERIPHERY
    return {k: v for k in (*AT_KEYS, *PERIPHERY, "outflow")}


def test_spectral_pair_without_geometric_decay_is_refined_not_certified(monkeypatch):
    """Kills backends.spectral.xǁSpectralBackendǁ_solve_tol__mutmut_123 (``or`` for ``and``: a pair with no
    estimate taken as certified): with tails that do not fall from one N to the next (every tail ratio
    above 1/2) no pair gives an estimate, N grows, and the solve fails loudly at the plateau or at N_MAX."""
    from edema_verify.api import get_backend
    from edema_verify.backends.spectral import SpectralSystem
    from edema_verify.errors import ConvergenceError
    from edema_verify.scene import named_scene
    monkeypatch.setattr(SpectralSystem, "decay", lambda self, coef: (0.5, 1e-3, False))
    with pytest.raises(ConvergenceError, match="not reached"):
        get_backend("spectral")._solve_tol(named_scene("fig3", kinematics="small"), 1e-8)


def test_certify_steady_a_predicted_pair_meets_tol_only_when_its_estimate_does(monkeypatch):
    """Kills certify.x_certify_steady__mutmut_216 (the pair accepted on agreement alone) and _217 (``<``
    for ``<=``). p = N⁻², the triple (8, 16, 32) gives est_p = 1.5/1024; at tol = 1.5/8192 the predicted
    pair is (64, 128). With the pair's p difference doubled its estimate is exactly tol (and agrees with
    the prediction within ×4): accepted. Tripled, it still agrees but exceeds tol: not accepted, the
    refinement goes on and the answer it returns meets tol."""
    tol = 1.5 / 8192
    s = _Scripted(monkeypatch, C={"p": 1.0, "u": 2.0 ** -6}, q={"p": 2.0, "u": 2.0},
                  boost={"p": {(64, 128): 2.0}})
    est = s.certify(tol).error_estimate
    assert s.calls == [(8, 0), (8, 1), (8, 2), (64, 0), (64, 1)]
    assert est["p"] == tol and est["relative"] == tol
    assert est["details"]["history"][-1]["agrees_with_prediction"] is True
    s = _Scripted(monkeypatch, C={"p": 1.0, "u": 2.0 ** -6}, q={"p": 2.0, "u": 2.0},
                  boost={"p": {(64, 128): 3.0}})
    est = s.certify(tol).error_estimate
    assert s.calls[:5] == [(8, 0), (8, 1), (8, 2), (64, 0), (64, 1)] and len(s.calls) > 5
    h = est["details"]["history"]
    assert any(r["kind"] == "predicted pair" and r["agrees_with_prediction"] and r["estimate"] > tol for r in h)
    assert est["relative"] <= tol
