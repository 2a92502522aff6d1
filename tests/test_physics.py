import numpy as np
import pytest

from edema_verify import physics

LAM, MU = 0.5, 0.25


@pytest.mark.parametrize("kin", ["finite", "small"])
def test_stresses_vanish_undeformed(kin):
    Srr, Stt = physics.stresses(np.zeros(3), np.zeros(3), LAM, MU, kin)
    assert np.all(Srr == 0) and np.all(Stt == 0)


def test_isotropic_stretch_hand_value():
    s = 1.1   # f = 1.1 R: J = 1.331
    Srr, Stt = physics.stresses(np.array([0.1]), np.array([0.1]), LAM, MU, "finite")
    expect = (0.25 * (1.21 - 1) + 0.5 * 1.331 * 0.331) / 1.1
    assert Srr[0] == pytest.approx(expect, rel=1e-14) and Stt[0] == pytest.approx(expect, rel=1e-14)
    srr, stt = physics.cauchy_stresses(np.array([0.1]), np.array([0.1]), LAM, MU, "finite")
    assert srr[0] == pytest.approx(expect * s / 1.331, rel=1e-14)
    d = physics.derived(np.array([0.5]), np.array([0.05]), np.array([0.1]), np.array([0.3]), LAM, MU, "finite")
    assert d["J"][0] == pytest.approx(1.331) and d["compressive_stress_r"][0] == pytest.approx(0.3 - srr[0])


def test_small_strain_limit_of_cauchy_stresses():
    rng = np.random.default_rng(0)
    er, et = rng.normal(size=5), rng.normal(size=5)
    for eps in (1e-4, 1e-6):
        fin = physics.cauchy_stresses(eps * er, eps * et, LAM, MU, "finite")
        lin = physics.cauchy_stresses(eps * er, eps * et, LAM, MU, "small")
        for a, b in zip(fin, lin):
            assert np.max(np.abs(a - b)) / np.max(np.abs(b)) < 10 * eps


@pytest.mark.parametrize("kin", ["finite", "small"])
def test_derivatives_against_complex_step(kin):
    rng = np.random.default_rng(1)
    er, et = 0.3 * rng.uniform(-1, 1, 7), 0.3 * rng.uniform(-1, 1, 7)
    h = 1e-30
    dSrr_der, dSrr_det, dStt_der, dStt_det = physics.stress_derivatives(er, et, LAM, MU, kin)
    cs_r = [x.imag / h for x in physics.stresses(er + 1j * h, et, LAM, MU, kin)]
    cs_t = [x.imag / h for x in physics.stresses(er, et + 1j * h, LAM, MU, kin)]
    np.testing.assert_allclose(dSrr_der, cs_r[0], rtol=1e-13)
    np.testing.assert_allclose(dStt_der, cs_r[1], rtol=1e-13)
    np.testing.assert_allclose(dSrr_det, cs_t[0], rtol=1e-13)
    np.testing.assert_allclose(dStt_det, cs_t[1], rtol=1e-13)
    (dm_r, dm_t), (dJ_r, dJ_t), (dc_r, dc_t) = physics.fluid_derivatives(er, et, kin)
    fr = [x.imag / h for x in physics.fluid_coefficients(er + 1j * h, et, kin)]
    ft = [x.imag / h for x in physics.fluid_coefficients(er, et + 1j * h, kin)]
    for got, want in zip((dm_r, dJ_r, dc_r, dm_t, dJ_t, dc_t), fr + ft):
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-300)


def test_regular_limit_at_origin():
    er, et = physics.strains(np.array([0.0, 0.5]), np.array([0.0, 0.1]), np.array([0.3, 0.2]))
    assert et[0] == 0.3 and et[1] == pytest.approx(0.2)


def test_periphery_maxima_polishes_interior_maximum():
    def fields(R):
        R = np.asarray(R)
        bump = 1.0 - (R - 0.61234) ** 2
        return {"compressive_stress_r": bump, "compressive_stress_t": R, "stretch_r": -R, "stretch_t": bump}
    m = physics.periphery_maxima(fields, 0.2, 1.0, samples=11)
    assert m["max_compressive_stress_r"] == pytest.approx(1.0, abs=1e-12)
    assert m["max_compressive_stress_t"] == 1.0 and m["max_stretch_r"] == pytest.approx(-0.2)


@pytest.mark.parametrize("kin", ["finite", "small"])
def test_radial_strain_inverse(kin):
    rng = np.random.default_rng(2)
    er, et = 0.6 * rng.uniform(-1, 1, 50), 0.6 * rng.uniform(-1, 1, 50)
    er = np.concatenate([er, [1e-12, -3e-11, 2.0]]); et = np.concatenate([et, [2e-12, 1e-11, 1.5]])
    Srr, _ = physics.stresses(er, et, LAM, MU, kin)
    back = physics.radial_strain_from_stress(et, Srr, LAM, MU, kin)
    np.testing.assert_allclose(back, er, rtol=1e-11, atol=1e-22)
