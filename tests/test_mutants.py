"""Tests written to kill surviving mutants of the mutation run (issue #25, item 3; ``tools/mutation.py``).

Each test checks numbers that follow from the model, written down independently of the code under
test (linear elasticity, the Cauchy stress of the compressible neo-Hookean solid, hand-integrable
integrals, exact power laws), and its docstring names the mutants it kills (mutmut 3.10 names, as
``module.x_function__mutmut_N``) and why the bug would matter. The material constants avoid
λ + 2μ = 1 and other coincidences under which a wrong operator gives the right number.
"""
import math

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
