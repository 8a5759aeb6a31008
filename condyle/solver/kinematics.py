"""The solved kinematics of one model along its flexion path (:class:`Kinematics`),
and their assembly from either kernel's raw output, left knees mirrored back into
their own frames (see :mod:`condyle.solver.solve`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from condyle._typing import FloatArray
from condyle.geometry.frames import side_sign
from condyle.model.loads import LoadTable
from condyle.solver.outputs import (
    STATUS,
    frame_columns,
    gs_translations,
    is_converged,
    sliding_columns,
)
from condyle.solver.patella import patella_columns

__all__ = ["Kinematics"]


@dataclass(frozen=True, slots=True, kw_only=True)
class Kinematics:
    """Secondary motions, contact forces and meniscus displacements per frame.

    Arrays have one row per flexion frame; ``horn`` axes follow
    :data:`condyle.model.HORN_NAMES`. Angles in degrees, lengths in mm, forces in N.
    Translations: ``translation_mm`` is the tibial origin in the femoral frame; the
    Grood & Suntay components are ``lateral_shift_mm`` (along the femoral
    mediolateral axis, + lateral), ``anterior_drawer_mm`` (floating axis) and
    ``compression_mm`` (along the tibial axis, + proximal). Failed frames hold NaN.
    """

    side: str
    flexion_deg: FloatArray
    adduction_deg: FloatArray
    internal_rotation_deg: FloatArray
    translation_mm: FloatArray
    lateral_shift_mm: FloatArray
    anterior_drawer_mm: FloatArray
    compression_mm: FloatArray
    contact_points_mm: FloatArray
    contact_forces_n: FloatArray
    meniscus_displacement_mm: FloatArray
    gaps_mm: FloatArray
    active: np.ndarray
    isometric_tension_n: FloatArray
    status: np.ndarray
    converged: np.ndarray
    stable: np.ndarray
    stiffness_min_n_per_mm: FloatArray
    n_iter: np.ndarray
    residual_norm: FloatArray
    _raw: dict = field(repr=False)
    contact: str = "paper"
    ligament_names: tuple[str, ...] = ()
    ligament_forces_n: FloatArray | None = None
    contact_depth_mm: FloatArray | None = None
    meniscus_forces_n: FloatArray | None = None
    loads: LoadTable | None = None

    @property
    def messages(self) -> list[str]:
        """One message per frame."""
        return [STATUS[int(s)][1] for s in self.status]

    def to_dataframe(self):
        """Tidy table, one row per frame (columns: :mod:`condyle.solver.outputs`)."""
        import pandas as pd

        r = self._raw
        if self.contact == "ligament":
            cols = sliding_columns(
                flexion_deg=self.flexion_deg,
                q=r["q"],
                side_sign=np.full(len(self.flexion_deg), side_sign(self.side)),
                status=self.status,
                stable=r["stable"],
                contact_points_mm=r["x"],
                forces_n=r["lam"],
                depth_mm=r["depth"],
                meniscus_n=r["meniscus"],
                ligament_n=r["ligament"],
                ligament_names=self.ligament_names,
                kmin=r["kmin"],
                n_iter=self.n_iter,
                residual=self.residual_norm,
                ffc_mm=np.broadcast_to(r["ffc"], (len(self.flexion_deg), 2, 3)),
                plateau_fit=r["plateau_fit"],
                wedge=r.get("wedge"),
                horns=(r["delta"], r["root"]) if "delta" in r else None,
            )
            if "patella" in r:
                cols = cols | patella_columns(r["patella"], self.converged)
            return self._with_loads(
                pd.DataFrame({"flexion_deg": self.flexion_deg, **cols})
            )
        cols = frame_columns(
            flexion_deg=self.flexion_deg,
            q=r["q"],
            side_sign=np.full(len(self.flexion_deg), side_sign(self.side)),
            status=self.status,
            stable=r["stable"],
            forces_n=r["lam"],
            delta_mm=r["delta"],
            kmin=r["kmin"],
            n_iter=self.n_iter,
            residual=self.residual_norm,
            contact_points_mm=r["x"],
            active=r["active"],
        )
        return self._with_loads(pd.DataFrame({"flexion_deg": self.flexion_deg, **cols}))

    def _with_loads(self, df):
        """``df`` with the load table's columns (prefixed ``load_``) when the path
        was solved under one."""
        if self.loads is None:
            return df
        t = self.loads.to_dataframe().drop(columns=["flexion_deg"], errors="ignore")
        for c in t.columns:
            df[f"load_{c}"] = t[c].to_numpy()
        return df

    # ------------------------------------------------------------------ display
    def _ranges(self) -> list[tuple[str, float, float]]:
        out = []
        for name in (
            "internal_rotation_deg",
            "adduction_deg",
            "anterior_drawer_mm",
            "lateral_shift_mm",
            "compression_mm",
        ):
            v = np.asarray(getattr(self, name), float)
            ok = np.isfinite(v)
            lo, hi = (
                (float(v[ok].min()), float(v[ok].max())) if ok.any() else (np.nan,) * 2
            )
            out.append((name, lo, hi))
        return out

    def _headline(self) -> str:
        f = np.asarray(self.flexion_deg, float)
        n, ok = len(f), int(np.sum(self.converged))
        span = f"{f.min():g} to {f.max():g} deg" if n else "no frames"
        return (
            f"{self.side} knee, {self.contact} contact: {n} frames ({span}), "
            f"{ok} converged, {int(np.sum(self.converged & ~self.stable))} unstable"
        )

    def _failed_messages(self) -> list[str]:
        msgs = self.messages
        return sorted({msgs[i] for i in np.flatnonzero(~np.asarray(self.converged))})

    def __repr__(self) -> str:
        return f"<Kinematics: {self._headline()}>"

    def summary(self) -> str:
        """A few lines: frames, convergence, and each secondary motion's range."""
        lines = [self._headline()]
        for name, lo, hi in self._ranges():
            lines.append(f"  {name:24s} {lo:9.3f} to {hi:9.3f}")
        bad = self._failed_messages()
        lines += [f"  failed frames: {m}" for m in bad]
        return "\n".join(lines)

    def _repr_html_(self) -> str:
        from condyle._display import table

        bad = self._failed_messages()
        html = table(
            self._ranges(),
            caption=self._headline(),
            header=("secondary motion", "min", "max"),
            notes=[f"failed frames: {m}" for m in bad],
        )
        f = np.asarray(self.flexion_deg, float)
        picks: list[int] = []
        for a in (0.0, 30.0, 60.0, 90.0, 120.0) if f.size else ():
            i = int(np.argmin(np.abs(f - a)))
            if abs(f[i] - a) <= 2.5 and i not in picks:
                picks.append(i)
        if picks:
            rows = [
                (
                    f[i],
                    self.internal_rotation_deg[i],
                    self.adduction_deg[i],
                    self.anterior_drawer_mm[i],
                    self.messages[i],
                )
                for i in picks
            ]
            html += table(
                rows,
                header=(
                    "flexion (deg)",
                    "internal rotation (deg)",
                    "adduction (deg)",
                    "anterior drawer (mm)",
                    "status",
                ),
            )
        return html

    def plot(self, **kwargs):
        """Rotations and translations against flexion in one call
        (:func:`condyle.plots.plot_kinematics`; keyword arguments go to it). Returns
        the figure."""
        from condyle.plots.kinematics import plot_kinematics

        return plot_kinematics(self, **kwargs)


def _masked(a, bad) -> FloatArray:
    """A float copy of ``a`` with NaN in the rows of frames that failed."""
    a = np.array(a, float)
    a[bad] = np.nan
    return a


def _sliding_kinematics(model, flexion_deg: FloatArray, o: dict, m: int) -> Kinematics:
    mz = np.array([1.0, 1.0, side_sign(model.side)])
    q = o["q"][m]
    status = o["status"][m]
    conv = is_converged(status)
    bad = ~conv
    shift, drawer, comp = gs_translations(q[:, 2:5], np.radians(flexion_deg), q[:, 0])
    n_lig = len(model.ligaments)

    def mask(a):
        return _masked(a, bad)

    return Kinematics(
        side=model.side,
        flexion_deg=flexion_deg,
        adduction_deg=mask(np.degrees(q[:, 0])),
        internal_rotation_deg=mask(np.degrees(q[:, 1])),
        translation_mm=mask(q[:, 2:5] * mz),
        lateral_shift_mm=mask(shift),
        anterior_drawer_mm=mask(drawer),
        compression_mm=mask(comp),
        contact_points_mm=mask(o["x"][m] * mz),
        contact_forces_n=mask(o["lam"][m]),
        meniscus_displacement_mm=(
            mask(o["delta"][m] * mz)
            if any(w.mobile for w in model.wedges.values())
            else np.full((len(flexion_deg), 0, 3), np.nan)
        ),
        gaps_mm=mask(-o["depth"][m]),
        active=(o["lam"][m] > 0) & conv[:, None],
        isometric_tension_n=np.zeros((len(flexion_deg), 0)),
        status=status.copy(),
        converged=conv,
        stable=o["stable"][m] & conv,
        stiffness_min_n_per_mm=mask(o["kmin"][m]),
        n_iter=o["iter"][m].copy(),
        residual_norm=o["res"][m].copy(),
        _raw={
            k: o[k][m]
            for k in (
                "q",
                "lam",
                "x",
                "stable",
                "kmin",
                "depth",
                "meniscus",
                "ligament",
                "ffc",
                "plateau_fit",
            )
        }
        | ({"patella": o["patella"][m]} if model.patella is not None else {})
        | (
            {"wedge": o["wedge"][m], "delta": o["delta"][m], "root": o["root"][m]}
            if any(w.mobile for w in model.wedges.values())
            else {"wedge": o["wedge"][m]}
            if model.wedges
            else {}
        ),
        contact="ligament",
        ligament_names=tuple(lg.name for lg in model.ligaments),
        ligament_forces_n=mask(o["ligament"][m][:, :n_lig]),
        contact_depth_mm=mask(o["depth"][m]),
        meniscus_forces_n=mask(o["meniscus"][m]),
    )


def _kinematics(
    side: str, flexion_deg: FloatArray, o: dict, m: int, n_iso: int
) -> Kinematics:
    mz = np.array([1.0, 1.0, side_sign(side)])
    q = o["q"][m]
    status = o["status"][m]
    conv = is_converged(status)
    add = np.degrees(q[:, 0])
    rot = np.degrees(q[:, 1])
    t = q[:, 2:5] * mz
    shift, drawer, comp = gs_translations(q[:, 2:5], np.radians(flexion_deg), q[:, 0])
    for a in (shift, drawer, comp):
        a[~conv] = np.nan
    bad = ~conv

    def mask(a):
        return _masked(a, bad)

    return Kinematics(
        side=side,
        flexion_deg=flexion_deg,
        adduction_deg=mask(add),
        internal_rotation_deg=mask(rot),
        translation_mm=mask(t),
        lateral_shift_mm=shift,
        anterior_drawer_mm=drawer,
        compression_mm=comp,
        contact_points_mm=mask(o["x"][m] * mz),
        contact_forces_n=mask(o["lam"][m]),
        meniscus_displacement_mm=mask(o["delta"][m] * mz),
        gaps_mm=mask(o["g"][m]),
        active=o["active"][m] & conv[:, None],
        isometric_tension_n=mask(o["mu"][m][:, :n_iso]),
        status=status.copy(),
        converged=conv,
        stable=o["stable"][m] & conv,
        stiffness_min_n_per_mm=mask(o["kmin"][m]),
        n_iter=o["iter"][m].copy(),
        residual_norm=o["res"][m].copy(),
        _raw={k: o[k][m] for k in ("q", "lam", "delta", "x", "active", "stable", "kmin")},
    )
