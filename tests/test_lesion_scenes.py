"""Lesion scenes from TOML scene files (dimensionless and SI), and ``solve`` on them: points
(ρ, z) separated by ';', the JSON record, SI units, and every refusal naming what is wrong."""
import json
import math
import os

import numpy as np
import pytest

from edema_verify.cli import main
from edema_verify.errors import ValidationError
from edema_verify.lesions import LesionScene
from edema_verify.scenefile import TABLE2, load_scene_file

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")

OFF = """kinematics = "small"
[dimensionless]
Lp = 0.1
gamma = "inf"
[[lesion]]
d = 0.3
radius = 0.2
Lp = 10
"""


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def test_dimensionless_lesion_file_is_the_off_centre_scene(tmp_path):
    spec = load_scene_file(write(tmp_path, OFF))
    ref = LesionScene.off_centre(a=0.2, d=0.3, Lp_lesion=10.0, Lp_tissue=0.1, kinematics="small", gamma=math.inf)
    s = spec.scene
    assert spec.scales is None and s.geometry == "axisymmetric"
    assert (s.kinematics, s.Lp_tissue, s.gamma, s.Y, s.lam, s.mu) == \
        (ref.kinematics, ref.Lp_tissue, ref.gamma, ref.Y, ref.lam, ref.mu)
    L, R = s.lesions[0], ref.lesions[0]
    assert (L.centre, L.radius, L.Lp) == (R.centre, R.radius, R.Lp)


def test_centre_form_and_several_lesions_give_a_3d_scene(tmp_path):
    text = OFF.replace("d = 0.3", "centre = [0.3, 0.0, 0.1]") + "[[lesion]]\ncentre = [-0.4, 0, 0]\nradii = [0.1, 0.2, 0.15]\nLp = 100\n"
    s = load_scene_file(write(tmp_path, text)).scene
    assert s.geometry == "3d" and len(s.lesions) == 2 and s.lesions[1].radii == (0.1, 0.2, 0.15)


def test_si_lesion_file_scales_lengths_by_H_and_permeabilities_by_H2_over_K(tmp_path):
    text = 'preset = "table2"\nkinematics = "small"\n[[lesion]]\nd = 0.004\nradius = 0.002\nLp = 1e-7\n'
    spec = load_scene_file(write(tmp_path, text))
    H, K = TABLE2["H"], TABLE2["K"]
    L = spec.scene.lesions[0]
    assert spec.scales.length == H
    assert L.centre[2] == pytest.approx(0.004 / H) and L.radius == pytest.approx(0.002 / H)
    assert L.Lp == pytest.approx(1e-7 * H * H / K) and spec.scene.Lp_tissue == pytest.approx(1e-9 * H * H / K)
    own = ('kinematics = "small"\n[si]\nH = 0.01\nK = 1e-12\nmu_s = 216\nlam_s = 505\nY = 1000\nLp = 1e-9\n'
           'Gamma = "inf"\n[[lesion]]\nd = 0.004\nradius = 0.002\nLp = 1e-7\n')
    s2 = load_scene_file(write(tmp_path, own, "own.toml")).scene
    assert math.isinf(s2.gamma) and s2.lesions[0].Lp == pytest.approx(L.Lp)


@pytest.mark.parametrize("change, words", [
    (("d = 0.3", "d = 0.9"), "strictly inside the unit ball"),
    (("radius = 0.2", "radius = -0.2"), "lesion radius a must be finite and > 0"),
    (("Lp = 10", "Lp = -1"), "lesion Lp"),
    (("Lp = 10", "Lp = nan"), "Lp must be a finite number"),
    (("d = 0.3", "d = 0.3\ncentre = [0, 0, 0.3]"), "give centre = [x, y, z] or d"),
    (("radius = 0.2", "radius = 0.2\ncolour = 1"), "unknown key 'colour'"),
    (("Lp = 10", ""), "needs Lp"),
    (("gamma = \"inf\"", "gamma = -1"), "gamma must be"),
    (("gamma = \"inf\"", "R_damage = 0.2"), "does not apply to a lesion scene"),
    (('kinematics = "small"', 'regime = "dynamic"'), "lesion scenes are steady"),
    (("d = 0.3", "centre = [0, 0]"), "centre must be a list of 3 numbers"),
])
def test_bad_lesion_files_are_refused_naming_the_key(tmp_path, change, words):
    with pytest.raises(ValidationError) as err:
        load_scene_file(write(tmp_path, OFF.replace(*change)))
    assert words in str(err.value) and "s.toml" in str(err.value)


def test_set_applies_to_lesion_scenes_and_refuses_radial_keys(tmp_path):
    p = write(tmp_path, OFF)
    s = load_scene_file(p, {"gamma": "2.5", "Lp": "0.2", "kinematics": "finite"}).scene
    assert (s.gamma, s.Lp_tissue, s.kinematics) == (2.5, 0.2, "finite")
    with pytest.raises(ValidationError, match="R_damage does not apply to a lesion scene"):
        load_scene_file(p, {"R_damage": "0.3"})


def test_solve_at_meridian_points_json(tmp_path, capsys):
    from edema_verify.exact_offcentre import ExactOffCentre
    p = write(tmp_path, OFF)
    rc, out, err = run(capsys, "solve", "--scene-file", p, "--backend", "axisym", "--n", "8",
                       "--at", "0,0.3; 0.5,0 ;0,-0.9", "--json")
    assert rc == 0, err
    d = json.loads(out)
    a = d["at"]
    assert a["rho"] == [0.0, 0.5, 0.0] and a["z"] == [0.3, 0.0, -0.9]
    assert {"p", "u", "J", "u_rho", "u_z", "strain_r", "principal_stretch"} <= set(a)
    assert d["params"]["geometry"] == "axisymmetric" and d["converged"] is True
    assert set(d["periphery"]) == set(d["periphery_at"]) and len(d["periphery"]) == 6
    ex = ExactOffCentre.from_scene(load_scene_file(p).scene).eval(np.array(a["rho"]), np.array(a["z"]))
    assert np.max(np.abs(np.array(a["p"]) - ex["p"])) < 1e-3
    assert np.max(np.abs(np.array(a["u_z"]) - ex["u_z"])) < 1e-3
    assert a["u_rho"][0] == 0.0                       # the axis condition, imposed
    assert d["outflow"] == pytest.approx(ex_outflow(p), rel=1e-3)


def ex_outflow(p):
    from edema_verify.exact_offcentre import ExactOffCentre
    return ExactOffCentre.from_scene(load_scene_file(p).scene).outflow()


def test_solve_lesion_si_units(tmp_path, capsys):
    text = 'preset = "table2"\nkinematics = "small"\n[[lesion]]\nd = 0.004\nradius = 0.002\nLp = 1e-7\n'
    p = write(tmp_path, text)
    rc, out, err = run(capsys, "solve", "--scene-file", p, "--backend", "axisym", "--n", "4", "--units", "si",
                       "--at", "0,0.004;0.005,0", "--json")
    assert rc == 0, err
    d = json.loads(out)
    assert d["at"]["rho"] == pytest.approx([0.0, 0.005]) and d["at"]["z"] == pytest.approx([0.004, 0.0])
    assert d["units"]["rho"] == "m" and d["units"]["p"] == "Pa" and d["units"]["u_z"] == "m"
    assert d["units"]["max_stretch"] == "1" and d["units"]["max_compressive_stress"] == "Pa"
    assert max(abs(c) for c in d["periphery_at"]["max_stretch"]) <= 0.01 + 1e-12     # in m, inside H
    assert 0 < d["at"]["p"][0] < 1000.0                                               # Pa, below Y


@pytest.mark.parametrize("at, words", [("0.1,0.2,0.3", "points rho,z"), ("-0.1,0.2", "ρ must be >= 0"),
                                       ("0.9,0.9", "unit ball"), ("0.1,nan", "finite numbers"), (";", "points rho,z"),
                                       ("a,b", "points rho,z")])
def test_bad_points_are_refused(tmp_path, capsys, at, words):
    rc, out, err = run(capsys, "solve", "--scene-file", write(tmp_path, OFF), "--backend", "axisym", "--n", "4",
                       f"--at={at}")
    assert rc == 2 and words in err and "Traceback" not in err


def test_radial_backends_refuse_lesion_scenes_and_axisym_refuses_radial(tmp_path, capsys):
    rc, _, err = run(capsys, "solve", "--scene-file", write(tmp_path, OFF), "--backend", "fd")
    assert rc == 2 and "axisymmetric" in err and "cannot serve" in err
    rc, _, err = run(capsys, "solve", "--scene", "fig3", "--backend", "axisym")
    assert rc == 2 and "cannot serve" in err


def test_radial_verbs_leave_axisym_out():
    from edema_verify.api import backend_names
    assert "axisym" in backend_names() and "axisym" in backend_names("axisymmetric")
    assert "axisym" not in backend_names("radial") and "fd" in backend_names("radial")


@pytest.mark.slow       # the paper report builds the same section (tests/test_report.py)
def test_report_on_a_lesion_scene_builds_the_lesion_section_only(tmp_path):
    from edema_verify.report import build_report
    spec = load_scene_file(write(tmp_path, OFF.replace('gamma = "inf"', "gamma = 1")))
    out = tmp_path / "rep"
    summary = build_report(out=str(out), quick=True, spec=spec)
    assert summary["sections"] == ["lesion", "environment"]
    md = (out / "report.md").read_text()
    assert "radial scenes only (the scene is axisymmetric)" in md and "every estimate holds" in md
    for f in ("lesion_meridian.png", "lesion_offsets.png", "lesion_offsets_meridian.png", "lesion_exact.csv"):
        assert (out / f).stat().st_size > 1000, f
    import csv
    rows = list(csv.DictReader(open(out / "lesion_exact.csv")))
    assert rows and all(float(r["true_error"]) <= float(r["estimate"]) for r in rows)


MESH_SCENE = """kinematics = "small"
mesh = "ball.msh"
[dimensionless]
gamma = 1
[regions]
tissue = 0.1
lesion = 10
"""


def test_a_users_mesh_scene_solves_writes_paraview_files_and_is_checked(tmp_path, capsys):
    from edema_verify.lesions import Lesion
    from edema_verify.meshing3d import write_ball_msh
    write_ball_msh(str(tmp_path / "ball.msh"), (Lesion(centre=(0.2, 0.0, 0.3), radius=0.25, Lp=10.0, name="lesion"),),
                   n=2)
    p = write(tmp_path, MESH_SCENE)
    spec = load_scene_file(p)
    assert spec.scene.mesh == str(tmp_path / "ball.msh") and spec.scene.regions == (("tissue", 0.1), ("lesion", 10.0))
    assert spec.scene.geometry == "3d"
    out = tmp_path / "vtu"
    rc, o, err = run(capsys, "solve", "--scene-file", p, "--backend", "fem3d-p1", "--n", "2", "--vtu", out, "--xdmf",
                     "--json")
    assert rc == 0, err
    d = json.loads(o)
    assert [os.path.basename(f) for f in d["files"]] == ["s.vtu", "s.xdmf", "s.h5", "s_slice0.png"]
    assert sorted(os.listdir(out)) == ["s.h5", "s.vtu", "s.xdmf", "s_slice0.png"]         # no temporary left
    import meshio
    m = meshio.read(out / "s.vtu")
    assert {"p", "u"} <= set(m.point_data) and m.points.shape[1] == 3
    x = meshio.read(out / "s.xdmf")                      # the XML names the .h5 beside it, as ParaView reads it
    assert set(x.point_data) == set(m.point_data)
    for k in m.point_data:
        np.testing.assert_array_equal(x.point_data[k], m.point_data[k])
    rc, _, err = run(capsys, "solve", "--scene-file", p, "--backend", "fem3d-p1", "--n", "2", "--xdmf")
    assert rc == 2 and "--xdmf writes beside --vtu DIR" in err
    assert len(d["at"]["x"]) == 21 and all(0 < v < 1.0 for v in d["at"]["p"])       # p ≤ Ȳ at every point
    rc, _, err = run(capsys, "solve", "--scene-file", p, "--backend", "fem3d-p1", "--n", "2", "--mesh", tmp_path / "no.msh")
    assert rc == 2 and "no such file" in err
    rc, _, err = run(capsys, "solve", "--scene-file", write(tmp_path, OFF, "off.toml"), "--backend", "fem3d-p1",
                     "--mesh", tmp_path / "ball.msh")
    assert rc == 2 and "[regions]" in err
    rc, _, err = run(capsys, "solve", "--scene-file", write(tmp_path, MESH_SCENE.replace("lesion = 10", ""), "r.toml"),
                     "--backend", "fem3d-p1", "--n", "2")
    assert rc == 2 and "region 'lesion' of the mesh has no Lp" in err
    rc, _, err = run(capsys, "solve", "--scene", "fig3", "--backend", "fd", "--vtu", tmp_path / "v2")
    assert rc == 2 and "--vtu needs a 3-D answer" in err and not (tmp_path / "v2").exists()
    with pytest.raises(ValidationError, match="takes \\[dimensionless\\]"):
        load_scene_file(write(tmp_path, MESH_SCENE + "[[lesion]]\nd = 0\nradius = 0.1\nLp = 1\n", "bad.toml"))
