"""condyle examples: the list, copies that run from anywhere, and every shipped example
study run through the command line."""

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


def test_list_names_every_shipped_study_and_model(capsys):
    assert main(["examples"]) == 0
    out = capsys.readouterr().out
    for p in EXAMPLES:
        assert f"  {p.stem} " in out
    for p in sorted((ROOT / "studies/models").glob("*.toml")):
        assert f"  {p.stem} " in out


def test_a_copy_runs_from_another_folder_and_is_never_overwritten(tmp_path, capsys):
    dest = tmp_path / "elsewhere" / "mine.toml"
    assert main(["examples", "copy", "oat_small", "--to", str(dest)]) == 0
    text = dest.read_text()
    # the shipped model path is now absolute, so the copy finds it from here
    assert f'"{(ROOT / "studies/models/knee_a.toml").as_posix()}"' in text
    dest.write_text(text.replace("oat_small", "mine"))  # the user's edit
    assert main(["examples", "copy", "oat_small", "--to", str(dest)]) == 1
    assert "exists: not overwritten (--force replaces it)" in capsys.readouterr().err
    assert "mine" in dest.read_text()
    assert main(["examples", "copy", "oat_small", "--to", str(dest), "--force"]) == 0
    assert dest.read_text() == text
    assert main(["examples", "copy", "nosuch", "--to", str(tmp_path)]) == 1
    assert "no shipped study or model named 'nosuch'" in capsys.readouterr().err
