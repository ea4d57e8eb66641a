"""Is a shipped results file still what this engine computes?  Rerun one of its members.

A results file (``results/convergence.json``, ``results/pond-slope.json``) records the
engine hash it was computed with; the hash changes with any edit of the engine's source,
also one that leaves every number as it was.  The lessons therefore check a shipped file
the direct way: they rerun one cheap member of it (a seeded ensemble member is
deterministic: same scene, seed, index and jitter give the same run, bit for bit, on
either worker count) and compare its peaks with the stored ones.  A changed engine that
changes the numbers fails that check; `engine_matches` says, besides, whether the hash is
this engine's.
"""
from __future__ import annotations

import math

#: the peaks a member record stores (`mps.driver.hydrograph.peaks`, smoothed count form)
PEAK_KEYS = ("peak_q_in", "peak_q_weir", "t_peak_in", "t_peak_weir", "peak_ratio")


def rerun_member(scene: str, scene_kwargs: dict, *, index: int, seed: int, jitter: float,
                 t_end: float, params=None, backend: str = "numba") -> dict:
    """Member ``index`` of the seeded ensemble of ``scene(**scene_kwargs)`` (with `Params`
    overrides ``params``, e.g. a scheme's) run again to ``t_end`` [s]: its record
    (`mps.ensemble.member.run_member`) without the hydrograph."""
    from mps.ensemble.member import member_specs, run_member
    from mps.run import named_spec
    spec = member_specs(named_spec(scene, scene_kwargs, params=params, t_end=t_end,
                                   count=index + 1, seed=seed, jitter=jitter,
                                   backend=backend))[index]
    rec = run_member(spec)
    return {k: rec[k] for k in ("index", "seed", "jitter", "status", "wall_seconds", *PEAK_KEYS)}


def differences(stored: dict, rerun: dict, rel: float = 1e-9) -> dict:
    """{peak: (stored, rerun)} of the peaks that differ by more than ``rel`` (relative; the
    files store the engine's floats as they came)."""
    out = {}
    for k in PEAK_KEYS:
        a, b = stored.get(k), rerun.get(k)
        if a is None or b is None:
            if a is not b:
                out[k] = (a, b)
        elif not math.isclose(float(a), float(b), rel_tol=rel, abs_tol=rel):
            out[k] = (a, b)
    return out


def convergence_member(conv: dict, l0: float, pond: bool = True, index: int = 1) -> tuple:
    """(stored record, rerun record) of member ``index`` at ``l0`` [m] of a convergence
    sweep (`python -m mps sweep`)."""
    row = next((r for r in conv["rows"] if abs(r["l0"] - l0) < 1e-12), None)
    if row is None:
        raise ValueError(f"l0={l0}: the sweep has rows at l0 = "
                         f"{', '.join(str(r['l0']) for r in conv['rows'])} m only")
    case = row["pond" if pond else "no_pond"]
    stored = next(m for m in case["members"] if m["index"] == index)
    kw = dict(conv.get("scene_kwargs") or {}, l0=l0, pond=bool(pond))
    return stored, rerun_member(conv["scene"], kw, index=index, seed=case["seed"],
                                jitter=case["jitter"], t_end=conv["t_end"])


def pond_slope_member(ens: dict, slope_deg: float, pond: bool = True, index: int = 1) -> tuple:
    """(stored record, rerun record) of member ``index`` at ``slope_deg`` of lesson 08's
    cached pond/slope ensembles (`mps.course.pond_slope`)."""
    from mps.course import pond_slope
    case = ens["slopes"][pond_slope.key(slope_deg)]["pond" if pond else "no_pond"]
    stored = next(m for m in case["members"] if m["index"] == index)
    return stored, rerun_member(ens.get("scene", "class_scene"),
                                dict(slope_deg=float(slope_deg), pond=bool(pond)),
                                index=index, seed=case["seed"], jitter=case["jitter"],
                                t_end=ens["t_end"])


def schemes_member(schemes: dict, scheme: str, l0: float = 0.04, index: int = 1) -> tuple:
    """(the stored pond ratios {min, max} of ``scheme`` at ``l0`` [m] in the scheme table
    (`python -m mps bench --schemes`, 2 members: the min and max are the members' ratios),
    the rerun record of pond member ``index``)."""
    from mps.params import SCHEMES
    cfg = schemes["config"]["weir"]
    row = next(r for r in schemes["rows"] if r["scheme"] == scheme)
    w = next(w for w in row["weir"] if abs(w["l0"] - l0) < 1e-12)
    stored = {k: w["pond_ratio"][k] for k in ("min", "max")}
    fresh = rerun_member("weir_surge", dict(l0=l0, pond=True, adaptive_dt=cfg["adaptive_dt"]),
                         index=index, seed=0, jitter=1e-6, t_end=cfg["t_end"],
                         params=dict(SCHEMES[scheme]))
    return stored, fresh


def engine_matches(provenance: dict) -> bool:
    """Whether a results file's ``provenance["engine_hash"]`` is this engine's."""
    from mps.output.provenance import engine_hash
    return provenance.get("engine_hash") == engine_hash()
