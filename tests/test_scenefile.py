"""Scene files (TOML), presets, --set on top, SI output, and errors that name file, key and unit."""
import json
import math

import numpy as np
import pytest

from edema_verify.cli import main
from edema_verify.errors import ValidationError
from edema_verify.scenefile import TABLE2, load_scene_file, resolve_scene

EXAMPLE = """preset = "table2"          # optional starting point
kinematics = "finite"      # finite | small
regime = "steady"          # steady | dynamic
[si]
H = 0.01                   # m
K = 1e-12                  # m^2 Pa^-1 s^-1
mu_s = 216.0               # Pa
lam_s = 505.0              # Pa
Y = 1000.0                 # Pa
Lp = [1e-7, 1e-9]          # Pa^-1 s^-1, innermost layer first
R_damage = [0.002]         # m, one per interface
Gamma = 1e-10              # m Pa^-1 s^-1 ("inf" allowed)
t_end = 3600.0             # s, dynamic only
"""


def run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_example_file_scales_by_hand(tmp_path):
    f = tmp_path / "tissue.toml"
    f.write_text(EXAMPLE)
    spec = load_scene_file(f)
    sc, s = spec.scene, spec.scales
    P = 505.0 + 2 * 216.0                                  # λ_s + 2μ_s = 937 Pa
    assert s.pressure == pytest.approx(P) and s.length == 0.01
    assert s.time == pytest.approx(0.01 ** 2 / (1e-12 * P))      # H²/(K P) = 1.0672e5 s
    assert sc.Lp == pytest.approx((1e-7 * 1e-4 / 1e-12, 1e-9 * 1e-4 / 1e-12))   # (10, 0.1)
    assert sc.edges == pytest.approx((0.2,)) and sc.gamma == pytest.approx(1e-10 * 0.01 / 1e-12)   # Γ̄ = 1
    assert sc.Y == pytest.approx(1000.0 / P) and sc.mu == pytest.approx(216.0 / P)


def test_example_solved_in_si(tmp_path, capsys):
    f = tmp_path / "tissue.toml"
    f.write_text(EXAMPLE)
    rc, out, _ = run(capsys, "solve", "--scene-file", str(f), "--backend", "spectral", "--tol", "1e-8", "--units", "si",
                     "--at", "0,0.002,0.01", "--json")
    assert rc == 0
    d = json.loads(out)
    assert d["scales"]["pressure"] == pytest.approx(937.0) and d["scales"]["length"] == 0.01
    assert d["at"]["R"] == pytest.approx([0.0, 0.002, 0.01])        # metres in, metres out
    # hand check: p in Pa is (λ_s + 2μ_s) times the dimensionless p of the same scene
    rc, out2, _ = run(capsys, "solve", "--scene-file", str(f), "--backend", "spectral", "--tol", "1e-8",
                      "--at", "0,0.2,1", "--json")
    dl = json.loads(out2)
    np.testing.assert_allclose(d["at"]["p"], 937.0 * np.array(dl["at"]["p"]), rtol=1e-12)
    np.testing.assert_allclose(d["at"]["u"], 0.01 * np.array(dl["at"]["u"]), rtol=1e-12)
    assert d["at"]["J"] == pytest.approx(dl["at"]["J"])                 # unitless stays
    assert d["at"]["p"][-1] < d["at"]["p"][0] <= 1000.0                  # p ≤ Y = 1000 Pa
    assert d["periphery"]["max_compressive_stress_r"] == pytest.approx(937.0 * dl["periphery"]["max_compressive_stress_r"])


def test_dynamic_si_times_in_seconds(tmp_path, capsys):
    f = tmp_path / "dyn.toml"
    f.write_text(EXAMPLE.replace('regime = "steady"', 'regime = "dynamic"').replace('kinematics = "finite"', 'kinematics = "small"'))
    rc, out, err = run(capsys, "solve", "--scene-file", str(f), "--backend", "fd", "--n", "100", "--units", "si",
                       "--times", "60,600,3600", "--at", "0,0.005", "--json")
    assert rc == 0, err
    d = json.loads(out)
    assert d["t"] == pytest.approx([60.0, 600.0, 3600.0]) and d["scales"]["time"] == pytest.approx(1e-4 / (1e-12 * 937))
    assert d["t_ss"] is None or d["t_ss"] > 0


@pytest.mark.parametrize("text, words", [
    ("[si]\nH = -1\n", ["bad.toml", "H", "m"]),
    ("[si]\nH = 0.01\nK = 'x'\n", ["bad.toml", "K", "m^2 Pa^-1 s^-1"]),
    ("[si]\nH = 0.01\nK = 1e-12\nmu_s = 216\nlam_s = 505\nY = 1000\nLp = [1e-7, 1e-9]\nGamma = 1\nR_damage = [0.02]\n",
     ["R_damage", "(0, H"]),
    ("[si]\nH = 0.01\n[dimensionless]\nY = 1\n", ["not both"]),
    ("[si]\nbogus = 1\n", ["bogus", "allowed"]),
    ("preset = 'fig9'\n", ["preset", "fig3"]),
    ("[dimensionless]\nLp_damaged = nan\n", ["Lp_damaged", ">= 0"]),
    ("[dimensionless]\nLp = [1.0, 2.0, 3.0]\n", ["one value per layer"]),
    ("this is not toml = = 3", ["not valid TOML"]),
])
def test_file_errors_name_file_key_and_unit(tmp_path, text, words):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ValidationError) as e:
        load_scene_file(f)
    for w in words:
        assert w in str(e.value), (w, str(e.value))


def test_set_errors_name_the_key_as_typed(capsys):
    rc, _, err = run(capsys, "solve", "--scene", "fig3", "--backend", "fd", "--set", "Lp_damaged=nan")
    assert rc == 2 and "Lp_damaged" in err and "Lp must" not in err
    rc, _, err = run(capsys, "solve", "--scene", "fig3", "--backend", "fd", "--set", "R_damage=1.2")
    assert rc == 2 and "R_damage" in err and "(0, 1)" in err


def test_presets_and_set_on_top(tmp_path):
    assert resolve_scene("table2").scene.Lp == pytest.approx((10.0, 0.1))
    spec = resolve_scene("table2", settings={"gamma": "inf"})
    assert math.isinf(spec.scene.gamma) and spec.scales is not None
    f = tmp_path / "x.toml"
    f.write_text('preset = "fig5"\n[dimensionless]\nLp = 4.0\n')
    assert load_scene_file(f, {"t_end": "2"}).scene.t_end == 2.0
    three = tmp_path / "three.toml"
    three.write_text("[dimensionless]\nLp = [30.0, 3.0, 0.1]\nR_damage = [0.1, 0.4]\n")
    assert load_scene_file(three).scene.n_layers == 3
    assert TABLE2["Gamma"] == pytest.approx(TABLE2["K"] / TABLE2["H"])


def test_units_si_needs_a_dimensional_scene(capsys):
    rc, _, err = run(capsys, "solve", "--scene", "fig3", "--backend", "fd", "--units", "si")
    assert rc == 2 and "SI" in err
