"""The task a study's workers run: one batch of cases solved into a tidy table
(:func:`solve_cases`, top-level so that it pickles to process pools and Dask)."""

from __future__ import annotations

import traceback

import numpy as np

from condyle.geometry.frames import side_sign
from condyle.model.model import KneeModel
from condyle.solver.outputs import (
    FLOAT_COLUMNS,
    SLIDING_FLOAT_COLUMNS,
    frame_columns,
    ligament_group_names,
    sliding_columns,
)

__all__ = ["solve_cases"]


def _columns(case_ids, names, values, varied, level, seeds, flex, time_s, raw, n_rows):
    """Columns of the tidy table for the solved cases (vectorised over cases x frames)."""
    n_c = len(case_ids)
    n_f = len(flex)
    cols: dict[str, np.ndarray] = {
        "case_id": np.repeat(np.asarray(case_ids, np.int64), n_f)
    }
    if time_s is not None:
        cols["time_s"] = np.tile(np.asarray(time_s, float), n_c)
    cols["flexion_deg"] = np.tile(np.asarray(flex, float), n_c)
    for j, nm in enumerate(names):
        cols[f"param_{nm}"] = np.repeat(values[:, j], n_f)
    cols["varied_parameter"] = np.repeat(np.asarray(varied, dtype=object), n_f)
    cols["level"] = np.repeat(np.asarray(level, np.int64), n_f)
    cols["case_seed"] = np.repeat(np.asarray(seeds, np.int64), n_f)
    if raw is None:
        return cols
    n_f = len(flex)
    if raw.get("contact") == "ligament":
        cols.update(
            sliding_columns(
                flexion_deg=cols["flexion_deg"],
                q=raw["q"],
                side_sign=np.repeat(raw["side_sign"], n_f),
                status=raw["status"],
                stable=raw["stable"],
                contact_points_mm=raw["x"],
                forces_n=raw["lam"],
                depth_mm=raw["depth"],
                meniscus_n=raw["meniscus"],
                ligament_n=raw["ligament"],
                ligament_names=raw["ligament_names"],
                kmin=raw["kmin"],
                n_iter=raw["iter"],
                residual=raw["res"],
                ffc_mm=np.repeat(raw["ffc"], n_f, axis=0),
                plateau_fit=np.repeat(raw["plateau_fit"], n_f, axis=0),
            )
        )
        return cols
    cols.update(
        frame_columns(
            flexion_deg=cols["flexion_deg"],
            q=raw["q"],
            side_sign=np.repeat(raw["side_sign"], n_f),
            status=raw["status"],
            stable=raw["stable"],
            forces_n=raw["lam"],
            delta_mm=raw["delta"],
            kmin=raw["kmin"],
            n_iter=raw["iter"],
            residual=raw["res"],
        )
    )
    return cols


def solve_cases(
    base_model: KneeModel,
    names,
    values,
    case_ids,
    varied,
    level,
    seeds,
    flex,
    time_s,
    loads=None,
):
    """Solve a batch of cases (a top-level, picklable task). Returns a DataFrame.

    ``base_model`` is the study's base model (pickled to the worker as it is);
    ``loads`` the study's load table, if any. A case whose model cannot be built (e.g. a
    non-positive semi-axis) or whose solve raises is recorded as ``case_status =
    "error"`` with the reason; the other cases of the batch are unaffected.
    """
    import pandas as pd

    models, ok_idx, errors = _case_models(base_model, names, values, len(case_ids))
    meta = (case_ids, names, values, varied, level, seeds, flex, time_s)
    frames = []
    if models:
        try:
            frames.append(_solved_cases(base_model, models, ok_idx, meta, loads))
        except Exception:
            tb = traceback.format_exc(limit=3)
            for i in ok_idx:
                errors[i] = f"solver raised: {tb}"
    if errors:
        frames.append(_failed_cases(base_model, errors, meta))
    out = pd.concat(frames, ignore_index=True) if len(frames) > 1 else frames[0]
    return out.sort_values(["case_id", "flexion_deg"], kind="stable", ignore_index=True)


def _case_models(base_model: KneeModel, names, values, n: int):
    """Each case's model; a case whose model cannot be built is an error, not a crash."""
    models, ok_idx, errors = [], [], {}
    for i in range(n):
        try:
            models.append(
                base_model.with_params(
                    **{nm: float(values[i, j]) for j, nm in enumerate(names)}
                )
            )
            ok_idx.append(i)
        except Exception as exc:  # a bad case is data, not a crash
            errors[i] = f"{type(exc).__name__}: {exc}"
    return models, ok_idx, errors


def _case_columns(meta, sel, raw) -> dict:
    case_ids, names, values, varied, level, seeds, flex, time_s = meta
    return _columns(
        [case_ids[i] for i in sel],
        names,
        values[sel],
        [varied[i] for i in sel],
        level[sel],
        seeds[sel],
        flex,
        time_s,
        raw,
        len(sel) * len(flex),
    )


def _solved_cases(base_model: KneeModel, models, ok_idx, meta, loads):
    import pandas as pd

    from condyle.solver.solve import solve_batch

    batch = solve_batch(models, meta[6], loads=loads)
    raw = {k: v for k, v in batch.raw.items()}
    raw["side_sign"] = np.array([side_sign(m.side) for m in models])
    raw["ligament_names"] = [lg.name for lg in base_model.ligaments]
    cols = _case_columns(meta, np.array(ok_idx), raw)
    n = len(ok_idx) * len(meta[6])
    cols["case_status"] = np.full(n, "ok", dtype=object)
    cols["error"] = np.full(n, "", dtype=object)
    return pd.DataFrame(cols)


def _failed_cases(base_model: KneeModel, errors: dict, meta):
    """The rows of the cases that failed: NaN outputs, the reason in ``error``."""
    import pandas as pd

    sel = np.array(sorted(errors))
    df = pd.DataFrame(_case_columns(meta, sel, None))
    if base_model.contact == "ligament":
        groups = ligament_group_names(lg.name for lg in base_model.ligaments)
        float_cols = (*SLIDING_FLOAT_COLUMNS, *(f"ligament_{g}_n" for g in groups))
    else:
        float_cols = FLOAT_COLUMNS
    for c in float_cols:
        df[c] = np.nan
    df["converged"] = False
    df["stable"] = False
    if base_model.contact == "ligament":
        for c in ("medial", "lateral"):
            df[f"contact_{c}_on_fit"] = False
    df["status"] = "error"
    df["n_iter"] = 0
    df["case_status"] = "error"
    df["error"] = np.repeat([errors[i] for i in sel], len(meta[6]))
    return df
