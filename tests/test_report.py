import os

import pytest

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")


def test_quick_report_has_every_section_and_figure(tmp_path):
    from concurrent.futures import ThreadPoolExecutor
    from edema_verify.report import build_report
    out = tmp_path / "rep"
    with ThreadPoolExecutor(2) as ex:      # any Executor works
        summary = build_report(str(out), quick=True, executor=ex)
    files = set(os.listdir(out))
    for f in ("index.html", "report.md", "data.json", "claims.csv", "comparison.csv",
              "fig3.png", "fig4.png", "fig5.png", "fig6.png", "fig7.png", "wp_finite.png", "wp_small.png",
              "wp_dynamic.png", "stress.md", "spectral_exact.png"):
        assert f in files and os.path.getsize(out / f) > 0, f
    assert any(f.startswith("conv_") for f in files)
    md = (out / "report.md").read_text()
    for section in ("## 1. Paper figures", "## 2. Cross-backend comparison", "## 3. Error against run time",
                    "## 4. Stiff and extreme sweep", "Integrator tolerance on a fixed grid", "## 5. Convergence on manufactured solutions",
                    "## 6. Claims of the paper", "## 7. Environment"):
        assert section in md
    claims = {c["claim"]: c["verdict"] for c in summary["claims"]}
    assert set(claims) >= {"1", "2", "3", "4a", "4b", "4c", "4d", "4e", "5", "6", "7"}
    assert all(v in ("holds", "does not hold", "holds only in part", "not evaluated") for v in claims.values())
    assert summary["stress"] and all(d["silent wrong"] == 0 for d in summary["stress"].values())
    assert sum(d["verified"] for d in summary["stress"].values()) > 0
    assert "fem" in {r["a"] for r in summary_rows(out)} | {r["b"] for r in summary_rows(out)}
    assert not any(n.startswith(".report-") for n in os.listdir(tmp_path))   # nothing half-written left


def summary_rows(out):
    import json
    return [r for r in json.loads((out / "data.json").read_text())["comparison"] if "fig5" in r["scene"]]


def test_report_cli_exit_code(tmp_path, capsys):
    from edema_verify.cli import main
    assert main(["solve", "--scene", "fig3", "--backend", "fd", "--n", "50", "--json"]) == 0
    capsys.readouterr()
