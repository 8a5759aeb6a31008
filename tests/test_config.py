"""The input-file toolkit: one error type, nearest-name suggestions, number checks."""

import math

import pytest

from condyle.config import (
    ConfigError,
    check_keys,
    integer,
    number,
    string,
    suggest,
    table,
)


def test_suggest_prefers_the_same_dotted_group():
    names = [
        "lateral.a_mm",
        "lateral.b_mm",
        "horns.medial_anterior.stiffness_x_n_per_mm",
        "horns.medial_anterior.stiffness_y_n_per_mm",
    ]
    assert suggest("lateral.a_mn", names) == " (did you mean 'lateral.a_mm'?)"
    assert suggest("levle", ["levels", "delta_mm"]) == " (did you mean 'levels'?)"
    assert suggest("zzzz", ["levels"]) == ""


def test_check_keys():
    check_keys({"a": 1}, {"a", "b"}, "f.toml: [t]")
    with pytest.raises(ConfigError) as e:
        check_keys({"levle": 1}, {"levels", "delta"}, "f.toml: [oat]")
    assert str(e.value) == (
        "f.toml: [oat]: unknown key 'levle' (did you mean 'levels'?); allowed: delta, levels"
    )
    with pytest.raises(ConfigError, match="f: missing key 'file'"):
        check_keys({}, {"file"}, "f", required=("file",))

    class Mine(ConfigError):
        pass

    with pytest.raises(Mine):
        check_keys({"x": 1}, set(), "f", error=Mine)


@pytest.mark.parametrize(
    ("value", "kw", "match"),
    [
        (True, {}, "expected a finite number, got True"),
        ("3", {}, "expected a finite number"),
        (math.nan, {}, "expected a finite number"),
        (math.inf, {}, "expected a finite number"),
        (0.0, {"low": 0, "low_open": True}, "must be > 0"),
        (-1, {"low": 0}, "must be >= 0"),
        (200, {"high": 170}, "must be <= 170"),
        (1.0, {"high": 1.0, "high_open": True}, "must be < 1"),
    ],
)
def test_number_refusals(value, kw, match):
    with pytest.raises(ConfigError, match=f"f: k: {match}"):
        number(value, "f", "k", **kw)


def test_number_integer_string_table_accept():
    assert number(3, "f") == 3.0 and isinstance(number(3, "f"), float)
    assert number(0.0, "f", low=0) == 0.0
    assert integer(4, "f", low=2, even=True) == 4
    for bad, match in (
        (3.0, "expected an integer"),
        (False, "expected an integer"),
        (1, "must be an integer >= 2"),
        (3, "must be an even integer"),
    ):
        with pytest.raises(ConfigError, match=match):
            integer(bad, "f", low=2, even=True)
    assert string("lhs", "f", choices=["lhs", "oat"]) == "lhs"
    with pytest.raises(
        ConfigError, match=r"'lhss' is not one of lhs, oat \(did you mean 'lhs'\?\)"
    ):
        string("lhss", "f", choices=["lhs", "oat"])
    with pytest.raises(ConfigError, match="non-empty string"):
        string("", "f")
    assert table({"a": 1}, "f") == {"a": 1}
    with pytest.raises(ConfigError, match="f must be a table"):
        table([1], "f")


def test_every_file_error_is_a_config_error():
    from condyle.limb.starting import LimbStudyError
    from condyle.paper import PaperStudyError
    from condyle.study import StudyError

    for cls in (StudyError, PaperStudyError, LimbStudyError):
        assert issubclass(cls, ConfigError) and issubclass(cls, ValueError)
