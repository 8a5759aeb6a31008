"""The ligament knee's packed layout, its inner states and per-frame outputs, and the
paper solver's rotations it calls (the equations: :mod:`condyle.solver._sliding`)."""

from __future__ import annotations

from condyle._numba import jit
from condyle.solver import _kernels, _meniscus, _patella

# The paper solver's rotations, called rather than inlined here: inlined into every
# caller of this module they double its compile time; its point derivatives stay
# inlined (55 calls per evaluation, where a call costs).
rotations = jit(getattr(_kernels.rotations, "py_func", _kernels.rotations))
_point_derivs = jit(
    getattr(_kernels._point_derivs, "py_func", _kernels._point_derivs),
    inline="always",
)

# ---- packed model layout (right-knee convention) -----------------------------------
S_COND = 0  # 2 x [xc, yc, z, a, b, c, theta_rad] (medial, lateral)
COND_SIZE = 7
S_PLAT = 14  # 2 x [x0, z0, y0, sx, sz, kxx, kxz, kzz, Kc]
PLAT_SIZE = 9
S_MEN = 32  # 2 x [x, z, k]
MEN_SIZE = 3
S_LOAD = 38  # [Fx, Fy, Fz (tibial reference frame), Ax, Ay, Az, M_add, M_rot]
S_ML = 46  # [k, neutral]
S_REF = 48  # [tx0, ty0, tz0]
S_FFC = 51  # 2 x [x, y, z]: flexion-facet centres (femoral frame; the menisci's point)
S_FIT = 57  # 2 x [half length, half width]: the plateaus' fitted regions (outputs only)
S_PAT = 61  # offset of the patella's block (:mod:`condyle.solver._patella`), 0: none
S_WEDGE = 62  # offset of the menisci's block (:mod:`condyle.solver._meniscus`), 0: none
S_PATCH = 63  # offset of the patch contact's femoral samples (0: the point contact)
S_NLIG = 64
S_LIG = 65  # n x [fx, fy, fz, tx, ty, tz, k, eps_t, L0, L_extra, wrap (18)]
# the wrap: kind (0 none, 1 cylinder, 2 ellipsoid), body (0 femur, 1 tibia), centre (3),
# axes W (9, row-major: x_body = c + W x_local), radii (3; a cylinder's in the first) and
# the geodesic's Runge-Kutta steps (an ellipsoid's; chosen at packing)
L_WRAP = 10
WRAP_NONE, WRAP_CYLINDER, WRAP_ELLIPSOID = 0, 1, 2
# the patch contact's block (at ``params[S_PATCH]``): the foundation modulus K (N/mm^3),
# each compartment's sample count (2) and the offset of its spline surface (2; 0: the
# quadratic), then the samples, medial first: (x, y, z, area) in the femoral frame;
# a spline block is (x0, z0, step, rows, columns, coefficients row-major, each cell's
# highest coefficient row-major: (rows - 3) x (columns - 3))
PATCH_HEAD = 5
PATCH_PT = 4
SPLINE_HEAD = 5
# the samples within PATCH_CAND_MM of the surface at a pose are the only ones the
# contact Hessian's differences (steps of 1e-7 rad and 1e-6 mm: the samples move
# 1e-5 mm at most) can bring into contact: those passes visit them alone, at most
# PATCH_CAND_MAX per compartment (more: every sample, as the first pass does)
PATCH_CAND_MM = 0.01
PATCH_CAND_MAX = 4096
LIG_SIZE = 28

# shared with the paper mode's kernels (defined there once)
L_SCALE = _kernels.L_SCALE  # mm: rotations scaled to arc lengths at this radius
MAX_NEWTON = _kernels.MAX_NEWTON
MAX_NEWTON_START = 200
N_HIST = _kernels.N_HIST  # accepted states of the predictor (cubic Lagrange)
TOL_GRAD = 2e-5  # N (scaled gradient), plus the relative part below
H_ROT = 1e-7  # rad: forward-difference step of the contact Hessian's rotation columns
H_TRANS = 1e-6  # mm: the same for its translation columns
# the inner states carried with the pose (``uw``): the contacts' foot points (x, z)
# in rows 0-1, the patella's pose (rotation vector, translation) in rows 2-4, the
# mobile menisci's horn segments' displacements (x, z) in rows 5-8
UW_PATELLA = 2
UW_MENISCUS = UW_PATELLA + _patella.STATE_SIZE // 2
UW_ROWS = UW_MENISCUS + _meniscus.N_SEG
# the per-frame outputs of the patella and the menisci (``extf``)
EXT_PATELLA = 0
EXT_WEDGE = _patella.OUT_SIZE  # each meniscus's contact force (medial, lateral)
EXT_HORN = EXT_WEDGE + 2  # each horn segment's displacement (x, z; kernel frame)
EXT_SIZE = EXT_HORN + 2 * _meniscus.N_SEG
