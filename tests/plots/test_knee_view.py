"""The pictures of a solved knee: the static figure (shaded bones) and the interactive
3-D view, the latter opened in a real browser (headless Chromium driven by Playwright,
with the system's browser): it must load offline with no console error and no request
leaving the machine, draw something, and move the tibia when the slider moves.

The browser tests skip where Chromium or Playwright is missing, except under
``CONDYLE_REQUIRE_BROWSER=1`` (set by ``.ci/run``, which installs both), where a missing
browser fails."""

from __future__ import annotations

import io
import json
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from condyle.plots.knee3d import (
    cluster_mesh,
    knee_view_data,
    plot_solved_knee,
    smooth_mesh,
    write_knee_html,
)

CHROMIUM = os.environ.get("CONDYLE_CHROMIUM", "/usr/bin/chromium")
# as on a closed network: no background requests of the browser's own
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
]
LOCAL = ("file:", "blob:", "data:", "about:")


@pytest.fixture(scope="module")
def lenhart():
    from condyle._paths import repo_root
    from condyle.anatomy.lenhart_model import build_lenhart_model
    from condyle.anatomy.mesh import load_mesh
    from condyle.model import JointLoad
    from condyle.solver import solve

    model = build_lenhart_model(load=JointLoad.compressive(700.0))
    d = repo_root() / "meshes"
    fm = load_mesh(d / "jam_lenhart2015_R_femur_subchondral.ply")
    tm = load_mesh(d / "jam_lenhart2015_R_tibia_bone.ply")
    kin = solve(model, np.arange(0.0, 91.0, 15.0))
    assert kin.converged.all()
    return model, kin, (fm.vertices_mm, fm.faces), (tm.vertices_mm, tm.faces)


def test_smoothing_keeps_size_and_takes_out_steps(rng):
    """Taubin smoothing of a rough sphere (radii scattered by 0.5 mm, as grid steps
    are): the radius stays within 2% (no shrinkage) and the radii's scatter falls by
    more than half."""
    import trimesh

    s = trimesh.creation.icosphere(subdivisions=4, radius=20.0)
    v = s.vertices * (1.0 + rng.normal(0.0, 0.5 / 20.0, (len(s.vertices), 1)))
    r0 = np.linalg.norm(v, axis=1)
    r1 = np.linalg.norm(smooth_mesh(v, s.faces), axis=1)
    assert abs(r1.mean() - 20.0) < 0.02 * 20.0
    assert r1.std() < 0.5 * r0.std()


def test_view_data_holds_the_solved_poses(lenhart):
    """The embedded JSON: one pose per solved frame (up to 25), each tibia matrix the
    solved pose, the ligaments with their forces, both condyle ellipsoids."""
    from condyle.solver.solve import pose_from_kinematics

    model, kin, femur, tibia = lenhart
    d = knee_view_data(model, kin, femur, tibia)
    assert [p["flexion_deg"] for p in d["poses"]] == list(kin.flexion_deg)
    for i, p in enumerate(d["poses"]):
        r, t = pose_from_kinematics(kin, i)
        m = np.asarray(p["matrix"]).reshape(4, 4).T
        np.testing.assert_allclose(m[:3, :3], r, atol=1e-6)
        np.testing.assert_allclose(m[:3, 3], t, atol=1e-6)
        assert len(p["ligaments"]) == len(model.ligaments) == len(p["forces_n"])
        np.testing.assert_allclose(p["forces_n"], kin.ligament_forces_n[i], atol=1e-3)
    assert [c["axes_mm"][0] for c in d["condyles"]] == [
        model.medial.a_mm,
        model.lateral.a_mm,
    ]
    assert d["fmax_n"] == pytest.approx(float(np.max(kin.ligament_forces_n)))


def test_html_is_self_contained(lenhart, tmp_path):
    """No script, style or link in the page refers to anything outside it; three.js's
    MIT notice is in the file."""
    model, kin, femur, tibia = lenhart
    page = write_knee_html(model, kin, femur, tibia, tmp_path / "k.html").read_text()
    assert not re.search(r"""<(script|link|img|iframe)[^>]+(src|href)=""", page)
    assert not re.search(r"""(import|from)\s*\(?\s*["']https?:""", page)
    assert "Permission is hereby granted, free of charge" in page
    assert "Copyright © 2010-2023 three.js authors" in page
    data = re.search(
        r'<script type="application/json" id="knee">(.*?)</script>', page, re.S
    )
    assert json.loads(data.group(1))["poses"]


def test_no_converged_frame_is_refused(lenhart, tmp_path):
    import dataclasses

    model, kin, femur, tibia = lenhart
    bad = dataclasses.replace(kin, converged=np.zeros_like(kin.converged))
    with pytest.raises(ValueError, match="no converged frame"):
        write_knee_html(model, bad, femur, tibia, tmp_path / "k.html")


def test_static_figure_draws_shaded_bones(lenhart):
    """The figure draws the bones as polygons (not points): one polygon collection per
    panel, holding both reduced meshes' triangles."""
    from matplotlib.collections import PolyCollection

    model, kin, femur, tibia = lenhart
    fig = plot_solved_knee(model, kin, femur, tibia, angles_deg=(0.0, 90.0))
    try:
        cols = [
            c
            for ax in fig.axes
            for c in ax.collections
            if isinstance(c, PolyCollection) and type(c) is PolyCollection
        ]
        assert len(cols) == 4
        nf = len(cluster_mesh(*femur, cell_mm=3.0)[1])
        nt = len(cluster_mesh(*tibia, cell_mm=3.0)[1])
        assert all(len(c.get_paths()) == nf + nt for c in cols)
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)


# ------------------------------------------------------------------- in the browser
def _browser():
    need = os.environ.get("CONDYLE_REQUIRE_BROWSER") == "1"
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        if need:
            pytest.fail("CONDYLE_REQUIRE_BROWSER=1 but Playwright is not installed")
        pytest.skip("Playwright is not installed")
    if not shutil.which(CHROMIUM):
        if need:
            pytest.fail(f"CONDYLE_REQUIRE_BROWSER=1 but {CHROMIUM} is missing")
        pytest.skip(f"no Chromium at {CHROMIUM}")
    return sync_playwright


def _pixels(png: bytes) -> np.ndarray:
    import matplotlib.image as mpimg

    return mpimg.imread(io.BytesIO(png), format="png")[..., :3]


def _open(path: Path, page_calls):
    """Open ``path`` in headless Chromium; ``page_calls(page)`` does the checks. Every
    request not to the page itself (file:, blob:, data:) is aborted and counted."""
    sync_playwright = _browser()
    logs, outside, local = [], [], []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            page = browser.new_page(viewport={"width": 800, "height": 600})
            page.on("console", lambda m: logs.append((m.type, m.text)))
            page.on("pageerror", lambda e: logs.append(("pageerror", str(e))))

            def route(r):
                if r.request.url.startswith(LOCAL):
                    local.append(r.request.url)
                    r.continue_()
                else:
                    outside.append(r.request.url)
                    r.abort()

            page.route("**/*", route)
            page.goto(path.as_uri())
            page.wait_for_function("document.body.dataset.pose === '0'", timeout=60000)
            result = page_calls(page)
        finally:
            browser.close()
    return result, logs, outside, local


def _slider_shots(page):
    canvas = page.locator("canvas")
    first = canvas.screenshot()
    deg0 = page.inner_text("#deg")
    last = page.evaluate("window.condyleView.count") - 1
    page.eval_on_selector(
        "#slider", f"e => {{ e.value = {last}; e.dispatchEvent(new Event('input')); }}"
    )
    page.wait_for_function(f"document.body.dataset.pose === '{last}'")
    second = canvas.screenshot()
    return first, second, deg0, page.inner_text("#deg")


@pytest.mark.slow
@pytest.mark.parametrize("tibia_as", ["mesh", "cloud"])
def test_view_in_headless_chromium(lenhart, tmp_path, tibia_as, record_property):
    """Load, offline, with no console error and no outside request; the canvas is not
    blank; the slider moves the tibia (the two screenshots differ where the tibia is)
    and the shown flexion. The point-cloud case draws the tibia as points."""
    model, kin, femur, tibia = lenhart
    if tibia_as == "cloud":
        tibia = (tibia[0][::3], None)
    path = write_knee_html(model, kin, femur, tibia, tmp_path / "knee.html")
    record_property("html_bytes", path.stat().st_size)
    (a, b, deg0, deg1), logs, outside, local = _open(path, _slider_shots)
    errors = [m for m in logs if m[0] in ("error", "pageerror")]
    assert not errors, errors
    assert not outside, outside
    assert local and all(u.startswith(LOCAL) for u in local)
    assert (deg0, deg1) == (f"{kin.flexion_deg[0]:.1f}", f"{kin.flexion_deg[-1]:.1f}")
    pa, pb = _pixels(a), _pixels(b)
    assert pa.shape == pb.shape and pa.shape[0] >= 500
    drawn = (pa < 0.95).any(axis=2)
    assert drawn.mean() > 0.05, "the canvas is (nearly) blank"
    assert len(np.unique((pa * 255).astype(np.uint8).reshape(-1, 3), axis=0)) > 100
    changed = (np.abs(pa - pb) > 0.1).any(axis=2).mean()
    record_property("pixels_changed_by_slider", round(float(changed), 4))
    assert changed > 0.02, f"the slider changed only {changed:.2%} of the pixels"
