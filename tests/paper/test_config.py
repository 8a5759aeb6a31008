"""The paper-study file: every problem refused up front, naming the key."""

import pytest

from condyle.paper import PaperStudyError, load_paper_config, run_paper_study

from ._paper_study import write_study


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (
            lambda t: t.replace('name = "mini"', 'name = "mini"\nbogus = 1'),
            "unknown key 'bogus'",
        ),
        (
            lambda t: t.replace("[gait]", "[gaiiit]"),
            r"unknown key 'gaiiit' \(did you mean 'gait'\?\)",
        ),
        (lambda t: t.replace("[gait]", "[other]"), r"unknown key 'other'"),
        (
            lambda t: t.replace("levels = 3", "levels = -3"),
            r"\[oat\]: levels: must be an integer >= 2",
        ),
        (
            lambda t: t.replace('"lateral.theta_deg"]', '"lateral.theta_dg"]'),
            r"'lateral.theta_dg' is not a numeric model parameter \(did you mean "
            r"'lateral.theta_deg'\?\)",
        ),
        (lambda t: t.replace("levels = 3", "levels = 3 3"), "not valid TOML"),
        (
            lambda t: t.replace("levels = 3", "level = 3"),
            r"\[oat\]: unknown key 'level' \(did you mean 'levels'\?\)",
        ),
    ],
)
def test_malformed_study_files(tmp_path, edit, match):
    p = write_study(tmp_path)
    p.write_text(edit(p.read_text()))
    with pytest.raises(PaperStudyError, match=match):
        run_paper_study(p, output=tmp_path / "o", progress=False)


def test_missing_mesh_and_gait_file(tmp_path):
    with pytest.raises(
        PaperStudyError, match=r"bone file \(mesh or point cloud\) not found: .*nope\.ply"
    ):
        run_paper_study(
            write_study(tmp_path, femur=tmp_path / "nope.ply"),
            output=tmp_path / "o",
            progress=False,
        )
    with pytest.raises(PaperStudyError, match="gait data file not found"):
        run_paper_study(
            write_study(tmp_path, gait=tmp_path / "no.csv"),
            output=tmp_path / "o",
            progress=False,
        )
    with pytest.raises(PaperStudyError, match="study file not found"):
        run_paper_study(tmp_path / "absent.toml", progress=False)


def test_refused_before_any_work(tmp_path):
    # a bad [oat] level used to be found after 40 s of geometry and stance work
    p = write_study(tmp_path)
    p.write_text(p.read_text().replace("levels = 3", "levels = -3"))
    out = tmp_path / "o"
    with pytest.raises(PaperStudyError, match="levels"):
        run_paper_study(p, output=out, progress=False)
    assert not out.exists()


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (
            ("samples = 12", "samples = -1"),
            r"\[uncertainty\]: samples: must be an integer",
        ),
        (("flexion_deg = 11.459", "flexion_deg = 200"), r"flexion_deg: must be <= 170"),
        (
            ('"lateral.xc_mm" = 2.0 }', '"lateral.xc_mm" = 0 }'),
            r"parameters.lateral.xc_mm: must be > 0",
        ),
        (("[calibration]", "[calibration]\noutputs = ['rotation']"), "is not one of"),
        (
            ("[oat]", '[model]\n"ml_restraint.stifness_n_per_mm" = 3.0\n[oat]'),
            "stiffness",
        ),
        (("flexion_range_deg = [0, 40, 10]", "flexion_range_deg = [0, 40, -10]"), "step"),
        (('name = "mini"', 'name = "a/b"'), "plain non-empty string"),
    ],
)
def test_every_table_is_checked(tmp_path, edit, match):
    p = write_study(tmp_path)
    text = p.read_text()
    assert edit[0] in text
    p.write_text(text.replace(*edit))
    with pytest.raises(PaperStudyError, match=match):
        load_paper_config(p)


def test_config_defaults_and_paths(tmp_path):
    cfg = load_paper_config(write_study(tmp_path))
    assert cfg.name == "mini" and cfg.oat.levels == 3
    assert cfg.oat.delta_of("lateral.theta_deg") == 10.0
    assert cfg.oat.delta_of("lateral.xc_mm") == 2.5
    assert cfg.femur.is_file() and cfg.gait_file.is_file()
    assert cfg.calibration.half_widths == {"lateral.xc_mm": 2.0}
    assert cfg.calibration.outputs == ("internal_rotation_deg",)
    assert cfg.meniscus_flexion_deg == 11.459 and cfg.stance_end_pct == 61.58


def test_walking_table(tmp_path):
    p = write_study(tmp_path)
    text = p.read_text()
    assert load_paper_config(p).walking is None  # opt-in
    p.write_text(text + "\n[walking]\n")
    w = load_paper_config(p).walking
    assert (w.body_mass_kg, w.morris_trajectories) == (75.0, 8)
    p.write_text(text + "\n[walking]\nbody_mass_kg = 60\nmorris_trajectories = 0\n")
    w = load_paper_config(p).walking
    assert (w.body_mass_kg, w.morris_trajectories) == (60.0, 0)
    for bad, match in (
        ("body_mass_kg = 0.06", r"\[walking\].*body_mass_kg"),
        ("morris_trajectories = -1", r"\[walking\].*morris_trajectories"),
        ("body_weight = 700", r"unknown key 'body_weight'"),
    ):
        p.write_text(text + f"\n[walking]\n{bad}\n")
        with pytest.raises(PaperStudyError, match=match):
            load_paper_config(p)
