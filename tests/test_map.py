"""The damage map: the CSV contract, resumability (a SIGKILLed map continues and loses nothing),
refusal of other arguments in the same folder, no-steady-state points, and the dask engine."""
import csv
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from edema_verify.cli import main

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")
CONTRACT = ["gamma", "Lp_damaged", "R_damage", "max_compressive_stress_r", "max_compressive_stress_t", "max_stretch_r",
            "max_stretch_t", "p0", "J0", "outflow", "outcome"]
GRID = ["--gamma", "1e-2:1e2:5,inf", "--Lp-damaged", "1e-1:1e2:4", "--R-damage", "0.2,0.5"]


def rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_map_csv_contract_figures_netcdf_and_resume(tmp_path, capsys):
    out = tmp_path / "m"
    assert main(["map", *GRID, "--out", str(out), "--workers", "2", "--thresholds", "stress=0.3,stretch=1.02"]) == 0
    capsys.readouterr()
    r = rows(out / "map.csv")
    assert len(r) == 6 * 4 * 2 and all(x["outcome"] == "ok" for x in r)
    header = list(r[0])
    for c in CONTRACT:                                   # every contract column, each numeric one with its _err
        assert c in header
        if c != "outcome":
            assert header[header.index(c) + 1] == f"{c}_err"
    x = r[0]
    assert float(x["max_stretch_r_err"]) < 1e-6 and float(x["max_stretch_r"]) >= 1.0
    assert {x["gamma"] for x in r} >= {"inf"}
    for f in ("map_Rd_0.2.png", "map_Rd_0.5.png", "map.nc", "map.json", "summary.json"):
        assert (out / f).exists(), f
    import xarray as xr
    ds = xr.open_dataset(out / "map.nc", engine="scipy")
    assert dict(ds.sizes) == {"gamma": 6, "Lp_damaged": 4, "R_damage": 2}
    assert np.isinf(ds.gamma.values[-1]) and float(ds.max_stretch_r.isel(gamma=0, Lp_damaged=0, R_damage=0)) >= 1.0
    ds.close()
    before = (out / "map.csv").read_text()
    assert main(["map", *GRID, "--out", str(out), "--workers", "2", "--thresholds", "stress=0.3,stretch=1.02",
                 "--json"]) == 0
    import json
    s = json.loads(capsys.readouterr().out)
    assert s["resumed_chunks"] == s["chunks"] and s["computed_points"] == 0
    assert (out / "map.csv").read_text() == before


def test_other_arguments_in_the_same_folder_are_refused(tmp_path, capsys):
    out = tmp_path / "m"
    small = ["--gamma", "1,10", "--Lp-damaged", "1,10", "--R-damage", "0.2"]
    assert main(["map", *small, "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["map", *small, "--out", str(out), "--tol", "1e-6"]) == 2
    err = capsys.readouterr().err
    assert "other arguments" in err and "tol" in err and len(err.strip().splitlines()) == 1
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "x.txt").write_text("x")
    assert main(["map", *small, "--out", str(junk)]) == 2


@pytest.mark.slow
def test_kill_and_resume_loses_no_finished_point(tmp_path):
    """SIGKILL the map (and its worker processes) mid-run, start it again with the same
    arguments: it skips the chunks already on disk and ends with every point exactly once,
    the same values as an uninterrupted run (about 10 s; slow: resuming from the chunks on disk
    is also tested by test_map_csv_contract_figures_netcdf_and_resume)."""
    grid = ["--gamma", "1e-2:1e2:12", "--Lp-damaged", "1e-1:1e3:6", "--R-damage", "0.2,0.4"]
    cmd = [sys.executable, "-m", "edema_verify.cli", "map", *grid, "--workers", "2"]
    out = tmp_path / "killed"
    p = subprocess.Popen(cmd + ["--out", str(out)], start_new_session=True, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL)
    chunks = out / "chunks"
    t0 = time.time()
    while time.time() - t0 < 120:
        if chunks.exists() and len([f for f in os.listdir(chunks) if f.endswith(".csv")]) >= 3:
            break
        time.sleep(0.05)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    done = sorted(f for f in os.listdir(chunks) if f.endswith(".csv"))
    assert 3 <= len(done) and not (out / "map.csv").exists(), done     # killed before the end
    stamps = {f: os.stat(chunks / f).st_mtime_ns for f in done}
    r = subprocess.run(cmd + ["--out", str(out)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert all(os.stat(chunks / f).st_mtime_ns == t for f, t in stamps.items())   # finished chunks kept as they were
    ref = tmp_path / "clean"
    assert subprocess.run(cmd + ["--out", str(ref)], capture_output=True, timeout=600).returncode == 0
    a, b = rows(out / "map.csv"), rows(ref / "map.csv")
    assert len(a) == 12 * 6 * 2 and len({(x["gamma"], x["Lp_damaged"], x["R_damage"]) for x in a}) == len(a)
    assert a == b


def test_no_steady_state_is_a_finding_with_the_fold(tmp_path, capsys):
    out = tmp_path / "soft"
    assert main(["map", "--gamma", "inf", "--Lp-damaged", "1,10", "--R-damage", "0.2", "--set", "lam=0",
                 "--set", "mu=0.125", "--set", "Y=1.5", "--out", str(out), "--workers", "1"]) == 0
    r = {x["Lp_damaged"]: x for x in rows(out / "map.csv")}
    x = r["10.0"]
    assert x["outcome"] == "no_solution" and 1.0 < float(x["fold"]) < 1.5 and "fold" in x["message"]
    assert x["max_stretch_r"] == ""                       # no value where there is no steady state


def test_failed_points_are_recorded_with_their_reason():
    from edema_verify.damagemap import _point
    kw = dict(name="map", kinematics="finite", Y=1.0, lam=0.5, mu=0.25, healthy=0.1)
    row, _ = _point(kw, 1.0, 10.0, 0.2, "fem", 1e-30)            # an unreachable tolerance: a loud failure
    assert row["outcome"] == "failed" and "fem:" in row["message"] and "fd:" in row["message"]


def test_dask_local_cluster_gives_the_same_map(tmp_path, capsys):
    pytest.importorskip("distributed")
    small = ["--gamma", "1e-1:1e1:3", "--Lp-damaged", "1,100", "--R-damage", "0.3"]
    assert main(["map", *small, "--out", str(tmp_path / "pool"), "--workers", "2"]) == 0
    assert main(["map", *small, "--out", str(tmp_path / "dask"), "--workers", "2", "--scheduler", "local",
                 "--json"]) == 0
    import json
    s = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert "LocalCluster" in s["engine"]
    assert rows(tmp_path / "pool" / "map.csv") == rows(tmp_path / "dask" / "map.csv")


@pytest.mark.parametrize("argv, word", [
    (["--gamma", "1:10", "--Lp-damaged", "1", "--R-damage", "0.2"], "LO:HI:N"),
    (["--gamma", "-1", "--Lp-damaged", "1", "--R-damage", "0.2"], "--gamma"),
    (["--gamma", "1", "--Lp-damaged", "inf", "--R-damage", "0.2"], "inf"),
    (["--gamma", "1", "--Lp-damaged", "1", "--R-damage", "1.2"], "R-damage"),
    (["--gamma", "1", "--Lp-damaged", "1", "--R-damage", "0.2", "--thresholds", "stress=10Pa"], "SI"),
])
def test_bad_map_arguments_exit_2(tmp_path, capsys, argv, word):
    assert main(["map", *argv, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert word in err and len(err.strip().splitlines()) == 1
