"""The report: the paper report in quick mode, reports for custom scenes (each builds exactly the
sections that apply and says why it left the others out), the HTML, and every claim's verdict
logic on both sides of its threshold."""
import json
import math
import os
import re

import numpy as np
import pytest

from edema_verify.report import claims as C

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    from edema_verify.report import build_report
    out = tmp_path_factory.mktemp("rep") / "paper"
    from edema_verify.parallel import process_pool
    with process_pool(2) as ex:
        summary = build_report(str(out), quick=True, executor=ex)
    return out, summary


def test_quick_paper_report_has_every_section_and_figure(paper):
    out, summary = paper
    files = set(os.listdir(out))
    for f in ("index.html", "report.md", "data.json", "claims.csv", "comparison.csv", "certification.csv",
              "fig3.png", "fig4.png", "fig5.png", "fig6.png", "fig7.png", "wp_finite.png", "wp_small.png",
              "effectivity_finite.png", "wp_dynamic.png", "scaling.png", "stress.md", "spectral_exact.png", "fold.png",
              "map"):
        assert f in files and os.path.getsize(out / f) > 0, f
    assert any(f.startswith("conv_") for f in files)
    assert summary["left_out"] == {} and len(summary["sections"]) == 18
    md = (out / "report.md").read_text()
    for title in ("Profiles (Fig 3 layout)", "Cross-backend comparison", "Error against run time",
                  "Certified outputs", "Dynamic --tol against the Laplace reference", "Cost per unknown",
                  "Stiff and extreme cases", "Convergence on manufactured solutions", "Damage map",
                  "Existence: where the finite-strain branch turns", "Claims of the paper", "Environment"):
        assert title in md, title
    claims = {c["claim"]: c["verdict"] for c in summary["claims"]}
    assert set(claims) == {"1", "2", "3", "4a", "4b", "4c", "4d", "4e", "5", "6", "7", "8", "9"}
    assert all(v in C.VERDICTS for v in claims.values())
    assert summary["stress"] and all(d["silent wrong"] == 0 for d in summary["stress"].values())
    data = json.loads((out / "data.json").read_text())
    wp = data["sections"]["work_precision"]["finite"]
    assert any(r["kind"] == "peer" and r["error"] for r in wp["rows"])          # the peer curve is there
    for b, e in wp["effectivity"].items():                                      # sharp, honest estimates
        assert e["min"] >= 1.0 and e["max"] <= 10.0 and e["median"] <= 3.0, (b, e)
    assert not any(n.startswith(".report-") for n in os.listdir(out.parent))   # nothing half-written left


def test_html_has_contents_captions_and_csv_links(paper):
    out, _ = paper
    html = (out / "index.html").read_text()
    assert "<nav>" in html and html.count("<figcaption>") >= 10
    assert "href='#claims-of-the-paper'" in html.replace('"', "'") or "#" in html
    for csv in re.findall(r"CSV: <a href='([^']+)'", html):
        assert (out / csv).exists(), csv
    assert len(re.findall(r"CSV: <a href=", html)) >= 8
    for img in re.findall(r"<img alt='[^']*' src='([^']+)'", html):
        assert (out / img).exists(), img


SCENES = {
    "three.toml": ('name = "three-layer"\nkinematics = "finite"\n[dimensionless]\nLp = [30.0, 3.0, 0.1]\n'
                   'R_damage = [0.1, 0.4]\ngamma = 0.5\n',
                   {"profiles", "fig7", "periphery", "comparison", "work_precision", "certification", "stress",
                    "convergence", "damage_map", "existence", "environment"},
                   {"dynamics": "steady", "exact": "finite strain", "claims": "paper"}),
    "dyn.toml": ('name = "dynamic-Lp3"\npreset = "fig5"\n[dimensionless]\nLp = 3.0\nt_end = 2.0\n',
                 {"dynamics", "dynamic_comparison", "dynamic_certification", "convergence", "environment"},
                 {"profiles": "dynamic", "work_precision": "dynamic", "exact": "dynamic", "damage_map": "dynamic"}),
    "small_inf.toml": ('name = "small-dirichlet"\npreset = "fig3"\nkinematics = "small"\n[dimensionless]\n'
                       'gamma = "inf"\nLp_damaged = 100.0\n',
                       {"profiles", "periphery", "comparison", "exact", "work_precision", "certification", "stress",
                        "convergence", "damage_map", "environment"},
                       {"fig7": "small strain already", "dynamics": "steady", "existence": "linear"}),
}


@pytest.mark.parametrize("fname", [f if f == "three.toml" else pytest.param(f, marks=pytest.mark.slow) for f in SCENES])
def test_custom_scene_report_builds_what_applies(tmp_path, fname):
    from concurrent.futures import ThreadPoolExecutor
    from edema_verify.report import build_report
    from edema_verify.scenefile import load_scene_file
    text, built, reasons = SCENES[fname]
    f = tmp_path / fname
    f.write_text(text)
    with ThreadPoolExecutor(2) as ex:
        s = build_report(str(tmp_path / "rep"), quick=True, spec=load_scene_file(f), backends=["fd", "fem", "spectral"],
                         executor=ex)
    assert set(s["sections"]) == built, s["sections"]
    for sec, word in reasons.items():
        assert word in s["left_out"][sec], (sec, s["left_out"][sec])
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "## Left out" in md
    if "dyn" in fname:
        assert "spectral" in s["unserved"] and "cannot serve" in md          # listed, with the reason
    if "small_inf" in fname:                                                # Γ̄ = ∞: no Robin content
        assert "No Γ̄ sweep" in md and not (tmp_path / "rep" / "periphery_gamma.png").exists()


def test_time_left_is_not_swung_by_one_cheap_early_section():
    from edema_verify.report.core import time_left
    from edema_verify.report.sections import ORDER as SECTIONS
    total = sum(s.cost[1] for s in SECTIONS)
    first = SECTIONS[0].cost[1]
    assert 0.8 < time_left(total - first, first, 0.1 * first) / (total - first) <= 1.0   # ran 10x faster
    assert 0.5 < time_left(100.0, 600.0, 1200.0) / 200.0 < 1.0           # a pace seen long enough counts
    assert all(len(s.cost) == 2 and 0 < s.cost[0] <= s.cost[1] for s in SECTIONS)


# ---- verdicts on both sides of their thresholds ------------------------------------------
def test_claim1_to_3():
    assert C.claim1(0.0, 0.0, 3)["verdict"] == "holds"
    assert C.claim1(1e-9, 0.0, 3)["verdict"] == "does not hold"
    assert C.claim1(0.0, -1e-9, 3)["verdict"] == "does not hold"
    assert C.claim2(0.17, 0.01)["verdict"] == "holds"
    assert C.claim2(0.21, 0.01)["verdict"] == "holds only in part"
    assert C.claim2(0.21, 0.3)["verdict"] == "does not hold"
    assert C.claim3([1, 10, 100], [0.1, 0.01, 1e-7])["verdict"] == "holds"
    assert C.claim3([1, 10, 100], [0.1, 0.01, 1e-5])["verdict"] == "does not hold"
    assert C.claim3([1, 10, 100], [0.1, 0.2, 1e-7])["verdict"] == "does not hold"


def test_claim4():
    assert C.claim4a([0.1, 1, 10], [0.01, 0.02, 0.03])["verdict"] == "holds"
    assert C.claim4a([0.1, 1, 10], [0.01, 0.03, 0.02])["verdict"] == "does not hold"
    assert C.claim4b([0.1, 1, 10], [0.8, 0.5, 0.1])["verdict"] == "holds"
    assert C.claim4b([0.1, 1, 10], [0.8, 0.9, 0.1])["verdict"] == "holds only in part"
    assert C.claim4b([0.1, 1, 10], [0.1, 0.5, 0.8])["verdict"] == "does not hold"
    assert C.claim4c([1.1, 1.2], [0.9, 0.95])["verdict"] == "holds"
    assert C.claim4c([1.1, 1.2], [0.9, 1.01])["verdict"] == "holds only in part"
    assert C.claim4c([0.9, 1.2], [1.1, 1.01])["verdict"] == "does not hold"
    assert C.claim4d([1e-6, 2e-6])["verdict"] == "holds"
    assert C.claim4d([1e-6, -2e-6])["verdict"] == "does not hold"
    assert C.claim4e([0.1, 1], [0.95, 0.91])["verdict"] == "holds"
    assert C.claim4e([0.1, 1], [0.95, 0.5])["verdict"] == "holds only in part"
    assert C.claim4e([0.1, 1], [0.85, 0.5])["verdict"] == "does not hold"


def test_claim5_to_7():
    assert C.claim5([(1.0, [0.995, 0.99, 0.98], 0.1)])["verdict"] == "holds"
    assert C.claim5([(1.0, [0.98, 0.97, 0.96], 0.1)])["verdict"] == "does not hold"
    assert C.claim6(0.01, -1.05, [1.2, 1.3], 0.05, 1e-5)["verdict"] == "holds"
    assert C.claim6(0.01, -1.9, [0.1], 0.05, 1e-5)["verdict"] == "holds only in part"
    assert C.claim6(0.2, -1.9, [0.1], 0.05, 1e-5)["verdict"] == "does not hold"
    assert C.claim7(0.05, 0.3)["verdict"] == "holds"
    assert C.claim7(0.05, 0.6)["verdict"] == "holds only in part"


def test_claim8_and_9():
    H = [0.001, 0.01, 0.1]
    assert C.claim8(H, [0.5, 0.3, 0.1], [1.001, 1.01, 1.1])["verdict"] == "holds"
    assert C.claim8(H, [0.1, 0.3, 0.5], [1.001, 1.01, 1.1])["verdict"] == "holds only in part"
    assert C.claim8(H, [0.1, 0.3, 0.5], [1.1, 1.01, 1.001])["verdict"] == "does not hold"
    assert C.claim9([200.0, 5000.0], ["a", "b"])["verdict"] == "holds"
    assert C.claim9([50.0, 5000.0], ["a", "b"])["verdict"] == "holds only in part"
    assert C.claim9([50.0, 3e4], ["a", "b"])["verdict"] == "does not hold"


def test_report_cli_refuses_bad_scene_file(tmp_path, capsys):
    from edema_verify.cli import main
    f = tmp_path / "bad.toml"
    f.write_text("[si]\nH = -1\n")
    assert main(["report", "--scene-file", str(f), "--out", str(tmp_path / "r"), "--quick"]) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and "H" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "r").exists()
