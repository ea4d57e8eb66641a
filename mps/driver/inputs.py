"""The checks of `mps.driver.simulate.run`'s arguments: the API refuses what the command
line refuses, with a ``ValueError`` naming the argument and what is allowed, before any
work (no AttributeError, broadcasting error or 2000 CG iterations on nonsense).

`check_run_inputs` is called once at the top of ``run``; each part is its own function
so that a run specification (``mps/run.py``) can call the same checks.
"""
from __future__ import annotations

import numpy as np

#: largest extent of a scene, in particle sizes l0, along x or y: the neighbour grid has
#: about (extent / re)^2 cells (1e6 l0 is 25 km of the paper's 2.5 cm particles)
EXTENT_MAX_L0 = 1.0e6


def check_scene(scene) -> None:
    """``scene`` is a `mps.scenes.base.Scene` whose arrays a run can use: positions and
    velocities (N, 2) finite numbers, N >= 1, kinds (N,) integers among the known codes,
    groups (N,), an extent of at most `EXTENT_MAX_L0` particle sizes, `Params` params."""
    from mps.params import Params
    from mps.physics.kinds import KIND_NAMES
    from mps.scenes.base import Scene
    if isinstance(scene, str):
        raise ValueError(f"scene={scene!r} is a name, not a Scene: build it first, e.g. "
                         f"mps.scenes.registry.scenes()[{scene!r}].build({{}}, {{}}) or "
                         f"mps.scenes.weir.weir_surge()")
    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be a mps.scenes.base.Scene (from a scene builder such "
                         f"as mps.scenes.weir.weir_surge), not {type(scene).__name__}")
    if not isinstance(scene.params, Params):
        raise ValueError(f"scene.params must be a mps.params.Params, not "
                         f"{type(scene.params).__name__}")
    pos = _numbers("scene.pos", scene.pos)
    if pos.ndim != 2 or pos.shape[1] != 2:
        raise ValueError(f"scene.pos has shape {pos.shape}; it must be (N, 2): x and y of "
                         f"each particle [m]")
    n = pos.shape[0]
    if n == 0:
        raise ValueError("scene.pos holds 0 particles; a scene needs at least one")
    vel = _numbers("scene.vel", scene.vel)
    if vel.shape != pos.shape:
        raise ValueError(f"scene.vel has shape {vel.shape}; it must be {pos.shape}, one "
                         f"(u, v) per particle [m/s]")
    for name, a in (("scene.kind", scene.kind), ("scene.group", scene.group)):
        a = np.asarray(a)
        if a.shape != (n,) or a.dtype.kind not in "iu":
            raise ValueError(f"{name} has shape {a.shape} and dtype {a.dtype}; it must be "
                             f"({n},) integers, one per particle")
    bad = np.setdiff1d(np.unique(np.asarray(scene.kind)), list(KIND_NAMES))
    if bad.size:
        raise ValueError(f"scene.kind holds {bad[:5].tolist()}; each kind must be one of "
                         f"{', '.join(f'{k} ({v})' for k, v in KIND_NAMES.items())}")
    extent = float(np.max(pos.max(axis=0) - pos.min(axis=0)))
    if extent > EXTENT_MAX_L0 * scene.params.l0:
        raise ValueError(f"scene.pos spans {extent:.3g} m, more than {EXTENT_MAX_L0:g} "
                         f"particle sizes (l0={scene.params.l0:g} m): coordinates must be "
                         f"in metres, within {EXTENT_MAX_L0 * scene.params.l0:.3g} m")


def _numbers(name, a) -> np.ndarray:
    try:
        arr = np.asarray(a)
    except Exception as e:                    # ragged lists and the like
        raise ValueError(f"{name} is not an array of numbers ({e})") from None
    if arr.dtype.kind not in "fiu" or arr.dtype.kind == "b":
        raise ValueError(f"{name} has dtype {arr.dtype}; it must hold numbers")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} holds NaN or infinite values; every value must be finite")
    return arr


def check_params_arg(params) -> None:
    """``params`` is None (the scene's) or a `mps.params.Params`."""
    from mps.params import Params
    if params is None or isinstance(params, Params):
        return
    if isinstance(params, dict):
        raise ValueError(f"params must be a mps.params.Params, not a dict: pass "
                         f"params=Params(**{{...}}) with the scene's l0, or run "
                         f"scene.with_params(**{{...}})")
    raise ValueError(f"params must be a mps.params.Params or None, not "
                     f"{type(params).__name__}")


def check_callbacks(cancel=None, progress=None, gauges=None) -> None:
    """``cancel`` and ``progress`` None or callable; ``gauges`` None or a list of objects
    with ``record(t, state)`` and ``series()`` (`mps.driver.gauges`)."""
    for name, f in (("cancel", cancel), ("progress", progress)):
        if f is not None and not callable(f):
            raise ValueError(f"{name}={f!r} must be None or a function ({name}() for cancel, "
                             f"progress(t, t_end, step, wall_seconds) for progress)")
    if gauges is None:
        return
    if isinstance(gauges, (str, bytes)) or not hasattr(gauges, "__iter__"):
        raise ValueError(f"gauges={gauges!r} must be None or a list of gauges "
                         f"(mps.driver.gauges: objects with record(t, state) and series())")
    for g in gauges:
        if not (callable(getattr(g, "record", None)) and callable(getattr(g, "series", None))):
            raise ValueError(f"gauges: {g!r} is not a gauge: a gauge has record(t, state) "
                             f"and series() (mps.driver.gauges)")


def check_run_inputs(scene, t_end, params=None, *, cancel=None, progress=None,
                     gauges=None) -> None:
    """Every check of `run`'s scene, params and callbacks (``t_end`` is checked by the run
    itself, which names it)."""
    check_scene(scene)
    check_params_arg(params)
    check_callbacks(cancel, progress, gauges)
