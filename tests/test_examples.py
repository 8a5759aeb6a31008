"""Every shipped example study runs through the command line (smoke tests)."""

import pytest

from condyle._paths import repo_root
from condyle.cli import main
from condyle.study import load_results

ROOT = repo_root()

EXAMPLES = sorted((ROOT / "studies/examples").glob("*.toml"))


@pytest.mark.parametrize("study", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs(study, tmp_path, capsys):
    out = tmp_path / study.stem
    assert main(["study", "run", str(study), "--out", str(out), "--quiet"]) == 0
    df = load_results(out)
    assert {
        "case_id",
        "flexion_deg",
        "internal_rotation_deg",
        "adduction_deg",
        "status",
        "case_status",
    } <= set(df.columns)
    assert any(c.startswith("param_") for c in df.columns)
    pngs = list((out / "figures").glob("*.png"))
    assert pngs and all(p.stat().st_size > 10_000 for p in pngs)
    assert main(["study", "status", str(out)]) == 0
    assert "remaining" in capsys.readouterr().out


def test_the_shipped_examples_are_found():
    # the examples are found from the repository, not the working directory: run from
    # elsewhere, the parametrised test above must not silently collect nothing
    assert {p.stem for p in EXAMPLES} >= {"oat_small", "lhs_small", "morris_small"}
