"""The conformance kit, proven by outsiders: a third-party backend installed as a plug-in passes
it, deliberately broken backends are each caught by a named check, and result files written
without Python are graded."""
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

HERE = os.path.dirname(__file__)
OUTSIDER = os.path.join(HERE, "outsider")

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")


@pytest.fixture(scope="module")
def outsider_site(tmp_path_factory):
    """tests/outsider installed (pip, no dependencies) into a site directory on sys.path: its
    entry point ``edema_verify.backends: outsider`` is then visible like any installed plug-in."""
    import importlib
    site = str(tmp_path_factory.mktemp("site"))
    p = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--quiet", "--target", site, OUTSIDER],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    sys.path.insert(0, site)
    importlib.invalidate_caches()
    yield site
    sys.path.remove(site)


@pytest.mark.slow
def test_outsider_plug_in_passes_the_kit(outsider_site, capsys):
    """The whole quick kit on the outsider (about 20 s; slow: the default run grades it through the
    pytest plugin, test_pytest_plugin_runs_the_suites_on_the_outsider)."""
    from edema_verify.api import backend_names, get_backend
    from edema_verify.conformance import check_backend
    assert "outsider" in backend_names()
    assert type(get_backend("outsider")).__module__ == "outsider_backend"
    rep = check_backend("outsider")
    print(rep.table())
    assert rep.ok, rep.table()
    c = rep.counts()
    assert c["passed"] >= 7 and c["failed"] == 0 and c["skipped"] == 2          # the two dynamic checks: not served
    assert "9 checks" in rep.summary_line() and "PASS" in rep.summary_line()


@pytest.mark.slow
def test_plug_in_appears_everywhere(outsider_site, capsys, tmp_path):
    from edema_verify.cli import main
    from edema_verify.studies import supported_pairs
    assert main(["backends"]) == 0
    assert "outsider" in capsys.readouterr().out
    assert main(["compare", "--scene", "fig3", "--set", "kinematics=small", "--backend", "outsider",
                 "--backend", "fd", "--tol", "1e-6", "--json"]) == 0
    pairs = json.loads(capsys.readouterr().out)["pairs"]
    assert {("outsider", "fd"), ("outsider", "exact")} <= {(r["a"], r["b"]) for r in pairs}
    assert ("outsider", "small-smooth") in supported_pairs(["outsider"])
    from edema_verify.stress import run_stress, summarise
    rows = run_stress(None, quick=True, backends=["outsider"], kinematics=["small"])
    assert summarise(rows)["outsider"]["silent wrong"] == 0
    from concurrent.futures import ThreadPoolExecutor
    from edema_verify.report import build_report
    from edema_verify.scenefile import resolve_scene
    with ThreadPoolExecutor(2) as ex:
        s = build_report(str(tmp_path / "rep"), quick=True, backends=["outsider", "fd"], executor=ex,
                         spec=resolve_scene("fig3", settings={"kinematics": "small", "gamma": "inf"}))
    assert "outsider" in (tmp_path / "rep" / "report.md").read_text() and "exact" in s["sections"]


def test_pytest_plugin_runs_the_suites_on_the_outsider(outsider_site, tmp_path):
    env = dict(os.environ, PYTHONPATH=outsider_site + os.pathsep + os.environ.get("PYTHONPATH", ""))
    junit = tmp_path / "kit.xml"
    p = subprocess.run([sys.executable, "-m", "pytest", "-m", "convergence or properties", "--edema-backend",
                        "outsider", "-p", "no:cacheprovider", "-q", f"--junitxml={junit}"],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    assert "edema-verify conformance: outsider:" in p.stdout and "-> PASS" in p.stdout
    assert junit.exists() and "test_edema_conformance" in junit.read_text()


BROKEN = [("RobinSignFlipped", "exact_small_strain", "off by"),
          ("FirstOrderCentre", "manufactured_convergence", "observed order"),
          ("SmearedInterface", "exact_small_strain", "needs about"),      # O(h): cannot reach tol within its cap
          ("ClaimsConvergence", "manufactured_convergence", "observed order"),
          ("IgnoresForcing", "manufactured_convergence", "ignores scene.forcing")]


@pytest.mark.parametrize("cls, check, words", BROKEN)
def test_broken_backends_are_caught_by_a_named_check(outsider_site, cls, check, words):
    from edema_verify.conformance import run_check
    from edema_verify.api import get_backend
    sys.path.insert(0, HERE)
    try:
        r = run_check(get_backend(f"broken_backends:{cls}"), check)
    finally:
        sys.path.remove(HERE)
    assert r.status == "failed" and words in r.reason, (cls, r)


def test_declined_forcing_is_refused_and_graded_on_the_closed_form(outsider_site):
    """forcing = False: a forced scene is Unsupported, and the order check still runs (against the
    closed form) on the same solver that the kit catches when it ignores forcing silently."""
    from edema_verify.api import get_backend
    from edema_verify.conformance import run_check
    from edema_verify.errors import Unsupported
    from edema_verify.manufactured.cases import case
    sys.path.insert(0, HERE)
    try:
        be = get_backend("broken_backends:DeclinesForcing")
        with pytest.raises(Unsupported, match="forcing"):
            be.solve(case("small-smooth").scene, n=20)
        r = run_check(be, "manufactured_convergence")
    finally:
        sys.path.remove(HERE)
    assert r.status == "passed" and "closed-form" in r.reason, r


def _with_tests_path(fn):
    sys.path.insert(0, HERE)
    try:
        return fn()
    finally:
        sys.path.remove(HERE)


def test_adaptive_plug_in_passes_the_kit_but_the_sweep(capsys):
    """The adaptive-only solve_bvp plug-in (tests/adaptive_backend.py, written from the contract) passes
    every check but the stiff sweep here (that one runs under -m slow): tolerance sweeps in place of
    refinements, tolerances in place of fixed resolutions."""
    from edema_verify.conformance import CHECKS, check_backend
    rep = _with_tests_path(lambda: check_backend("adaptive_backend:AdaptiveBVP",
                                                 checks=[c for c in CHECKS if c != "stiff_sweep"]))
    print(rep.table())
    assert rep.ok, rep.table()
    st = {r.name: r for r in rep.results}
    assert rep.counts()["skipped"] == 2 and "slope" in st["manufactured_convergence"].reason


@pytest.mark.slow
def test_adaptive_plug_in_passes_the_whole_kit():
    from edema_verify.conformance import check_backend
    rep = _with_tests_path(lambda: check_backend("adaptive_backend:AdaptiveBVP"))
    print(rep.table())
    assert rep.ok and rep.counts()["passed"] == 7, rep.table()


@pytest.mark.parametrize("cls, check", [("AdaptiveRobinFlipped", "exact_small_strain"),
                                        ("AdaptiveOptimistic", "exact_small_strain"),
                                        ("AdaptiveOptimistic", "manufactured_convergence")])
def test_broken_adaptive_copies_are_caught_by_a_named_check(cls, check):
    from edema_verify.api import get_backend
    from edema_verify.conformance import run_check
    r = _with_tests_path(lambda: run_check(get_backend(f"broken_adaptive:{cls}"), check))
    assert r.status == "failed" and "off by" in r.reason and "> its estimate" in r.reason, r


def test_adaptive_backend_takes_tol_only():
    from edema_verify.api import get_backend
    from edema_verify.errors import ValidationError
    from edema_verify.scene import named_scene
    be = _with_tests_path(lambda: get_backend("adaptive_backend:AdaptiveBVP"))
    sc = named_scene("fig3", kinematics="small")
    with pytest.raises(ValidationError, match="adaptive only"):
        be.solve(sc, n=10)
    with pytest.raises(ValidationError, match="level"):
        be.solve(sc, tol=1e-4, level=2)
    assert be.solve(sc).error_estimate["relative"] <= be.default_tol


@pytest.mark.convergence
def test_declined_forcing_keeps_the_order_checks_in_finite_strain_and_dynamics():
    """fd with forcing = False: orders against spectral at N = 64 (finite strain), the closed form
    (small strain) and, for dynamics, self-convergence tied to the Laplace-space p."""
    from edema_verify.backends.fd import FDBackend
    from edema_verify.conformance import check_backend

    class Unforced(FDBackend):
        name = "fd-unforced"
        forcing = False
    rep = check_backend(Unforced(), checks=["manufactured_convergence", "dynamic_convergence"])
    assert rep.ok, rep.table()
    reasons = " ".join(r.reason for r in rep.results)
    assert "spectral, 64 points" in reasons and "closed-form" in reasons and "Laplace" in reasons


def test_failure_messages_state_the_number_and_its_limit():
    from edema_verify.api import solve
    from edema_verify.conformance.properties import bounds_regularity_balance
    from edema_verify.scene import named_scene
    sc = named_scene("fig3", Y=0.8)

    def nudged(scene, **kw):
        sol = solve(scene, "fd", **kw)
        sol.p = sol.p.copy()
        sol.p[0] = scene.Y + 8e-6
        return sol
    with pytest.raises(AssertionError) as exc:
        bounds_regularity_balance(nudged, sc)
    assert "max p − Ȳ = 8.0e-06 > 1e-9 Ȳ = 8.0e-10" in str(exc.value), exc.value


def test_one_summary_line_everywhere():
    from edema_verify.conformance import KitReport, CheckResult, summary_line
    rep = KitReport("x", [CheckResult("a", "passed", ""), CheckResult("b", "skipped", ""),
                          CheckResult("c", "xfail", "")])
    assert rep.summary_line() == summary_line("x", 1, 0, 1, 1) == \
        "edema-verify conformance: x: 3 checks, 1 passed, 0 failed, 1 skipped, 1 expected failures -> PASS"
    readme = open(os.path.join(HERE, "..", "README.md"), encoding="utf-8").read()
    assert "edema-verify conformance: mypkg.solver:MyBackend: 9 checks, 7 passed" in readme


def test_quick_properties_sample_every_served_kinematics():
    from edema_verify.conformance.checks import _property_sample
    from edema_verify.api import get_backend
    kins = [sc.kinematics for sc in _property_sample(get_backend("fd"), quick=True)]
    assert kins.count("finite") == 2 and kins.count("small") == 2
    assert len(_property_sample(get_backend("fd"), quick=False)) == 6


def test_expected_failures_are_declared_printed_and_strict(outsider_site):
    from edema_verify.conformance import check_backend
    sys.path.insert(0, HERE)
    try:
        from broken_backends import RobinSignFlipped

        class Declared(RobinSignFlipped):
            expected_failures = {"exact_small_strain": "the Robin sign is flipped on purpose",
                                 "rejects_bad_input": "(stale: this one passes)"}
        rep = check_backend(Declared(), checks=["exact_small_strain", "rejects_bad_input"])
    finally:
        sys.path.remove(HERE)
    st = {r.name: r for r in rep.results}
    assert st["exact_small_strain"].status == "xfail" and "flipped on purpose" in st["exact_small_strain"].reason
    assert st["rejects_bad_input"].status == "xpass" and not rep.ok          # cannot be turned green


def test_builtin_backend_passes_the_quick_checks():
    from edema_verify.conformance import check_backend
    rep = check_backend("spectral", checks=["rejects_bad_input", "honours_serves", "exact_small_strain",
                                            "agrees_with_spectral", "dynamic_convergence"])
    assert rep.ok, rep.table()
    assert rep.counts()["skipped"] == 1                         # spectral serves no dynamic scene


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["fd", "fem", "fem-p1", "collocation", "spectral"])
def test_builtin_backends_pass_the_whole_kit(backend):
    from edema_verify.conformance import check_backend
    rep = check_backend(backend)
    print(rep.table())
    assert rep.ok, rep.table()


# ---- result files from any language ----------------------------------------------------
def _awk(tmp_path, n=40):
    out = subprocess.run(["awk", "-v", f"n={n}", "-v", "Lp=4", "-f", os.path.join(HERE, "data", "closed_form.awk")],
                         capture_output=True, text=True, check=True).stdout
    f = tmp_path / "awk.csv"
    f.write_text(out)
    return f


def test_csv_written_by_awk_is_graded_pass_and_a_perturbed_field_fails(tmp_path, capsys):
    from edema_verify.cli import main
    f = _awk(tmp_path)
    assert main(["check", str(f)]) == 0
    assert "PASS" in capsys.readouterr().out
    lines = f.read_text().splitlines()
    head = next(i for i, l in enumerate(lines) if l.startswith("resolution"))
    row = lines[head + 21].split(",")                    # R = 0.5: perturb u by 1e-4 of its scale
    row[3] = repr(float(row[3]) + 1e-4 * 0.0295)
    lines[head + 21] = ",".join(row)
    bad = tmp_path / "perturbed.csv"
    bad.write_text("\n".join(lines) + "\n")
    assert main(["check", str(bad)]) == 1
    out = capsys.readouterr().out
    assert "FAIL: u at R = 0.5" in out and "p at" not in out.split("FAIL:")[1]


@pytest.mark.parametrize("text, words", [
    ("# kinematics = small\nresolution,R,pp\n1,0,1\n", ["unknown column 'pp'"]),
    ("# kinematics = small\nresolution,R,p\n1,0,1,2\n", ["line 3", "3 values for 3 columns"][:1] + ["4 values"]),
    ("# kinematics = small\nresolution,R,p\n1,0,x\n", ["line 3", "not a number"]),
    ("# kinematics = small\nresolution,R,p\n1,1.5,1\n", ["line 3", "outside [0, 1]"]),
    ("# kinematics = small\nresolution,R,p\n1,1.0000001,1\n", ["line 3", "R = 1.0000001 outside [0, 1]"]),
    ("# kinematics = small\nresolution,R,p\n1,0,nan\n", ["line 3", "NaN in column p"]),
    ("# kinematics = small\nresolution,R,p\n1,0,1e999\n", ["line 3", "1e999 in column p"]),
    ("# bogus = 1\nresolution,R,p\n1,0,1\n", ["line 1", "unknown scene key 'bogus'"]),
    ("# gama = inf\nresolution,R,p\n1,0,1\n", ["line 1", "did you mean 'gamma'"]),
    ('{"format": "edema-verify-result/1", "scene": {"kinematics": "small"}, "results": [{"resolution": 2, '
     '"R": [0, 0.5, 1], "fields": {"p": [1, NaN, 0]}}]}', ["NaN in fields.p at row 1 (R = 0.5)"]),
    ('{"format": "edema-verify-result/1", "scene": {"kinematics": "small"}, "results": [{"resolution": 2, '
     '"R": [0, 1.0000001], "fields": {"p": [1, 0]}}]}', ["R = 1.0000001 at row 1 outside [0, 1]"]),
    ('{"format": "edema-verify-result/1", "scene": {"preset": ["fig3"]}, "results": [1]}', ["scene preset"]),
    ('{"format": "edema-verify-result/1", "scene": {"kinematics": "small"}, "results": [1]}', ["results[0]"]),
    ("# kinematics = small\n", ["no header"]),
    ('{"format": "edema-verify-result/1", "scene": {}}', ["'results' missing"]),
    ('{"format": "x", "scene": {}, "results": []}', ["'format'"]),
    ('{"format": "edema-verify-result/1", "scene": {"kinematics": "small"}, "results": [{"resolution": 2, '
     '"R": [0, 1], "fields": {"p": [1]}}]}', ["fields.p"]),
])
def test_malformed_result_files_exit_2_naming_the_key_or_line(tmp_path, capsys, text, words):
    from edema_verify.cli import main
    f = tmp_path / ("bad.json" if text.startswith("{") else "bad.csv")
    f.write_text(text)
    assert main(["check", str(f)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    for w in words:
        assert w in err, (w, err)


def test_byte_order_mark_and_free_comments_are_accepted(tmp_path, capsys):
    from edema_verify.cli import main
    text = _awk(tmp_path).read_text()
    f = tmp_path / "bom.csv"
    f.write_bytes(b"\xef\xbb\xbf" + ("# generated with n = 40, by awk\n# a note: x=1, y = 2\n" + text).encode())
    assert main(["check", str(f)]) == 0, capsys.readouterr().err
    assert "PASS" in capsys.readouterr().out


def test_several_resolutions_give_observed_orders(tmp_path):
    from edema_verify.api import solve
    from edema_verify.conformance.resultfiles import FORMAT, grade
    from edema_verify.scene import named_scene
    sc = named_scene("fig3", kinematics="small")
    R = np.linspace(0, 1, 21)
    results = []
    for n in (50, 100, 200, 400):
        F = solve(sc, "fd", n=n).fields(R)
        results.append({"resolution": n, "R": R.tolist(), "fields": {k: F[k].tolist() for k in ("p", "u", "J")}})
    f = tmp_path / "fd.json"
    f.write_text(json.dumps({"format": FORMAT, "solver": "fd", "scene": {"preset": "fig3", "kinematics": "small"},
                             "results": results}))
    g = grade(str(f), tol=1e-4)
    assert g["passed"] and g["finest"] == 400
    for k in ("p", "u", "J"):
        assert abs(g["orders"][k] - 2.0) < 0.2, g["orders"]


def test_references_verb_writes_the_benchmark_set(tmp_path, capsys):
    from edema_verify.cli import main
    out = tmp_path / "refs"
    assert main(["references", "--quick", "--out", str(out), "--json"]) == 0
    files = json.loads(capsys.readouterr().out)
    assert "index.json" in files and any(f.startswith("named/fig3_") for f in files)
    assert any(f.startswith("stiff/") for f in files) and "manufactured/small-smooth_forcing.c" in files
    c = (out / "manufactured" / "small-smooth_forcing.c").read_text()
    assert "double mass_source_q(double R, double L_p)" in c and "cos(" in c
    first = next(f for f in files if f.startswith("named/fig3_") and f.endswith(".json"))
    e = json.loads((out / first).read_text())
    assert set(e["error_bars"]) >= {"p", "u", "J", "strain_r"} and len(e["R"]) == len(e["fields"]["p"])
    fin = [f for f in files if f.startswith("offcentre_finite/")]
    assert {f.rsplit(".", 1)[1] for f in fin} == {"json", "csv"}
    e = json.loads((out / next(f for f in fin if f.endswith(".json"))).read_text())
    assert e["params"]["kinematics"] == "finite" and "certified --tol" in e["source"]
    assert set(e["error_bars"]) == {"p", "u", "f", "J", "strain_r", "strain_t", "stretch_r", "stretch_t",
                                    "compressive_stress_r", "compressive_stress_t"}
    assert all(0.0 < v < 1e-2 for v in e["error_bars"].values()), e["error_bars"]
    assert e["error_bars"]["stretch_t"] == e["error_bars"]["strain_t"]
    assert all(abs(a - 1.0 - b) < 1e-12 for a, b in zip(e["at"]["stretch_r"], e["at"]["strain_r"]))
    assert set(e["periphery"]) == set(e["periphery_error_bars"]) == set(e["periphery_at"])
    assert e["outflow"] > 0 and 0 < e["outflow_error_bar"] < 1e-2 * e["outflow"] + 1e-12


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
@pytest.mark.parametrize("name", ["small-jump", "finite-smooth"])
def test_forcing_in_c_compiles_and_is_the_suites_forcing(tmp_path, name):
    """The C a user pastes compiles as written and evaluates to the forcing the suite
    solves with (and the Python printout does too)."""
    import subprocess
    from edema_verify.conformance.references import PREAMBLE, forcing_code
    from edema_verify.manufactured.cases import case
    c = case(name)
    code = forcing_code(c)
    R = np.array([0.0, 0.05, 0.3, 0.7, 0.95])                       # R = 0: the regular limit
    Lp = c.scene.lp_at(R)
    calls = "".join(f'    printf("%.17g %.17g\\n", mass_source_q({float(r)!r}, {float(lp)!r}), body_force_b({float(r)!r}));\n'
                    for r, lp in zip(R, Lp)) if code["body_force_b"]["args"] == ["R"] else None
    assert calls is not None, code["body_force_b"]["args"]
    src = tmp_path / "forcing.c"
    src.write_text(PREAMBLE["c"] + "#include <stdio.h>\n" + "\n".join(v["c"] for v in code.values())
                   + "\nint main(void)\n{\n" + calls + "    return 0;\n}\n")
    exe = tmp_path / "forcing"
    cc = subprocess.run(["cc", "-O0", "-o", str(exe), str(src), "-lm"], capture_output=True, text=True)
    assert cc.returncode == 0, cc.stderr
    got = np.array([[float(x) for x in line.split()] for line in
                    subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.splitlines()])
    fo = c.scene.forcing
    assert np.allclose(got[:, 0], fo.mass(R, Lp, 0.0), rtol=1e-12, atol=1e-14)
    assert np.allclose(got[:, 1], fo.momentum(R, 0.0), rtol=1e-12, atol=1e-14)
    ns = {}
    exec(PREAMBLE["python"] + "\n\n".join(v["python"] for v in code.values()), ns)
    assert np.allclose([ns["mass_source_q"](r, lp) for r, lp in zip(R, Lp)], got[:, 0], rtol=1e-13)

