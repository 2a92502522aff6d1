"""``map --offset``: one lesion moved along z on the map's engines (resume, CSV, netCDF, figure)."""
import csv
import json
import math

import pytest

from edema_verify.cli import main

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")

ARGS = ["map", "--offset", "0,0.3,0.6", "--gamma", "1", "--Lp-damaged", "10", "--R-damage", "0.2",
        "--set", "kinematics=small", "--workers", "1", "--json"]


def run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def test_offset_map_rows_resume_and_files(tmp_path, capsys):
    out = tmp_path / "om"
    rc, o, err = run(capsys, *ARGS, "--out", out)
    assert rc == 0, err
    s = json.loads(o)
    assert s["points"] == 3 and s["outcomes"]["ok"] == 3 and s["computed_points"] == 3
    rows = list(csv.DictReader(open(out / "map.csv")))
    assert [float(r["d"]) for r in rows] == [0.0, 0.3, 0.6]
    assert rows[0]["dominant"] == "reference" and rows[0]["backend"].startswith("spectral")
    assert all(r["backend"] == "axisym" for r in rows[1:])
    for r in rows:
        for m in ("max_compressive_stress", "max_stretch"):
            v, e = float(r[m]), float(r[m + "_err"])
            assert v > 0 and 0 < e <= 1e-2 * abs(v)
            assert float(r[m + "_rho"]) ** 2 + float(r[m + "_z"]) ** 2 <= 1 + 1e-12
    # the maximum compressive stress grows as the lesion nears the boundary, its largest share at d = 0.6
    S = [float(r["max_compressive_stress"]) for r in rows]
    assert S[0] < S[1] < S[2]
    assert float(rows[2]["compression_vs_centred"]) == pytest.approx(S[2] / S[0])
    assert rows[2]["dominant"] in ("compression", "stretch")
    assert (out / "offsets.png").stat().st_size > 1000
    import xarray as xr
    ds = xr.open_dataset(out / "map.nc", engine="scipy")
    assert dict(ds.sizes) == {"gamma": 1, "Lp_lesion": 1, "d": 3}
    assert float(ds["max_stretch"].values[0, 0, 2]) == pytest.approx(float(rows[2]["max_stretch"]))
    rc, o, _ = run(capsys, *ARGS, "--out", out)
    s2 = json.loads(o)
    assert rc == 0 and s2["computed_points"] == 0 and s2["resumed_chunks"] == s["chunks"]
    assert list(csv.DictReader(open(out / "map.csv"))) == rows
    rc, _, err = run(capsys, *[a if a != "0,0.3,0.6" else "0,0.3" for a in ARGS], "--out", out)
    assert rc == 2 and "other arguments" in err


@pytest.mark.parametrize("extra, words", [
    (["--offset", "0:0.8:3"], "d + a < 1"),
    (["--offset", "0.1", "--thresholds", "stress=0.1"], "--thresholds applies to the radial map"),
    (["--offset", "0.1", "--R-damage", "0.1,0.2"], "give one value"),
    (["--offset", "0.1", "--R-damage", "1.5"], "(0, 1)"),
])
def test_offset_map_refuses_bad_arguments(tmp_path, capsys, extra, words):
    base = ["map", "--gamma", "1", "--Lp-damaged", "10", "--out", tmp_path / "x"]
    if "--R-damage" not in extra:
        base += ["--R-damage", "0.2"]
    rc, _, err = run(capsys, *base, *extra)
    assert rc == 2 and words in err and "Traceback" not in err
    assert not (tmp_path / "x" / "map.csv").exists()


def test_radial_map_still_needs_R_damage(tmp_path, capsys):
    rc, _, err = run(capsys, "map", "--gamma", "1", "--Lp-damaged", "10", "--out", tmp_path / "x")
    assert rc == 2 and "--R-damage" in err


def test_offset_map_in_3d_at_a_fixed_resolution(tmp_path, capsys):
    """``map --offset ... --backend fem3d-p1 --n 2``: the sweep on the map's engines with the 3-D backend
    (whose --tol does not reach these tolerances) at a fixed resolution: every point, d = 0 included, is
    its verified solve, the error columns are empty (not certified), the method names the resolution."""
    pytest.importorskip("gmsh")
    out = tmp_path / "om3"
    args = ["map", "--offset", "0,0.3", "--gamma", "1", "--Lp-damaged", "10", "--R-damage", "0.2",
            "--set", "kinematics=small", "--workers", "1", "--json", "--backend", "fem3d-p1", "--n", "2"]
    rc, o, err = run(capsys, *args, "--out", out)
    assert rc == 0, err
    s = json.loads(o)
    assert s["points"] == 2 and s["outcomes"]["ok"] == 2
    rows = list(csv.DictReader(open(out / "map.csv")))
    assert all(r["backend"] == "fem3d-p1 n=2 level 0 (not certified)" for r in rows)
    for r in rows:
        for m in ("max_compressive_stress", "max_stretch"):
            assert float(r[m]) > 0 and r[m + "_err"] == ""
    assert rows[0]["dominant"] == "reference" and rows[1]["dominant"] in ("compression", "stretch")
    import xarray as xr
    ds = xr.open_dataset(out / "map.nc", engine="scipy")
    assert ds.attrs["n"] == 2 and "not certified" in ds.attrs["note"]
    assert math.isnan(float(ds["max_stretch_err"].values[0, 0, 1]))
    rc, _, err = run(capsys, *args[:-2], "--n", "2", "--tol", "1e-2", "--out", tmp_path / "x")
    assert rc == 2 and "not both" in err
    rc, _, err = run(capsys, "map", "--gamma", "1", "--Lp-damaged", "10", "--R-damage", "0.2", "--n", "2",
                     "--out", tmp_path / "y")
    assert rc == 2 and "--n applies to the offset map" in err
