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
# Safety: a verb with --out replaces that directory (edema_verify/output.py), so the fuzz never draws
# --out from free text, runs every example with its cwd in a fresh temporary directory, and replaces
# shutil.rmtree by a guard that refuses any path outside that directory (a failure, not a deletion).
import contextlib  # noqa: E402
import io  # noqa: E402
import os  # noqa: E402
import shutil  # noqa: E402
import tempfile  # noqa: E402
from unittest import mock  # noqa: E402

from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

#: the fuzz profile: ``ci`` (default, bounded) or ``dev`` (EDEMA_HYPOTHESIS_PROFILE=dev: ×10 examples)
PROFILE = os.environ.get("EDEMA_HYPOTHESIS_PROFILE", "ci")


def fuzz(n):
    """hypothesis settings for a CLI fuzz test of ``n`` examples (×10 under the dev profile)."""
    return settings(max_examples=n * (10 if PROFILE == "dev" else 1), deadline=None, derandomize=PROFILE != "dev",
                    suppress_health_check=list(HealthCheck), database=None)


_VALUES = st.sampled_from(["nan", "inf", "-inf", "-1", "0", "1e-320", "1e308", "abc", "", "1", "0.3", "2", "1e-3"])
_KEYS = st.sampled_from(["Lp_damaged", "Lp_healthy", "R_damage", "Lp", "Y", "gamma", "lam", "mu", "kinematics",
                         "t_end", "bogus"])
#: hostile argument text (never an --out): numbers at and past every limit, junk, unicode, a lone surrogate
_HOSTILE = st.one_of(st.sampled_from(["nan", "inf", "-inf", "-1", "0", "-0", "1e-320", "1e308", "1e999", "abc", "",
                                      " ", "1,2", "1:2:3", "0:1:0", "1e-2:1e2:3", "inf:1:2", "--json", "=", "a=b",
                                      "1" * 400, "é", "\udcff", "fd", "spectral", "fig3"]),
                     st.text(st.characters(blacklist_characters="\x00/"), max_size=12))
_BACKENDS = st.sampled_from(["fd", "fem", "fem-p1", "collocation", "spectral", "nope", "os.path:join",
                             "edema_verify.scene:Scene", "edema_verify.backends.base:Backend", "no.such.module:X",
                             ":", "a:b:c"])

_WORK = os.path.realpath(tempfile.mkdtemp(prefix="edema-fuzz-"))
_A_FILE = os.path.join(_WORK, "a_file")
with open(_A_FILE, "w") as _fh:
    _fh.write("not a directory\n")
#: the only --out values: a fresh directory, a file, below a file, below a missing directory
_OUTS = st.sampled_from([os.path.join(_WORK, "out"), _A_FILE, os.path.join(_A_FILE, "below"),
                         os.path.join(_WORK, "missing", "deeper", "out")])
_REAL_RMTREE = shutil.rmtree
#: examples run per verb (printed by the last test of the module)
COUNTS: dict = {}


def _guarded_rmtree(path, *a, **k):
    real = os.path.realpath(path)
    assert real == _WORK or real.startswith(_WORK + os.sep), f"the fuzz would have deleted {real!r}"
    return _REAL_RMTREE(path, *a, **k)


def _run(verb, argv):
    COUNTS[verb] = COUNTS.get(verb, 0) + 1
    out, err = io.StringIO(), io.StringIO()
    cwd = tempfile.mkdtemp(dir=_WORK)
    with contextlib.chdir(cwd), mock.patch("shutil.rmtree", _guarded_rmtree), \
            contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


def _judge(argv, rc, out, err):
    """The contract: exit 0–3, no traceback, an error ends in one 'edema-verify:' line."""
    assert rc in (0, 1, 2, 3), (argv, rc, err)
    assert "Traceback" not in err and "Traceback" not in out, (argv, err)
    if rc in (2, 3):
        last = err.strip().splitlines()[-1] if err.strip() else ""
        assert last.startswith("edema-verify:"), (argv, err)


@pytest.mark.properties
@fuzz(40)
@given(scene=st.sampled_from(["fig3", "fig5"]), backend=st.sampled_from(["fd", "fem", "fem-p1", "collocation", "spectral"]),
       sets=st.lists(st.tuples(_KEYS, _VALUES), max_size=3),
       res=st.one_of(st.tuples(st.just("--n"), st.sampled_from(["1", "2", "5", "17", "0", "-3", "x"])),
                     st.tuples(st.just("--tol"), st.sampled_from(["1e-3", "1e-30", "0", "-1", "nan", "inf", "x"])),
                     st.just(None)))
def test_cli_fuzz_never_tracebacks(scene, backend, sets, res):
    argv = ["solve", "--scene", scene, "--backend", backend, "--json"]
    for k, v in sets:
        argv += ["--set", f"{k}={v}"]
    if res is not None:
        argv += list(res)
    rc, out, err = _run("solve", argv)
    assert rc in (0, 2, 3), (argv, rc, err)
    if rc == 0:
        d = json.loads(out)
        assert d["converged"] is True
    else:
        lines = err.strip().splitlines()
        assert out == "" and len(lines) == 1 and "Traceback" not in err, (argv, err)


@pytest.mark.properties
@fuzz(30)
@given(backend=_BACKENDS, scene=st.sampled_from(["fig3", "fig5", "table2", "nope"]),
       extra=st.lists(st.sampled_from(["--at", "--times", "--units", "--n", "--tol", "--set", "--scene-file"]).flatmap(
           lambda o: st.tuples(st.just(o), _HOSTILE)), max_size=3))
def test_fuzz_solve_arguments(backend, scene, extra):
    argv = ["solve", "--scene", scene, "--backend", backend, "--n", "8"]
    for o, v in extra:
        argv += [o, v]
    _judge(argv, *_run("solve", argv))


#: hostile scene-file values: NaN, ±inf, huge, tiny, negative, wrong types, deep nesting
_TOML_VALUES = st.sampled_from(["nan", "inf", "-inf", "1e308", "-1e308", "1e-320", "-1", "0", "1", "0.2", "2",
                                "\"x\"", "\"inf\"", "true", "[]", "[1, 2]", "[nan]", "[\"a\"]", "{a = 1}",
                                "1979-05-27T07:32:00Z", "[" * 600 + "]" * 600, "{a = " * 300 + "1" + "}" * 300,
                                "[" * 5000 + "]" * 5000, "[[1], [2]]", "9" * 400])
_SI_KEYS = ["H", "K", "mu_s", "lam_s", "Y", "Lp", "R_damage", "Gamma", "t_end", "bogus"]
_DL_KEYS = ["Lp_damaged", "Lp_healthy", "R_damage", "Lp", "Y", "gamma", "lam", "mu", "t_end", "bogus"]


@pytest.mark.properties
@fuzz(40)
@given(table=st.sampled_from(["si", "dimensionless", "both", "none"]),
       top=st.lists(st.tuples(st.sampled_from(["preset", "kinematics", "regime", "bogus"]),
                              st.sampled_from(["\"fig3\"", "\"table2\"", "\"small\"", "\"dynamic\"", "\"x\"", "1",
                                               "[1]"])), max_size=2),
       items=st.lists(st.tuples(st.sampled_from(_SI_KEYS + _DL_KEYS), _TOML_VALUES), max_size=4),
       verb=st.sampled_from(["solve", "compare"]))
def test_fuzz_scene_files_with_hostile_values(table, top, items, verb):
    lines = [f"{k} = {v}" for k, v in dict(top).items()]
    body = [f"{k} = {v}" for k, v in dict(items).items()]
    if table in ("si", "both"):
        lines += ["[si]", "H = 0.01", "K = 1e-12", "mu_s = 216.0", "lam_s = 505.0"] + body
    if table in ("dimensionless", "both"):
        lines += ["[dimensionless]"] + body
    if table == "none":
        lines += body
    path = os.path.join(_WORK, "scene.toml")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("\n".join(lines) + "\n")
    argv = [verb, "--scene-file", path, "--backend", "fd"] + (["--n", "10"] if verb == "solve" else ["--tol", "1e-3"])
    _judge(argv, *_run(f"{verb} --scene-file", argv))


_AWK = None


def _awk_text():
    global _AWK
    if _AWK is None:
        _AWK = subprocess.run(["awk", "-v", "n=12", "-v", "Lp=4", "-f",
                               os.path.join(os.path.dirname(__file__), "data", "closed_form.awk")],
                              capture_output=True, text=True, check=True).stdout
    return _AWK


def _json_result(n=6):
    R = [i / n for i in range(n + 1)]
    return json.dumps({"format": "edema-verify-result/1", "solver": "fuzz", "scene": {"kinematics": "small", "Lp": 4,
                       "gamma": "inf"}, "results": [{"resolution": n, "R": R, "fields": {"p": [0.1] * len(R)}}]})


def _check(name, data, suffix):
    path = os.path.join(_WORK, f"result{suffix}")
    with open(path, "wb") as fh:
        fh.write(data)
    argv = ["check", path, "--tol", "1e-3"]
    _judge(argv, *_run(name, argv))


@pytest.mark.properties
@fuzz(40)
@given(data=st.binary(max_size=400), suffix=st.sampled_from([".csv", ".json", ".txt"]))
def test_fuzz_check_on_random_bytes(data, suffix):
    _check("check random bytes", data, suffix)


@pytest.mark.properties
@fuzz(40)
@given(kind=st.sampled_from(["csv", "json"]), cut=st.floats(0.0, 1.0), bom=st.booleans())
def test_fuzz_check_on_truncated_files(kind, cut, bom):
    text = (_awk_text() if kind == "csv" else _json_result()).encode()
    data = (b"\xef\xbb\xbf" if bom else b"") + text[:int(cut * len(text))]
    _check("check truncated", data, "." + kind)


_JSON_VALUES = st.recursive(st.one_of(st.none(), st.booleans(), st.integers(-10 ** 30, 10 ** 30),
                                      st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=6)),
                            lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                    st.dictionaries(st.text(max_size=6), inner, max_size=3)),
                            max_leaves=12)


@pytest.mark.properties
@fuzz(40)
@given(where=st.sampled_from(["scene", "result", "fields", "R", "t", "top"]),
       key=st.sampled_from(["kinematics", "regime", "Lp", "R_damage", "Y", "gamma", "lam", "mu", "t_end", "preset",
                            "resolution", "R", "t", "fields", "p", "u", "bogus", "format", "results"]),
       value=_JSON_VALUES)
def test_fuzz_check_json_with_hostile_values(where, key, value):
    d = json.loads(_json_result())
    target = {"scene": d["scene"], "result": d["results"][0], "fields": d["results"][0]["fields"], "top": d}
    if where in ("R", "t"):
        d["results"][0][where] = value
    else:
        target[where][key] = value
    _check("check hostile JSON", json.dumps(d, allow_nan=True).encode(), ".json")


def _stubbed(verb, argv, target, result):
    """Argument-level fuzz of a verb whose work takes minutes: the work function is replaced by a
    stub, so argument parsing and validation run for real and the stub says whether they passed."""
    called = []

    def stub(*a, **k):
        called.append((a, k))
        return result
    with mock.patch(target, stub):
        rc, out, err = _run(verb, argv)
    _judge(argv, rc, out, err)
    if rc == 0:
        assert called, argv
    return rc, called


def _opts(options):
    """Options with hostile values; ``--out`` only ever one of the safe paths."""
    return st.lists(st.sampled_from(options).flatmap(
        lambda o: st.tuples(st.just(o), _OUTS if o == "--out" else _HOSTILE)), max_size=3)


_FLAGS = st.lists(st.sampled_from(["--quick", "--json", "--full", "--tiny", "--bogus"]), max_size=2, unique=True)
_REPORT_SUMMARY = {"out": "x", "wall_time_s": 0.0, "files": [], "sections": [], "claims": []}


@pytest.mark.properties
@fuzz(25)
@given(opts=_opts(["--scene", "--set", "--scene-file", "--backend", "--bench", "--out"]), flags=_FLAGS)
def test_fuzz_report_arguments(opts, flags):
    argv = ["report"] + [x for o in opts for x in o] + flags
    _stubbed("report", argv, "edema_verify.report.build_report", _REPORT_SUMMARY)


@pytest.mark.properties
@fuzz(25)
@given(opts=_opts(["--only", "--backend", "--out"]), flags=_FLAGS)
def test_fuzz_bench_arguments(opts, flags):
    argv = ["bench"] + [x for o in opts for x in o] + flags
    _stubbed("bench", argv, "edema_verify.bench.run_bench", {"out": "x", "wall_time_s": 0.0, "studies": {}})


@pytest.mark.properties
@fuzz(25)
@given(opts=_opts(["--backend", "--tol", "--out"]), flags=_FLAGS)
def test_fuzz_stress_arguments(opts, flags):
    argv = ["stress"] + [x for o in opts for x in o] + flags
    with mock.patch("edema_verify.parallel.process_pool", lambda *a, **k: contextlib.nullcontext()):
        _stubbed("stress", argv, "edema_verify.stress.run_stress", [])


@pytest.mark.properties
@fuzz(20)
@given(opts=_opts(["--out"]), flags=_FLAGS)
def test_fuzz_references_arguments(opts, flags):
    argv = ["references"] + [x for o in opts for x in o] + flags
    _stubbed("references", argv, "edema_verify.conformance.references.write_references", [])


@pytest.mark.properties
@fuzz(30)
@given(gamma=_HOSTILE, lp=_HOSTILE, rd=_HOSTILE, opts=_opts(["--backend", "--tol", "--thresholds", "--scheduler",
                                                               "--workers", "--set", "--scene", "--out"]),
       flags=_FLAGS)
def test_fuzz_map_arguments(gamma, lp, rd, opts, flags):
    argv = ["map", "--gamma", gamma, "--Lp-damaged", lp, "--R-damage", rd] + [x for o in opts for x in o] + flags
    summary = {"points": 0, "outcomes": {"ok": 0, "no_solution": 0, "failed": 0}, "wall_time_s": 0.0, "engine": "x",
               "resumed_chunks": 0}
    _stubbed("map", argv, "edema_verify.damagemap.run_map", summary)


@pytest.mark.properties
@fuzz(8)
@given(backend=_BACKENDS, checks=st.lists(st.sampled_from(["rejects_bad_input", "bogus", ""]), min_size=1, max_size=2),
       flags=_FLAGS)
def test_fuzz_conformance_arguments(backend, checks, flags):
    argv = ["conformance", "--backend", backend] + [x for c in checks for x in ("--check", c)] + \
        [f for f in flags if f != "--full"]
    _judge(argv, *_run("conformance", argv))


@pytest.mark.properties
@fuzz(6)
@given(backend=_BACKENDS, case=st.sampled_from(["small-smooth", "bogus", ""]), out=_OUTS, flags=_FLAGS)
def test_fuzz_convergence_arguments(backend, case, out, flags):
    argv = ["convergence", "--backend", backend, "--case", case, "--out", out] + flags
    _judge(argv, *_run("convergence", argv))


@pytest.mark.properties
@fuzz(10)
@given(backends=st.lists(_BACKENDS, max_size=2), tol=st.sampled_from(["1e-3", "0", "-1", "nan", "x", "1e-40"]),
       sets=st.lists(st.tuples(_KEYS, _VALUES), max_size=2), scene=st.sampled_from(["fig3", "fig5", "nope"]))
def test_fuzz_compare_arguments(backends, tol, sets, scene):
    argv = ["compare", "--scene", scene, "--tol", tol] + [x for b in backends for x in ("--backend", b)]
    for k, v in sets:
        argv += ["--set", f"{k}={v}"]
    if not backends:
        argv += ["--backend", "fd", "--backend", "spectral"]
    _judge(argv, *_run("compare", argv))


@pytest.mark.properties
@fuzz(5)
@given(flags=_FLAGS, extra=st.lists(_HOSTILE, max_size=2))
def test_fuzz_backends_and_bare_arguments(flags, extra):
    for argv in (["backends"] + flags, extra, ["--help"] if not extra else [extra[0], "--help"]):
        _judge(argv, *_run("backends / bare", argv))


@pytest.mark.properties
def test_fuzz_counts_cover_every_verb():
    """Runs last among the fuzz tests: every verb was fuzzed (the counts are printed for the record)."""
    if len(COUNTS) < 5:
        pytest.skip("run with the fuzz tests above (-m properties)")
    print("fuzz examples per verb:", json.dumps(COUNTS, sort_keys=True))
    verbs = {k.split()[0] for k in COUNTS}
    assert {"solve", "compare", "check", "report", "bench", "stress", "references", "map", "conformance",
            "convergence", "backends"} <= verbs, COUNTS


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
