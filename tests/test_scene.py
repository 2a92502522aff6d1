import math

import numpy as np
import pytest

from edema_verify.scene import (Forcing, Scene, ValidationError, apply_settings, from_dimensional,
                                named_scene, SCENES)


@pytest.mark.parametrize("kw, word", [
    (dict(gamma=-1.0), "gamma"),
    (dict(gamma=float("nan")), "gamma"),
    (dict(mu=0.0), "mu"),
    (dict(mu=-1.0), "mu"),
    (dict(mu=float("inf")), "mu"),
    (dict(lam=-1.0, mu=0.25), "bulk modulus"),
    (dict(Lp=(-1.0,)), "Lp"),
    (dict(Lp=(float("nan"),)), "Lp"),
    (dict(Lp=(float("inf"),)), "Lp"),
    (dict(edges=(0.0,), Lp=(1.0, 1.0)), "R_damage"),
    (dict(edges=(1.0,), Lp=(1.0, 1.0)), "R_damage"),
    (dict(edges=(0.6, 0.3), Lp=(1.0, 1.0, 1.0)), "increasing"),
    (dict(edges=(0.2,), Lp=(1.0,)), "one value per layer"),
    (dict(Y=float("inf")), "Y"),
    (dict(Y="abc"), "Y"),
    (dict(kinematics="large"), "kinematics"),
    (dict(regime="quasi"), "regime"),
    (dict(Lp=(0.0,), gamma=0.0), "undetermined"),
    (dict(regime="dynamic", t_end=-1.0), "t_end"),
])
def test_bad_input_names_parameter(kw, word):
    with pytest.raises(ValidationError, match=word):
        Scene(**kw)


def test_named_scenes_match_the_paper():
    s = named_scene("fig3")
    assert (s.kinematics, s.regime, s.edges, s.Lp, s.Y, s.gamma, s.lam, s.mu) == \
        ("finite", "steady", (0.2,), (10.0, 0.1), 1.0, 1.0, 0.5, 0.25)
    d = named_scene("fig5")
    assert (d.kinematics, d.regime, d.Lp, d.gamma) == ("small", "dynamic", (1.0,), math.inf)
    assert s.M == pytest.approx(1.0)


def test_settings_keys():
    s = named_scene("fig3", Lp_damaged="1e4", gamma="inf", kinematics="small", R_damage="0.3")
    assert s.Lp == (1e4, 0.1) and math.isinf(s.gamma) and s.kinematics == "small" and s.edges == (0.3,)
    d = named_scene("fig5", Lp="100", t_end="2")
    assert d.Lp == (100.0,) and d.t_end == 2.0
    with pytest.raises(ValidationError, match="unknown --set key"):
        apply_settings(SCENES["fig3"], {"nope": 1})
    with pytest.raises(ValidationError, match="gamma"):
        named_scene("fig3", gamma="x")
    with pytest.raises(ValidationError, match="scene"):
        named_scene("fig9")


def test_scene_is_frozen_and_params_jsonable():
    s = named_scene("fig3", gamma="inf")
    with pytest.raises(Exception):
        s.Y = 2.0
    assert s.params()["gamma"] == "inf"
    assert s.lp_at([0.1, 0.2, 0.5], side="left").tolist() == [10.0, 10.0, 0.1]
    assert s.lp_at([0.2], side="right").tolist() == [0.1]


def test_loaded_scales_every_load():
    fo = Forcing(mass=lambda R, Lp, t: 1.0 + R, momentum=lambda R, t: 2.0 * R, u_outer=0.1, p_outer=0.2)
    s = Scene(forcing=fo, Y=2.0).loaded(0.5)
    assert s.Y == 1.0 and s.terms.u_outer == 0.05 and s.terms.p_outer == 0.1
    assert np.allclose(s.terms.q(np.array([1.0]), 1.0), 1.0) and np.allclose(s.terms.b(np.array([1.0])), 1.0)


def test_from_dimensional_table2():
    s, sc = from_dimensional(H=0.01, K=1e-12, mu_s=216.0, lam_s=505.0, Y=1000.0,
                             Lp=(1e-7, 1e-9), Gamma=1e-10, R_damage=(0.002,))
    P = 505.0 + 2 * 216.0
    assert sc.pressure == P and sc.time == pytest.approx(0.01 ** 2 / (1e-12 * P))
    assert s.lam + 2 * s.mu == pytest.approx(1.0)
    assert s.Lp == pytest.approx((10.0, 0.1)) and s.edges == pytest.approx((0.2,))
    assert s.Y == pytest.approx(1000.0 / P) and s.gamma == pytest.approx(1.0)
    # same dimensionless groups from a different dimensional set
    s2, _ = from_dimensional(H=0.02, K=4e-12, mu_s=432.0, lam_s=1010.0, Y=2000.0,
                             Lp=(1e-7, 1e-9), Gamma=2e-10, R_damage=(0.004,))
    for k in ("Lp", "edges"):
        assert getattr(s2, k) == pytest.approx(getattr(s, k))
    for k in ("Y", "gamma", "lam", "mu"):
        assert getattr(s2, k) == pytest.approx(getattr(s, k))
    with pytest.raises(ValidationError, match="K"):
        from_dimensional(H=0.01, K=0.0, mu_s=216.0, lam_s=505.0, Y=1000.0, Lp=1e-8, Gamma=1.0)
