"""Pictures of a solved knee: the bones in their solved poses, as users check a model.

:func:`plot_solved_knee` draws, for a few flexion angles, the femur (fixed) and the
tibia (moved to the solved pose) seen from the front and from the side, in the femoral
frame, with the fitted condyle ellipses, the contact points (horn points in the paper
mode, the sliding contacts in the ligament mode) and the ligament bundles as lines
coloured by their force. :func:`write_knee_html` writes the same as an interactive 3-D
view (three.js, loaded from its CDN; a slider steps through the poses).

The meshes are reduced for drawing by vertex clustering on a grid
(:func:`cluster_mesh`): the shape is kept to about the grid size, which is all a
sanity check needs.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from condyle._typing import FloatArray

__all__ = ["cluster_mesh", "knee_poses", "plot_solved_knee", "write_knee_html"]

ANGLES_DEG = (0.0, 30.0, 60.0, 90.0, 120.0)


def cluster_mesh(vertices: FloatArray, faces: np.ndarray | None, cell_mm: float = 2.0):
    """Vertex clustering: vertices snapped to the mean of their ``cell_mm`` grid cell,
    faces that collapse dropped. Returns (vertices, faces); a point cloud (``faces``
    None) gives its thinned points and no faces."""
    v = np.asarray(vertices, float)
    key = np.floor(v / cell_mm).astype(np.int64)
    _, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    n = inv.max() + 1
    cnt = np.bincount(inv, minlength=n).astype(float)
    out = np.column_stack(
        [np.bincount(inv, weights=v[:, i], minlength=n) for i in range(3)]
    )
    out /= cnt[:, None]
    if faces is None:
        return out, np.empty((0, 3), np.int64)
    f = inv[np.asarray(faces)]
    ok = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
    f = np.unique(np.sort(f[ok], axis=1), axis=0)
    return out, f


def knee_poses(model, kin, angles_deg=ANGLES_DEG) -> list[dict]:
    """Per requested angle (nearest solved frame): rotation, translation, contact
    points and ligament ends (femoral frame) and forces."""
    from condyle.solver.sliding import ligament_layout
    from condyle.solver.solve import pose_from_kinematics

    mz = np.array([1.0, 1.0, -1.0 if model.side == "left" else 1.0])
    lay = ligament_layout(model) if model.ligaments else None
    out = []
    for a in angles_deg:
        i = int(np.argmin(np.abs(np.asarray(kin.flexion_deg) - a)))
        if not kin.converged[i]:
            continue
        r, t = pose_from_kinematics(kin, i)
        pts = np.asarray(kin.contact_points_mm[i], float).reshape(-1, 3)
        pose = {
            "flexion_deg": float(kin.flexion_deg[i]),
            "rotation": r,
            "translation_mm": np.asarray(t, float),
            "contacts_mm": pts @ r.T + t,
            "contact_forces_n": np.asarray(kin.contact_forces_n[i], float).reshape(-1),
        }
        if lay is not None:
            fem = lay["femur"] * mz
            tib = (lay["tibia"] * mz) @ r.T + t
            if kin.ligament_forces_n is not None:
                f = np.asarray(kin.ligament_forces_n[i], float)
            else:
                f = np.zeros(len(fem))
            pose["ligaments"] = (fem, tib, f)
        out.append(pose)
    return out


def _ellipse_points(c, n: int = 200) -> FloatArray:
    th = math.radians(c.theta_deg)
    s = np.linspace(0.0, 2.0 * np.pi, n)
    x = c.xc_mm + c.a_mm * np.cos(s) * math.cos(th) - c.b_mm * np.sin(s) * math.sin(th)
    y = c.yc_mm + c.a_mm * np.cos(s) * math.sin(th) + c.b_mm * np.sin(s) * math.cos(th)
    return np.column_stack([x, y, np.full(n, c.z_mm)])


def plot_solved_knee(model, kin, femur, tibia, *, angles_deg=ANGLES_DEG, title=None):
    """The figure (2 rows: front, side; one column per angle). ``femur`` and ``tibia``
    are (vertices, faces) in the femoral and tibial frames (mm)."""
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    poses = knee_poses(model, kin, angles_deg)
    fv, _ = cluster_mesh(*femur, cell_mm=2.5)
    tv, _ = cluster_mesh(*tibia, cell_mm=2.5)
    fmax = max(
        (float(p["ligaments"][2].max()) for p in poses if "ligaments" in p), default=0.0
    )
    norm = plt.Normalize(0.0, max(fmax, 1.0))
    cmap = plt.get_cmap("plasma")
    n = max(len(poses), 1)
    fig, axes = plt.subplots(
        2, n, figsize=(2.6 * n + 1.2, 6.0), squeeze=False, sharex="row", sharey=True
    )
    fig.subplots_adjust(
        left=0.06, right=0.88, bottom=0.08, top=0.9, wspace=0.08, hspace=0.25
    )
    views = (("front", 2, 1, "z (mm)"), ("side", 0, 1, "x anterior (mm)"))
    for j, p in enumerate(poses):
        tib = tv @ p["rotation"].T + p["translation_mm"]
        for i, (name, h, v, xl) in enumerate(views):
            ax = axes[i, j]
            ax.scatter(fv[:, h], fv[:, v], s=0.5, c="0.55", alpha=0.4, lw=0)
            ax.scatter(tib[:, h], tib[:, v], s=0.5, c="#6b8fb3", alpha=0.4, lw=0)
            for c in (model.medial, model.lateral):
                e = _ellipse_points(c)
                ax.plot(e[:, h], e[:, v], "-", color="#c0392b", lw=1.0)
            if "ligaments" in p:
                fem, tb, f = p["ligaments"]
                seg = np.stack([fem[:, [h, v]], tb[:, [h, v]]], axis=1)
                lc = LineCollection(
                    seg, colors=cmap(norm(f)), linewidths=0.6 + 1.6 * norm(f)
                )
                ax.add_collection(lc)
            live = p["contact_forces_n"] > 0
            cp = p["contacts_mm"]
            ax.scatter(cp[live, h], cp[live, v], s=18, c="k", marker="o", zorder=5)
            ax.set_aspect("equal")
            ax.set_xlim(-60, 60)
            ax.set_ylim(-80, 40)
            ax.set_xticks([-40, 0, 40])
            ax.set_yticks([-60, -20, 20])
            ax.tick_params(labelsize=6)
            if j == 0:
                ax.set_ylabel(f"{name}: y proximal (mm)", fontsize=7)
            ax.set_xlabel(xl, fontsize=7)
            if i == 0:
                ax.set_title(f"{p['flexion_deg']:g} deg", fontsize=9)
    if fmax > 0:
        sm = plt.cm.ScalarMappable(norm=norm, cmap=cmap)
        cax = fig.add_axes([0.9, 0.25, 0.015, 0.5])
        fig.colorbar(sm, cax=cax, label="ligament force (N)")
    fig.suptitle(title or f"{model.name}: solved poses (femoral frame)", fontsize=10)
    return fig


_HTML = """<!doctype html>
<html><head><meta charset="utf-8"><title>%(title)s</title>
<style>body{margin:0;font-family:sans-serif}#ui{position:absolute;top:8px;left:8px;
background:#fffc;padding:6px}</style></head><body>
<div id="ui"><b>%(title)s</b><br>flexion <span id="deg"></span> deg
<input id="s" type="range" min="0" max="%(last)d" value="0" step="1"><br>
<small>drag to rotate, wheel to zoom; ligaments coloured by force (blue 0 N to red
%(fmax).0f N); black dots: contacts</small></div>
<script type="application/json" id="knee">%(data)s</script>
<script type="module">
import * as THREE from "https://unpkg.com/three@0.160.0/build/three.module.js";
import {OrbitControls} from "https://unpkg.com/three@0.160.0/examples/jsm/controls/OrbitControls.js";
const D = JSON.parse(document.getElementById("knee").textContent);
const scene = new THREE.Scene(); scene.background = new THREE.Color(0xffffff);
const cam = new THREE.PerspectiveCamera(40, innerWidth/innerHeight, 1, 2000);
cam.position.set(0, -10, 260);
const ren = new THREE.WebGLRenderer({antialias:true}); ren.setSize(innerWidth, innerHeight);
document.body.appendChild(ren.domElement);
new OrbitControls(cam, ren.domElement);
scene.add(new THREE.HemisphereLight(0xffffff, 0x444444, 1.2));
const dl = new THREE.DirectionalLight(0xffffff, 0.8); dl.position.set(100,100,200); scene.add(dl);
function mesh(v, f, color){ const g = new THREE.BufferGeometry();
  g.setAttribute("position", new THREE.Float32BufferAttribute(v.flat(), 3));
  g.setIndex(f.flat()); g.computeVertexNormals();
  return new THREE.Mesh(g, new THREE.MeshPhongMaterial({color, side:THREE.DoubleSide}));}
scene.add(mesh(D.femur.v, D.femur.f, 0xd9d2c5));
const tib = mesh(D.tibia.v, D.tibia.f, 0xa9c0d8); tib.matrixAutoUpdate = false; scene.add(tib);
let extra = new THREE.Group(); scene.add(extra);
function show(k){ const p = D.poses[k]; document.getElementById("deg").textContent = p.flexion_deg;
  tib.matrix.fromArray(p.matrix); scene.remove(extra); extra = new THREE.Group();
  for (const [a, b, c] of p.lines){ const g = new THREE.BufferGeometry().setFromPoints(
      [new THREE.Vector3(...a), new THREE.Vector3(...b)]);
    extra.add(new THREE.Line(g, new THREE.LineBasicMaterial({color: c}))); }
  for (const q of p.contacts){ const s = new THREE.Mesh(new THREE.SphereGeometry(1.5),
      new THREE.MeshBasicMaterial({color:0x000000})); s.position.set(...q); extra.add(s); }
  scene.add(extra); }
document.getElementById("s").oninput = e => show(+e.target.value); show(0);
(function loop(){ requestAnimationFrame(loop); ren.render(scene, cam); })();
</script></body></html>
"""


def _force_colour(f: float, fmax: float) -> int:
    u = 0.0 if fmax <= 0 else min(max(f / fmax, 0.0), 1.0)
    r, b = int(255 * u), int(255 * (1 - u))
    return (r << 16) | (40 << 8) | b


def write_knee_html(model, kin, femur, tibia, path, *, angles_deg=ANGLES_DEG, title=None):
    """Interactive 3-D view (one HTML file; a slider steps through the poses). The
    embedded JSON (``<script id="knee">``) holds the reduced meshes and, per pose, the
    tibia's 4x4 matrix (column-major), the ligament lines with their colours and
    forces, and the contact points. Returns the path."""
    poses = knee_poses(model, kin, angles_deg)
    fv, ff = cluster_mesh(*femur, cell_mm=2.5)
    tv, tf = cluster_mesh(*tibia, cell_mm=2.5)
    fmax = max(
        (float(p["ligaments"][2].max()) for p in poses if "ligaments" in p), default=0.0
    )
    out_poses = []
    for p in poses:
        m = np.eye(4)
        m[:3, :3] = p["rotation"]
        m[:3, 3] = p["translation_mm"]
        lines = []
        forces = []
        if "ligaments" in p:
            fem, tb, f = p["ligaments"]
            for a, b, fi in zip(fem, tb, f, strict=True):
                lines.append(
                    [
                        np.round(a, 2).tolist(),
                        np.round(b, 2).tolist(),
                        _force_colour(float(fi), fmax),
                    ]
                )
                forces.append(round(float(fi), 3))
        live = p["contact_forces_n"] > 0
        out_poses.append(
            {
                "flexion_deg": p["flexion_deg"],
                "matrix": m.T.reshape(-1).round(6).tolist(),
                "lines": lines,
                "forces_n": forces,
                "contacts": np.round(p["contacts_mm"][live], 2).tolist(),
            }
        )
    data = {
        "femur": {"v": np.round(fv, 2).tolist(), "f": ff.tolist()},
        "tibia": {"v": np.round(tv, 2).tolist(), "f": tf.tolist()},
        "poses": out_poses,
    }
    text = _HTML % {
        "title": title or model.name,
        "last": max(len(out_poses) - 1, 0),
        "fmax": fmax,
        "data": json.dumps(data, separators=(",", ":")),
    }
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(text)
    return p
