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


def test_compare_every_pair_within_the_sum_of_its_estimates(capsys):
    rc, out, _ = run(capsys, "compare", "--scene", "fig3", "--set", "kinematics=small", "--set", "gamma=inf",
                     "--backend", "fd", "--backend", "spectral", "--tol", "1e-6", "--json")
    pairs = json.loads(out)["pairs"]
    assert rc == 0 and {(r["a"], r["b"]) for r in pairs} == {("fd", "spectral"), ("fd", "exact"), ("spectral", "exact")}
    for r in pairs:
        assert r["within_estimates"] and r["max"] == max(v for k, v in r.items() if k not in ("a", "b", "max",
                                                                                             "within_estimates"))
    assert run(capsys, "compare", "--scene", "fig5")[0] == 2                  # dynamic: refused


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


# ---- fuzzing the CLI: every failure is exit 2 (input) or 3 (solver), one line, no traceback ----------
from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

_VALUES = st.sampled_from(["nan", "inf", "-inf", "-1", "0", "1e-320", "1e308", "abc", "", "1", "0.3", "2", "1e-3"])
_KEYS = st.sampled_from(["Lp_damaged", "Lp_healthy", "R_damage", "Lp", "Y", "gamma", "lam", "mu", "kinematics",
                         "t_end", "bogus"])


@pytest.mark.properties
@settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(scene=st.sampled_from(["fig3", "fig5"]), backend=st.sampled_from(["fd", "fem", "fem-p1", "collocation", "spectral"]),
       sets=st.lists(st.tuples(_KEYS, _VALUES), max_size=3),
       res=st.one_of(st.tuples(st.just("--n"), st.sampled_from(["1", "2", "5", "17", "0", "-3", "x"])),
                     st.tuples(st.just("--tol"), st.sampled_from(["1e-3", "1e-30", "0", "-1", "nan", "inf", "x"])),
                     st.just(None)))
def test_cli_fuzz_never_tracebacks(scene, backend, sets, res):
    import contextlib
    import io
    argv = ["solve", "--scene", scene, "--backend", backend, "--json"]
    for k, v in sets:
        argv += ["--set", f"{k}={v}"]
    if res is not None:
        argv += list(res)
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    assert rc in (0, 2, 3), (argv, rc, err.getvalue())
    if rc == 0:
        d = json.loads(out.getvalue())
        assert d["converged"] is True
    else:
        lines = err.getvalue().strip().splitlines()
        assert out.getvalue() == "" and len(lines) == 1 and "Traceback" not in err.getvalue(), (argv, err.getvalue())


def test_pipe_into_head_ends_quietly():
    p = subprocess.run(f"{sys.executable} -m edema_verify.cli solve --scene fig3 --backend fd --n 2000 | head -c 10",
                       shell=True, capture_output=True, text=True)
    assert "Traceback" not in p.stderr and "BrokenPipe" not in p.stderr, p.stderr


def test_out_never_replaces_a_directory_it_did_not_write(tmp_path, monkeypatch, capsys):
    """--out naming the current directory, a parent, a non-empty foreign directory or a file is
    refused with exit 2 before any work, and nothing is deleted; an earlier output is replaced."""
    import os
    keep = tmp_path / "src"
    keep.mkdir()
    (keep / "precious.py").write_text("x = 1\n")
    monkeypatch.chdir(keep)
    for out in ("", ".", "..", str(keep), str(keep / "precious.py")):
        assert main(["convergence", "--backend", "fd", "--case", "small-smooth", "--out", out]) == 2
        assert (keep / "precious.py").read_text() == "x = 1\n"
    out = tmp_path / "conv"
    assert main(["convergence", "--backend", "fd", "--case", "small-smooth", "--out", str(out)]) == 0
    assert main(["convergence", "--backend", "fd", "--case", "small-smooth", "--out", str(out)]) == 0
    assert sorted(os.listdir(keep)) == ["precious.py"]
