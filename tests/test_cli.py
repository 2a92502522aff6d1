import json
import subprocess
import sys

import pytest

from edema_verify.cli import main

KEYS_AT = {"R", "p", "f", "u", "J", "strain_r", "strain_t", "compressive_stress_r", "compressive_stress_t"}
KEYS_PER = {"max_compressive_stress_r", "max_compressive_stress_t", "max_stretch_r", "max_stretch_t"}


def run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_solve_json_contract(capsys):
    rc, out, err = run(capsys, "solve", "--scene", "fig3", "--backend", "fd", "--n", "200",
                       "--at", "0,0.2,1", "--set", "gamma=inf", "--json")
    assert rc == 0
    d = json.loads(out)
    assert set(d) >= {"scene", "backend", "params", "converged", "wall_time_s", "diagnostics", "at", "periphery"}
    assert d["params"]["gamma"] == "inf" and d["converged"] is True
    assert set(d["at"]) == KEYS_AT and d["at"]["R"] == [0.0, 0.2, 1.0]
    assert set(d["periphery"]) == KEYS_PER
    assert "error_estimate" in d["diagnostics"] and d["diagnostics"]["resolution"]["nodes"] == 201
    assert abs(d["at"]["p"][2]) < 1e-15 and abs(d["at"]["u"][2]) < 1e-15


def test_solve_tol_reports_estimate(capsys):
    rc, out, _ = run(capsys, "solve", "--scene", "fig3", "--backend", "fd", "--tol", "1e-6", "--json")
    d = json.loads(out)
    assert rc == 0 and d["diagnostics"]["error_estimate"]["relative"] <= 1e-6
    assert len(d["at"]["R"]) == d["diagnostics"]["resolution"]["nodes"]


@pytest.mark.parametrize("argv, word", [
    (["--set", "gamma=-1"], "gamma"),
    (["--set", "mu=0"], "mu"),
    (["--set", "Lp_damaged=-3"], "Lp"),
    (["--set", "R_damage=1.5"], "R_damage"),
    (["--set", "Y=nan"], "Y"),
    (["--set", "bogus=1"], "bogus"),
    (["--n", "0"], "--n"),
    (["--tol", "-1"], "--tol"),
    (["--at", "0,2"], "--at"),
])
def test_bad_input_exit_2_one_line(capsys, argv, word):
    rc, out, err = run(capsys, "solve", "--scene", "fig3", "--backend", "fd", *argv)
    assert rc == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and word in lines[0] and "Traceback" not in err


def test_unknown_backend_and_unserved_scene_exit_2(capsys):
    rc, _, err = run(capsys, "solve", "--scene", "fig3", "--backend", "nope")
    assert rc == 2 and "backend" in err
    rc, _, err = run(capsys, "solve", "--scene", "fig5", "--backend", "collocation")
    assert rc == 2 and "cannot serve" in err


def test_non_convergence_exit_3(capsys):
    rc, out, err = run(capsys, "solve", "--scene", "fig3", "--backend", "fd", "--tol", "1e-15", "--json")
    assert rc == 3 and out == "" and len(err.strip().splitlines()) == 1


def test_console_script_gamma_minus_one():
    p = subprocess.run([sys.executable, "-m", "edema_verify.cli", "solve", "--scene", "fig3", "--backend", "fd",
                        "--set", "gamma=-1"], capture_output=True, text=True)
    assert p.returncode == 2 and "gamma" in p.stderr and len(p.stderr.strip().splitlines()) == 1
