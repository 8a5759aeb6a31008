"""Stance under the loads of walking: the load table, and what the stance answer
depends on.

Paper 001's knee sat in a gait model, so its secondary motions came from walking
loads. The stance stage used one constant compressive force. This module gives the
stance solve the loads of walking, as far as the published record available here
allows.

**Which numbers are published, and which are ours.** The measured curves are those
of instrumented knee implants: Bergmann et al. 2014, "Standardized loads acting in
knee implants", PLoS ONE 9:e86035, and Kutzner et al. 2010, J Biomech 43:2164-2173.
Their time courses are in the OrthoLoad database, which is not reachable from here.
Its terms (non-commercial use) would not let an MIT-licensed repository ship them
anyway. So the curves here are **constructed**. The published values they carry:

* the peak resultant force of level walking, 261 % of body weight, the average over
  5 subjects (Kutzner 2010, abstract);
* the peak adduction moment, 2.91 % BW m, the typical peak over all activities
  (Kutzner 2010, abstract), taken here as walking's;
* shear forces about 10-20 times smaller than the axial force (Kutzner 2010), and
  a peak torque about the implant stem in walking of 10.5 N m (Bergmann 2014,
  abstract). Both enter only the sensitivity study: their time courses and signs
  are not available here.

The shape is ours (:func:`walking_loads`). It is the double hump every instrumented
implant and gait model shows: a first peak in loading response, a valley in
midstance and a second peak in terminal stance. Its times are Gray et al. 2019's gait
events: the first peak at their peak stance flexion (13.5 % of the cycle), the second
at 47 %, just before contralateral heel strike (49.65 %). The heel-strike and
toe-off level is 0.3 BW, the valley 0.6 of the peak, the second peak 0.92 of the first.
These four values are assumptions, varied in the sensitivity study. Body weight is
75 kg (a modelling choice). Because the curve is built on Gray's gait percentages,
it is time-aligned with their stance flexion by construction.

**How that limits the comparison.** The implant loads are from replaced knees. Their
contact and soft tissues differ from a natural knee's, and the subjects walked more
slowly and more carefully than Gray's healthy adults. Their moments are about the
implant's tray, not about this model's load point. The model's load also stands for
everything the muscles and ligaments outside the model do. So the result answers
"does a double-hump compressive load with the implants' magnitudes move the model
toward the in-vivo rotation?", not "is this the knee's walking load?".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from condyle.model.loads import LoadTable

__all__ = [
    "BODY_WEIGHT_N",
    "WALKING",
    "WalkingShape",
    "morris_effects",
    "morris_trajectories",
    "walking_loads",
]

BODY_WEIGHT_N = 75.0 * 9.81  # a 75 kg subject (a modelling choice)
STANCE_END_PCT = 61.58  # Gray 2019's toe-off (% of the gait cycle)


@dataclass(frozen=True, slots=True)
class WalkingShape:
    """The constructed walking load (module docstring): published peaks, assumed shape.

    Forces in body weights, moments in % BW m, times in % of the gait cycle.
    """

    peak_bw: float = 2.61  # Kutzner 2010: peak resultant, level walking
    second_peak_ratio: float = 0.92  # assumed
    valley_ratio: float = 0.60  # assumed
    end_bw: float = 0.30  # assumed: the level at heel strike and toe-off
    first_peak_pct: float = 13.5  # Gray 2019: peak stance flexion
    valley_pct: float = 30.0  # assumed: midstance
    second_peak_pct: float = 47.0  # assumed: before contralateral heel strike (49.65)
    adduction_peak_pct_bwm: float = 2.91  # Kutzner 2010: peak adduction moment
    rotation_peak_nm: float = 0.0  # not published here as a curve (sensitivity only)
    drawer_peak_bw: float = 0.0  # not published here as a curve (sensitivity only)

    def compression_bw(self, pct) -> np.ndarray:
        """The compressive force (BW) at gait-cycle percentages ``pct`` (a monotone
        cubic through the five knots, so no overshoot between them)."""
        from scipy.interpolate import PchipInterpolator

        t = [0.0, self.first_peak_pct, self.valley_pct, self.second_peak_pct]
        y = [self.end_bw, self.peak_bw, self.valley_ratio * self.peak_bw]
        y.append(self.second_peak_ratio * self.peak_bw)
        t.append(STANCE_END_PCT)
        y.append(self.end_bw)
        p = np.clip(np.asarray(pct, float), 0.0, STANCE_END_PCT)
        return PchipInterpolator(t, y)(p)


WALKING = WalkingShape()


def walking_loads(
    pct,
    *,
    shape: WalkingShape = WALKING,
    body_weight_n: float = BODY_WEIGHT_N,
    flexion_deg=None,
) -> LoadTable:
    """The constructed walking loads at gait-cycle percentages ``pct`` (a
    :class:`LoadTable`, tibial frame).

    Every component follows the compressive force's double hump, scaled to its own
    peak: the adduction moment to ``adduction_peak_pct_bwm``, the rotation moment to
    ``rotation_peak_nm``, and the anterior force to ``drawer_peak_bw``.
    """
    pct = np.asarray(pct, float).reshape(-1)
    if not (np.isfinite(body_weight_n) and body_weight_n > 0):
        raise ValueError(f"body_weight_n must be positive, got {body_weight_n!r}")
    c = shape.compression_bw(pct)
    unit = c / shape.peak_bw  # the hump, 1 at the first peak
    n = len(pct)
    force = np.zeros((n, 3))
    force[:, 1] = c * body_weight_n
    force[:, 0] = unit * shape.drawer_peak_bw * body_weight_n
    return LoadTable(
        force_n=force,
        point_mm=np.zeros((n, 3)),
        adduction_moment_nm=unit * shape.adduction_peak_pct_bwm / 100.0 * body_weight_n,
        internal_rotation_moment_nm=unit * shape.rotation_peak_nm,
        flexion_deg=None if flexion_deg is None else np.asarray(flexion_deg, float),
        time=pct,
        time_column="gait_cycle_pct",
        source="condyle.paper.walking.walking_loads (constructed; see its docstring)",
    )


# ------------------------------------------------------------ Morris screening
def morris_trajectories(bounds, r: int, levels: int, seed: int) -> np.ndarray:
    """Morris's one-at-a-time design: ``r`` trajectories of k + 1 points on a
    ``levels``-level grid over ``bounds`` ((k, 2): low, high); an (r (k + 1), k)
    array. Each trajectory moves one parameter at a time by delta = levels /
    (2 (levels - 1)) of its range (Morris 1991, Technometrics 33:161-174)."""
    b = np.asarray(bounds, float)
    k = b.shape[0]
    if levels < 2 or levels % 2:
        raise ValueError("levels must be an even number >= 2")
    rng = np.random.default_rng(seed)
    delta = levels / (2.0 * (levels - 1))
    grid = np.arange(levels // 2) / (levels - 1)  # starts that leave room for +delta
    out = np.empty((r, k + 1, k))
    for t in range(r):
        x = rng.choice(grid, size=k)
        out[t, 0] = x
        for j, i in enumerate(rng.permutation(k)):
            x = x.copy()
            x[i] += delta
            out[t, j + 1] = x
    unit = out.reshape(-1, k)
    return b[:, 0] + unit * (b[:, 1] - b[:, 0])


def morris_effects(x: np.ndarray, y: np.ndarray, bounds, r: int) -> dict:
    """Elementary effects of the design ``x`` (from :func:`morris_trajectories`) on
    the outputs ``y`` (n,): per parameter ``mu_star`` (mean |effect|), ``mu`` and
    ``sigma``, in output units per the parameter's whole range; a trajectory step
    whose output is NaN (a failed solve) is left out and counted in ``n``."""
    b = np.asarray(bounds, float)
    k = b.shape[0]
    xs = (np.asarray(x, float) - b[:, 0]) / (b[:, 1] - b[:, 0])
    xs = xs.reshape(r, k + 1, k)
    ys = np.asarray(y, float).reshape(r, k + 1)
    ee = [[] for _ in range(k)]
    for t in range(r):
        for j in range(k):
            d = xs[t, j + 1] - xs[t, j]
            i = int(np.argmax(np.abs(d)))
            dy = ys[t, j + 1] - ys[t, j]
            if np.isfinite(dy):
                ee[i].append(dy / d[i])
    return {
        "mu_star": np.array([np.mean(np.abs(e)) if e else np.nan for e in ee]),
        "mu": np.array([np.mean(e) if e else np.nan for e in ee]),
        "sigma": np.array([np.std(e, ddof=1) if len(e) > 1 else np.nan for e in ee]),
        "n": np.array([len(e) for e in ee]),
    }
