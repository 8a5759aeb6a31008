"""Paper 000's starting-motion setup (Tables 1-4) and its study file
(``studies/starting_motion.toml``), validated with :mod:`condyle.config`."""

from __future__ import annotations

import math
from pathlib import Path

from condyle.config import check_keys, number
from condyle.io import names_file
from condyle.limb.dynamics import TwoLinkLimb
from condyle.limb.starting import (
    HALF_PI,
    Hinges,
    LimbStudyError,
    Muscle,
    StartingMotion,
    paper000_limb,
)

__all__ = [
    "IDENTIFIABLE",
    "load_starting_motion",
    "paper000_muscles",
    "paper000_setup",
    "starting_motion_from_dict",
]


def paper000_muscles() -> tuple[Muscle, ...]:
    """Tables 3 and 4 with eqs. 16 and 17 (interpretations in the module docstring)."""
    r2 = math.sqrt(2.0)
    return (
        Muscle(
            name="1 hip flexor",
            segment="thigh",
            point_m=(0.0, 0.15),
            direction=(r2, r2),
            k=0.5,
            fmax_n=4680.0,
            f0_n=200.0,
            force_function="f21",
            active_s=((0.0, 0.4),),
        ),
        Muscle(
            name="2 hip",
            segment="thigh",
            point_m=(-0.062, 0.13),
            direction=(r2, -r2),
            k=0.5,
            fmax_n=1050.0,
            f0_n=100.0,
            force_function="f22",
            active_s=(),
        ),
        Muscle(
            name="3 knee extensor",
            segment="shank",
            point_m=(0.081, 0.142),
            direction=(0.0, 1.0),
            k=0.1,
            fmax_n=4500.0,
            f0_n=20.0,
            force_function="f23",
            active_s=((0.2, 0.4),),
        ),
        Muscle(
            name="4 knee flexor, anterior",
            segment="shank",
            point_m=(0.06, 0.033),
            direction=(0.0, -1.0),
            k=0.1,
            fmax_n=1500.0,
            f0_n=20.0,
            force_function="f24",
            active_s=((0.2, 0.4),),
        ),
        Muscle(
            name="5 knee flexor, posterior",
            segment="shank",
            point_m=(-0.061, 0.12),
            direction=(0.0, 1.0),
            k=0.2,
            fmax_n=500.0,
            f0_n=20.0,
            force_function="f25",
            active_s=((0.2, 0.4),),
        ),
    )


def paper000_setup(hinges: Hinges | None = None) -> StartingMotion:
    """Paper 000's starting motion with the given (default: no) hinge constants."""
    return StartingMotion(
        limb=paper000_limb(), muscles=paper000_muscles(), hinges=hinges or Hinges()
    )


_LIMB_KEYS = {
    "l1_m",
    "l2_m",
    "m1_kg",
    "m2_kg",
    "j1_kgm2",
    "j2_kgm2",
    "com_from_distal_m",
    "g_m_s2",
}
_HINGE_KEYS = set(Hinges.__dataclass_fields__) | {"identify", "velocity_weight_s"}
_SIM_KEYS = {"t_end_s", "output_step_s", "initial_angles_rad", "initial_velocities_rad_s"}
_MUSCLE_KEYS = {
    "name",
    "segment",
    "point_m",
    "direction",
    "k",
    "fmax_n",
    "f0_n",
    "force_function",
    "active_s",
}
IDENTIFIABLE = (
    "hip_stiffness_nm_per_rad",
    "hip_damping_nms_per_rad",
    "knee_stiffness_nm_per_rad",
    "knee_damping_nms_per_rad",
    "hip_neutral_rad",
    "knee_neutral_rad",
)


def _check_keys(where: str, d: dict, allowed: set) -> None:
    if not isinstance(d, dict):
        raise LimbStudyError(f"{where} must be a table")
    check_keys(d, allowed, where, error=LimbStudyError)


def _num(where: str, v) -> float:
    return number(v, where, error=LimbStudyError)


def _pair(where: str, v) -> tuple[float, float]:
    if not isinstance(v, list | tuple) or len(v) != 2:
        raise LimbStudyError(f"{where} must be a list of two numbers, got {v!r}")
    return _num(where, v[0]), _num(where, v[1])


def _limb(lt, src: str) -> TwoLinkLimb:
    """The ``[limb]`` table (Table 1: lengths, masses, inertias, centres of mass)."""
    _check_keys(f"{src} [limb]", lt, _LIMB_KEYS)
    need = sorted(_LIMB_KEYS - {"g_m_s2"} - set(lt))
    if need:
        raise LimbStudyError(f"{src} [limb]: missing {need}")
    vals = {
        k: _num(f"{src} [limb] {k}", lt[k])
        for k in _LIMB_KEYS - {"com_from_distal_m"}
        if k in lt
    }
    cd = _pair(f"{src} [limb] com_from_distal_m", lt["com_from_distal_m"])
    if vals["l1_m"] > 5 or vals["l2_m"] > 5:
        raise LimbStudyError(
            f"{src} [limb]: segment lengths {vals['l1_m']}, {vals['l2_m']} are not "
            "metres (mm given?)"
        )
    try:
        limb = TwoLinkLimb(
            l1_m=vals["l1_m"],
            l2_m=vals["l2_m"],
            m1_kg=vals["m1_kg"],
            m2_kg=vals["m2_kg"],
            lc1_m=vals["l1_m"] - cd[0],
            lc2_m=vals["l2_m"] - cd[1],
            j1_kgm2=vals["j1_kgm2"],
            j2_kgm2=vals["j2_kgm2"],
            reference_rad=-HALF_PI,
            relative_sign=-1,
            g_m_s2=vals.get("g_m_s2", 9.81),
        )
    except ValueError as exc:
        raise LimbStudyError(f"{src} [limb]: {exc}") from None
    return limb


def _muscles(table, src: str) -> list[Muscle]:
    """The ``[[muscles]]`` array (Tables 3 and 4)."""
    muscles = []
    if not isinstance(table, list) or not table:
        raise LimbStudyError(f"{src}: [[muscles]] must be a non-empty array of tables")
    for i, m in enumerate(table):
        where = f"{src} [[muscles]] #{i + 1}"
        _check_keys(where, m, _MUSCLE_KEYS)
        miss = sorted(_MUSCLE_KEYS - set(m))
        if miss:
            raise LimbStudyError(f"{where}: missing {miss}")
        muscles.append(
            Muscle(
                name=str(m["name"]),
                segment=str(m["segment"]),
                point_m=_pair(f"{where} point_m", m["point_m"]),
                direction=_pair(f"{where} direction", m["direction"]),
                k=_num(f"{where} k", m["k"]),
                fmax_n=_num(f"{where} fmax_n", m["fmax_n"]),
                f0_n=_num(f"{where} f0_n", m["f0_n"]),
                force_function=str(m["force_function"]),
                active_s=tuple(_pair(f"{where} active_s", w) for w in m["active_s"]),
            )
        )
    return muscles


def starting_motion_from_dict(
    d: dict, *, src: str = "study"
) -> tuple[StartingMotion, dict]:
    """Build a setup from a parsed study file; returns (setup, identification options)."""
    _check_keys(src, d, {"name", "limb", "hinges", "simulation", "muscles"})
    for key in ("limb", "muscles"):
        if key not in d:
            raise LimbStudyError(
                f"{src}: missing [{key}]"
                if key == "limb"
                else f"{src}: missing [[muscles]]"
            )
    limb = _limb(d["limb"], src)
    ht = dict(d.get("hinges", {}))
    _check_keys(f"{src} [hinges]", ht, _HINGE_KEYS)
    ident = ht.pop("identify", [])
    vw = _num(f"{src} [hinges] velocity_weight_s", ht.pop("velocity_weight_s", 0.05))
    bad = [p for p in ident if p not in IDENTIFIABLE]
    if bad:
        raise LimbStudyError(f"{src} [hinges] identify: {bad} not among {IDENTIFIABLE}")
    hinges = Hinges(**{k: _num(f"{src} [hinges] {k}", v) for k, v in ht.items()})
    muscles = _muscles(d["muscles"], src)
    st = dict(d.get("simulation", {}))
    _check_keys(f"{src} [simulation]", st, _SIM_KEYS)
    t_end = _num(f"{src} [simulation] t_end_s", st.get("t_end_s", 0.4))
    step = _num(f"{src} [simulation] output_step_s", st.get("output_step_s", 0.01))
    if not (0 < step <= t_end):
        raise LimbStudyError(f"{src} [simulation]: need 0 < output_step_s <= t_end_s")
    setup = StartingMotion(
        name=str(d.get("name", "starting_motion")),
        limb=limb,
        muscles=tuple(muscles),
        hinges=hinges,
        t_end_s=t_end,
        output_step_s=step,
        initial_angles_rad=_pair(
            f"{src} [simulation] initial_angles_rad",
            st.get("initial_angles_rad", [0.0, 0.0]),
        ),
        initial_velocities_rad_s=_pair(
            f"{src} [simulation] initial_velocities_rad_s",
            st.get("initial_velocities_rad_s", [0.0, 0.0]),
        ),
        identify=tuple(ident),
    )
    return setup, {"parameters": tuple(ident), "velocity_weight_s": vw}


@names_file
def load_starting_motion(path: str | Path) -> tuple[StartingMotion, dict]:
    """Read a starting-motion study file (``studies/starting_motion.toml``)."""
    from condyle.io import read_toml

    p = Path(path)
    d = read_toml(p, "limb study file", missing=LimbStudyError, malformed=LimbStudyError)
    return starting_motion_from_dict(d, src=str(p))
