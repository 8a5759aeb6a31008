"""Study files: validated, resolved, every problem named before anything runs."""

import numpy as np
import pandas as pd
import pytest

from condyle.study import (
    StudyError,
    load_study,
)

from ._study_files import MODEL, OAT, write_study


def test_flexion_from_csv_and_opensim(tmp_path):
    csv = tmp_path / "gait.csv"
    pd.DataFrame({"time": [0.0, 0.1, 0.2], "knee_flex": [2.0, 10.0, 15.0]}).to_csv(
        csv, index=False
    )
    body = OAT.replace(
        "range_deg = [0, 30, 10]",
        f'file = "{csv}"\ncolumn = "knee_flex"\ntime_column = "time"',
    )
    spec = load_study(write_study(tmp_path, body))
    assert list(spec.flexion_deg) == [2.0, 10.0, 15.0] and list(spec.time_s) == [
        0,
        0.1,
        0.2,
    ]
    mot = tmp_path / "walk.mot"
    mot.write_text(
        "Coordinates\nversion=1\nnRows=3\nnColumns=2\ninDegrees=no\nendheader\n"
        "time\tknee_angle_r\n0.0\t0.0\n0.1\t0.2\n0.2\t0.4\n"
    )
    body = OAT.replace(
        "range_deg = [0, 30, 10]", f'file = "{mot}"\ncolumn = "knee_angle_r"'
    )
    spec = load_study(write_study(tmp_path, body))
    assert spec.flexion_deg == pytest.approx(np.degrees([0.0, 0.2, 0.4]))


@pytest.mark.parametrize(
    "change,match",
    [
        (('kind = "oat"', 'kind = "oatt"'), r"\[design\] kind: unknown design 'oatt'"),
        (
            ('"lateral.a_mm"', '"lateral.d_mm"'),
            r"\[parameters\] 'lateral.d_mm': not a numeric",
        ),
        (
            ("range_deg = [0, 30, 10]", "range_deg = [0, 30]"),
            r"range_deg: expected \[start",
        ),
        (("seed = 3", "seed = -1"), "seed: must be an integer >= 0"),
        (
            ('file = "MODEL"', 'file = "nope.toml"'),
            r"\[model\] file: model file not found",
        ),
        (("[flexion]", "[flexionn]"), r"unknown key 'flexionn' \(did you mean 'flexion'"),
        (
            ('"lateral.a_mm" = { levels = [25.0, 26.0] }', '"lateral.a_mm" = 3'),
            "expected a table",
        ),
        (('kind = "oat"', 'kind = "lhs"'), r"\[design\] n: design 'lhs' needs n"),
    ],
)
def test_malformed_study_files(tmp_path, change, match):
    body = OAT.replace(*change)
    with pytest.raises(StudyError, match=match):
        load_study(write_study(tmp_path, body))


def test_malformed_toml_and_missing_file(tmp_path):
    with pytest.raises(StudyError, match="study file not found"):
        load_study(tmp_path / "none.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = [\n")
    with pytest.raises(StudyError, match="not valid TOML"):
        load_study(bad)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (
            ("[parameters]", "[report]\nbogus = 1\n[parameters]"),
            r"\[report\]: unknown key",
        ),
        (
            ("[parameters]", '[report]\nmeniscus_flexion_deg = "x"\n[parameters]'),
            "meniscus_flexion_deg: expected a finite number",
        ),
        (
            ('"lateral.a_mm" = {', '"lateral.a_mn" = {'),
            r"'lateral.a_mn'.*not a numeric model parameter \(did you mean 'lateral.a_mm'\?\)",
        ),
        (
            ('kind = "oat"', 'kind = "lhss"\nn = 3'),
            r"unknown design 'lhss' \(did you mean 'lhs'\?\)",
        ),
        (
            ('kind = "oat"', 'kind = "oat"\nn = 3'),
            r"unknown key 'n'; allowed: \(none\)|unknown key 'n'",
        ),
        (
            ("[flexion]", "[run]\nbatch = 3\n[flexion]"),
            r"unknown key 'batch' \(did you mean 'batch_size'\?\)",
        ),
    ],
)
def test_every_table_is_checked_with_suggestions(tmp_path, change, match):
    body = OAT.replace(*change)
    assert body != OAT
    with pytest.raises(StudyError, match=match):
        load_study(write_study(tmp_path, body))


def test_study_on_a_model_in_memory(tmp_path):
    import tomllib

    from condyle.model import load_model
    from condyle.study import study_from_dict

    d = tomllib.loads(OAT.replace("MODEL", MODEL))
    model = load_model(MODEL)
    d_no_model = {k: v for k, v in d.items() if k != "model"}
    spec = study_from_dict(d_no_model, model=model)
    assert spec.base_model == model and spec.model_source == {"in_memory": model.name}
    assert spec.study_hash() == study_from_dict(d_no_model, model=model).study_hash()
    with pytest.raises(StudyError, match="given in memory; drop \\[model\\]"):
        study_from_dict(d, model=model)
    with pytest.raises(StudyError, match="missing key 'model'"):
        study_from_dict(d_no_model)
