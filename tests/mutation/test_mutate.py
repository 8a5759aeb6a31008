"""The mutation runner's mutants: where they are, what they change, what they leave."""

from __future__ import annotations

import ast
import textwrap
from pathlib import Path

from tests.mutation.mutate import mutants_of, selection_mutants, selections

SOURCE = textwrap.dedent(
    '''
    """A docstring with a + and a < in it."""


    def f(x: int = 3, y=2.5):
        """f's docstring: 1 + 1."""
        if x < y and not x == 0:
            x += y * 2  # a comment with - in it
        z = -x ** 2
        s = "a - b"
        t = x // 4  # pragma: no mutate
        return x is None or z >= 1, s, t
    '''
)


def _mutants(tmp_path):
    p = tmp_path / "m.py"
    p.write_text(SOURCE)
    return mutants_of(p)


def test_each_operator_and_number_is_mutated_once(tmp_path):
    got = sorted(m.what for m in _mutants(tmp_path))
    assert got == sorted(
        [
            "< -> <=", "and -> or", "drop not", "== -> !=", "0 -> 1",
            "+= -> -=", "* -> /", "2 -> 3",
            "drop -", "** -> *", "2 -> 3",
            "is -> is not", "or -> and", ">= -> >", "1 -> 2",
            "2.5 -> 3.5", "3 -> 4",
        ]
    )  # fmt: skip


def test_mutants_change_only_their_token_and_always_parse(tmp_path):
    base = ast.dump(ast.parse(SOURCE))
    for m in _mutants(tmp_path):
        out = m.apply(SOURCE)
        assert ast.dump(ast.parse(out)) != base
        # the rest of the file is byte for byte the source
        assert out[: m.start] == SOURCE[: m.start]
        assert out[m.start + len(m.new) :] == SOURCE[m.end :]


def test_strings_docstrings_comments_and_pragma_lines_are_left_alone(tmp_path):
    for m in _mutants(tmp_path):
        line = SOURCE.splitlines()[m.line - 1]
        assert "pragma" not in line
        assert '"""' not in line
        assert '"a - b"' not in line
        # a comment's "-" is never the token replaced
        assert "#" not in SOURCE[m.start : m.end]


def test_every_selection_names_files_and_tests():
    root = Path(__file__).resolve().parents[2]
    for name, sel in selections().items():
        assert all(list(root.glob(m)) for m in sel["modules"]), name
        paths = [t.split("::")[0] for t in sel["tests"] if t.startswith("tests/")]
        assert paths and all((root / t).exists() for t in paths), name


def test_the_sample_is_reproducible():
    a, total = selection_mutants("calibration")
    b, _ = selection_mutants("calibration")
    assert [m.key for m in a] == [m.key for m in b]
    assert 0 < len(a) <= total
    assert len({m.key for m in a}) == len(a)
