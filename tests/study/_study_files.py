"""Small study files the study tests share."""

import textwrap

from condyle._paths import repo_root

ROOT = repo_root()
MODEL = str(ROOT / "studies/models/knee_a.toml")


def write_study(tmp_path, body, name="s"):
    path = tmp_path / f"{name}.toml"
    path.write_text(textwrap.dedent(body).replace("MODEL", MODEL))
    return path


OAT = """
name = "oat"
seed = 3
[model]
file = "MODEL"
[flexion]
range_deg = [0, 30, 10]
[design]
kind = "oat"
[parameters]
"lateral.a_mm" = { levels = [25.0, 26.0] }
"medial.theta_deg" = { delta = 2.0, levels = 3 }
"""
