"""Every reader fuzzed: mutated valid files (dropped and duplicated keys and lines, wrong
types, NaN and inf, huge and negative numbers, wrong units, truncation, other
encodings, binary junk) and hand-picked hostile cases. A reader either reads the file
or raises a ``ValueError`` (``ConfigError``, ``StudyError``...) or ``FileNotFoundError``
whose message names the file; never another exception, never a hang (each call is
bounded by an alarm), and a command never leaves a partly written output.

Examples per reader: ``CONDYLE_FUZZ_EXAMPLES`` (CI: 25; the long local profile in the
README: 2000). ``CONDYLE_FUZZ_REPORT=path`` appends each reader's counts (examples,
distinct messages, tracebacks, hangs) to a JSON-lines file.
"""

from __future__ import annotations

import json
import os
import re
import signal
import struct
import warnings
from pathlib import Path

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from condyle._paths import repo_root  # noqa: E402

ROOT = repo_root()
EXAMPLES = int(os.environ.get("CONDYLE_FUZZ_EXAMPLES", "25"))
TIMEOUT_S = 20
pytestmark = pytest.mark.filterwarnings("ignore::hypothesis.errors.HypothesisWarning")
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=os.environ.get("HYPOTHESIS_PROFILE", "ci") == "ci",
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)


class Hang(Exception):
    pass


def _alarm(signum, frame):
    raise Hang()


class Tally:
    """Counts per reader, for the fuzz report."""

    def __init__(self, name):
        self.name, self.examples, self.messages, self.bad = name, 0, set(), []

    def record(self) -> dict:
        return {
            "reader": self.name,
            "examples": self.examples,
            "distinct_messages": len(self.messages),
            "tracebacks": len([b for b in self.bad if b[0] == "traceback"]),
            "hangs": len([b for b in self.bad if b[0] == "hang"]),
        }


TALLIES: dict[str, Tally] = {}


@pytest.fixture(scope="module", autouse=True)
def _report():
    yield
    path = os.environ.get("CONDYLE_FUZZ_REPORT")
    if path:
        with open(path, "a") as f:
            for t in TALLIES.values():
                f.write(json.dumps(t.record()) + "\n")


def _call(module: str, func: str, *args):
    """``module.func(path, *args)``, imported when called."""

    def read(path):
        import importlib

        return getattr(importlib.import_module(module), func)(path, *args)

    return read


def check(name: str, reader, path: Path) -> None:
    """Run ``reader(path)`` under the module's contract (docstring)."""
    tally = TALLIES.setdefault(name, Tally(name))
    tally.examples += 1
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(TIMEOUT_S)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            reader(path)
        numeric = [w for w in caught if issubclass(w.category, RuntimeWarning)]
        if numeric:  # an overflow or invalid value: the reader let a bad number in
            tally.bad.append(("traceback", str(numeric[0].message)))
            raise AssertionError(f"{name}: numeric warning: {numeric[0].message}")
    except Hang:
        tally.bad.append(("hang", str(path)))
        raise AssertionError(f"{name}: no answer in {TIMEOUT_S} s") from None
    except (ValueError, FileNotFoundError) as exc:
        msg = str(exc)
        if path.name not in msg:
            tally.bad.append(("traceback", msg))
            raise AssertionError(
                f"{name}: the error does not name the file: {type(exc).__name__}: {msg}"
            ) from None
        tally.messages.add(
            re.sub(r"[-0-9.e]+", "#", msg.replace(str(path), "FILE"))[:120]
        )
    except Exception as exc:
        tally.bad.append(("traceback", repr(exc)))
        raise
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


# ------------------------------------------------------------------ mutations
NUMBERS = [
    "nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "-5",
    "0",
    "1e-320",
    "-0.0",
    "99999999999999999999999",
    '"text"',
    "[]",
    "{}",
    "true",
    '"12 mm"',
]


@st.composite
def text_mutation(draw, text: str) -> bytes:
    """One or a few mutations of a valid text file."""
    lines = text.splitlines()
    ops = draw(
        st.lists(
            st.sampled_from(
                [
                    "drop",
                    "dup",
                    "value",
                    "truncate",
                    "flip",
                    "junk",
                    "encoding",
                    "unit",
                    "swap",
                ]
            ),
            min_size=1,
            max_size=3,
        )
    )
    data = None
    for op in ops:
        if not lines:
            lines = [""]
        i = draw(st.integers(0, len(lines) - 1))
        if op == "drop":
            del lines[i]
        elif op == "dup":
            lines.insert(i, lines[i])
        elif op == "swap" and len(lines) > 1:
            j = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
        elif op == "value":
            nums = list(re.finditer(r"-?\d+\.?\d*(e-?\d+)?", lines[i]))
            if nums:
                m = nums[draw(st.integers(0, len(nums) - 1))]
                new = draw(st.sampled_from(NUMBERS))
                lines[i] = lines[i][: m.start()] + new + lines[i][m.end() :]
        elif op == "unit":
            lines[i] = re.sub(
                r"_mm\b", draw(st.sampled_from(["_m", "_cm", "_furlong", ""])), lines[i]
            )
        elif op == "truncate":
            body = "\n".join(lines)
            data = body[: draw(st.integers(0, max(0, len(body) - 1)))].encode()
        elif op == "flip":
            body = bytearray("\n".join(lines).encode())
            if body:
                k = draw(st.integers(0, len(body) - 1))
                body[k] = draw(st.integers(0, 255))
            data = bytes(body)
        elif op == "junk":
            data = draw(st.binary(min_size=1, max_size=400))
        elif op == "encoding":
            data = "\n".join(lines).encode(
                draw(st.sampled_from(["utf-16", "utf-32", "latin-1"]))
            )
    return data if data is not None else "\n".join(lines).encode()


def _seed_files(tmp_path_factory):
    """Valid files of every kind, written once."""
    d = tmp_path_factory.mktemp("seeds")
    rng = np.random.default_rng(0)
    t = np.linspace(0.2, 2.6, 80)
    pts = np.c_[26 * np.cos(t), 21 * np.sin(t)] + rng.normal(0, 0.1, (80, 2))
    np.savetxt(d / "points.csv", pts, delimiter=",", header="x_mm,y_mm", comments="")
    from condyle.io.opensim import kinematics_table, write_storage
    from condyle.model import load_model
    from condyle.solver import solve

    kin = solve(load_model(ROOT / "studies/models/knee_a.toml"), np.arange(0, 61, 10.0))
    write_storage(d / "motion.mot", kinematics_table(kin))
    kin.to_dataframe()[["flexion_deg", "internal_rotation_deg"]].to_csv(
        d / "target.csv", index=False
    )
    from condyle.anatomy import load_mesh

    m = load_mesh(ROOT / "meshes/mskt_kneeA_R_tibia_bone.ply")
    import trimesh

    tm = trimesh.Trimesh(
        m.vertices_mm[:400], m.faces[(m.faces < 400).all(axis=1)][:600], process=False
    )
    tm.export(d / "mesh.ply", encoding="ascii")
    tm.export(d / "mesh.stl", file_type="stl_ascii")
    tm.export(d / "mesh.obj")
    from condyle.io.vtp import write_vtp

    write_vtp(d / "mesh.vtp", tm.vertices / 1000.0, tm.faces, encoding="ascii")
    np.savetxt(d / "cloud.xyz", m.vertices_mm[::4], fmt="%.4f")
    np.savetxt(
        d / "cloud.csv",
        m.vertices_mm[::4],
        fmt="%.4f",
        delimiter=",",
        header="x_mm,y_mm,z_mm",
        comments="",
    )
    trimesh.PointCloud(m.vertices_mm[::4]).export(d / "cloud.ply", encoding="ascii")
    from condyle.anatomy import extract_knee

    extract_knee(
        ROOT / "meshes/mskt_kneeA_R_femur_bone.ply",
        ROOT / "meshes/mskt_kneeA_R_tibia_bone.ply",
    ).to_json(d / "geometry.json")
    return d


@pytest.fixture(scope="module")
def seeds(tmp_path_factory):
    return _seed_files(tmp_path_factory)


def _text(rel: str):
    return lambda: (ROOT / rel).read_text()


def _study_text():
    return (
        (ROOT / "studies/examples/oat_small.toml")
        .read_text()
        .replace("../models/knee_a.toml", str(ROOT / "studies/models/knee_a.toml"))
    )


def _paper_text():
    import tempfile

    from tests.paper._paper_study import write_study

    return write_study(Path(tempfile.mkdtemp())).read_text()


READERS = {
    # name: (seed text or file, suffix, reader)
    "study TOML": (_study_text, ".toml", _call("condyle.study", "load_study")),
    "model TOML": (
        _text("studies/models/knee_a.toml"),
        ".toml",
        _call("condyle.model", "load_model"),
    ),
    "ligament model TOML": (
        _text("studies/models/lenhart2015.toml"),
        ".toml",
        _call("condyle.model", "load_model"),
    ),
    "paper study TOML": (
        _paper_text,
        ".toml",
        _call("condyle.paper.config", "load_paper_config"),
    ),
    "starting-motion TOML": (
        _text("studies/starting_motion.toml"),
        ".toml",
        _call("condyle.limb.starting_file", "load_starting_motion"),
    ),
    "squat TOML": (
        _text("studies/squat.toml"),
        ".toml",
        _call("condyle.limb.squat", "load_squat"),
    ),
}
FILE_READERS = {
    "points CSV": ("points.csv", _call("condyle.io", "read_points_csv")),
    "calibration target CSV": (
        "target.csv",
        lambda p: _call("condyle.calibration", "read_target")(str(p)),
    ),
    "storage .mot": (
        "motion.mot",
        _call("condyle.io.opensim", "read_flexion_column", "knee_flexion"),
    ),
    "mesh PLY": ("mesh.ply", _call("condyle.anatomy", "load_mesh")),
    "mesh STL": ("mesh.stl", _call("condyle.anatomy", "load_mesh")),
    "mesh OBJ": ("mesh.obj", _call("condyle.anatomy", "load_mesh")),
    "mesh VTP": ("mesh.vtp", _call("condyle.anatomy", "load_mesh")),
    "point cloud XYZ": ("cloud.xyz", _call("condyle.anatomy", "load_bone")),
    "point cloud CSV": ("cloud.csv", _call("condyle.anatomy", "load_bone")),
    "point cloud PLY": ("cloud.ply", _call("condyle.anatomy", "load_bone")),
    "knee geometry JSON": (
        "geometry.json",
        _call("condyle.anatomy", "load_knee_geometry"),
    ),
}


@pytest.mark.parametrize("name", sorted(READERS))
def test_toml_readers(name, tmp_path_factory):
    seed_fn, suffix, reader = READERS[name]
    text = seed_fn()
    d = tmp_path_factory.mktemp("fuzz")
    counter = {"n": 0}

    @FUZZ
    @given(data=text_mutation(text))
    def run(data):
        counter["n"] += 1
        p = d / f"case{counter['n']}{suffix}"
        p.write_bytes(data)
        check(name, reader, p)

    run()


@pytest.mark.parametrize("name", sorted(FILE_READERS))
def test_file_readers(name, seeds, tmp_path_factory):
    fname, reader = FILE_READERS[name]
    src = seeds / fname
    d = tmp_path_factory.mktemp("fuzz")
    counter = {"n": 0}
    try:
        text = src.read_text()
    except UnicodeDecodeError:  # pragma: no cover - the seeds are text
        text = src.read_bytes().decode("latin-1")

    @FUZZ
    @given(data=text_mutation(text))
    def run(data):
        counter["n"] += 1
        p = d / f"case{counter['n']}{src.suffix}"
        p.write_bytes(data)
        check(name, reader, p)

    run()


# ------------------------------------------------------------------ hostile cases
def test_a_mesh_of_a_million_zero_area_faces(tmp_path):
    from condyle.anatomy import load_mesh

    n = 1_000_000
    p = tmp_path / "zero.stl"
    with p.open("wb") as f:
        f.write(b"\0" * 80 + struct.pack("<I", n))
        rec = struct.pack("<12fH", *([0.0] * 12), 0)
        f.write(rec * n)
    check("hostile: zero-area STL", lambda q: load_mesh(q), p)


def test_a_2gb_header_claim(tmp_path):
    from condyle.anatomy import load_mesh

    p = tmp_path / "claim.ply"
    p.write_bytes(
        b"ply\nformat binary_little_endian 1.0\nelement vertex 2000000000\n"
        b"property float x\nproperty float y\nproperty float z\nend_header\n"
        + b"\0"
        * 1200
    )
    check("hostile: 2 GB PLY claim", lambda q: load_mesh(q), p)
    v = tmp_path / "claim.vtp"
    v.write_text(
        '<?xml version="1.0"?><VTKFile type="PolyData"><PolyData><Piece '
        'NumberOfPoints="2000000000" NumberOfPolys="1"><Points><DataArray '
        'type="Float32" NumberOfComponents="3" format="ascii">0 0 0</DataArray>'
        "</Points></Piece></PolyData></VTKFile>"
    )
    check("hostile: 2 GB VTP claim", lambda q: load_mesh(q), v)
    m = tmp_path / "claim.mot"
    m.write_text(
        "x\nversion=1\nnRows=2000000000\nnColumns=2\ninDegrees=yes\nendheader\n"
        "time\tknee_flexion\n0\t1\n"
    )
    from condyle.io.opensim import read_flexion_column

    check("hostile: 2 GB .mot claim", lambda q: read_flexion_column(q, "knee_flexion"), m)


def test_a_command_leaves_no_partial_output(tmp_path, seeds):
    """A malformed input fails the command before anything is written."""
    from condyle.cli import main

    bad = tmp_path / "bad.toml"
    bad.write_text(_study_text().replace("levels = 3", 'levels = "three"'))
    out = tmp_path / "out"
    assert (
        main(["study", "run", str(bad), "--out", str(out), "--quiet", "--no-plot"]) == 1
    )
    assert not out.exists()
    broken = tmp_path / "b.ply"
    broken.write_bytes((seeds / "mesh.ply").read_bytes()[:300])
    assert (
        main(["extract", str(broken), str(broken), "--out", str(tmp_path / "k.json")])
        == 1
    )
    assert not (tmp_path / "k.json").exists()
