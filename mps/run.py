"""One run spec: the one way every face (command line, sweep, ensembles, dashboard, web
build, lessons) names a run.

A `RunSpec` is plain, hashable data: the scene's name in the scene registry
(`mps.scenes.registry`), the scene's own options, the `mps.params.Params` fields its
factory is given, `Params` changes applied to the built scene (e.g. a pressure scheme of
`mps.params.SCHEMES`, by name), the simulated time, the backend and, for an ensemble, the
count K, the seed and the jitter.  `make_spec` builds and checks one (every error a
``ValueError`` naming the parameter and its allowed range); `RunSpec.key` is its one cache
key; `RunSpec.build` builds its scene through the registry.

    from mps.run import make_spec, class_spec
    spec = make_spec("weir", dict(pond=False), dict(l0=0.04), t_end=2.0)
    scene = spec.build()
    spec = class_spec(slope_deg=12.0, pond=True, count=4)     # the class scene, 4 runs

The class scene is not a scene of its own: it is the registry's ``weir`` at the reduced
resolution `mps.scenes.weir.CLASS_SCENE` (`class_spec` reads it there).
"""
from __future__ import annotations

import hashlib
import json
import math
import numbers
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields

from mps.params import SCHEMES, Params, check_positive

#: default jitter: standard deviation of the initial displacement, in units of l0
JITTER = 1e-6
JITTER_MAX = 0.1
COUNT_MAX = 1024
SEED_MAX = 2 ** 63 - 1
#: largest simulated time [s]
T_END_MAX = 1.0e4
BACKENDS = ("auto", "numpy", "numba")


# ----------------------------------------------------------------------------------------
# input checks (ValueError naming the parameter and its allowed range)
def check_count(count, name="count"):
    if isinstance(count, bool) or not isinstance(count, numbers.Integral) \
            or not 1 <= count <= COUNT_MAX:
        raise ValueError(f"{name}={count!r} must be a whole number of members in "
                         f"[1, {COUNT_MAX}]")
    return int(count)


def check_jitter(jitter, name="jitter"):
    if isinstance(jitter, bool) or not isinstance(jitter, numbers.Real):
        raise ValueError(f"{name}={jitter!r} must be a number in [0, {JITTER_MAX}] "
                         f"(units of l0)")
    j = float(jitter)
    if not math.isfinite(j) or not 0.0 <= j <= JITTER_MAX:
        raise ValueError(f"{name}={jitter!r} must be a finite number in [0, {JITTER_MAX}] "
                         f"(standard deviation of the initial displacement, in units of l0)")
    return j


def check_seed(seed, name="seed"):
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) \
            or not 0 <= seed <= SEED_MAX:
        raise ValueError(f"{name}={seed!r} must be a whole number in [0, 2**63 - 1]")
    return int(seed)


def check_t_end(t_end, name="t_end") -> float:
    """A simulated time in (0, `T_END_MAX`] s."""
    return check_positive(name, t_end, T_END_MAX)


def check_scheme(scheme, name="scheme"):
    if scheme is not None and scheme not in SCHEMES:
        raise ValueError(f"{name}={scheme!r} is not known; {name} must be one of "
                         f"{', '.join(SCHEMES)}")
    return scheme


def check_param_fields(values: dict, label=None) -> dict:
    """Each given `Params` field on its own (its range); unknown names are refused.
    ``label(name)``: how the caller names the field (the command line: its flag), put
    before the error."""
    known = {f.name for f in fields(Params)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"unknown parameter(s) {unknown}; known: {sorted(known)}")
    for name, value in values.items():
        try:
            Params(**{name: value})
        except ValueError as e:
            if label is None:
                raise
            raise ValueError(f"{label(name)}: {e}") from None
    return dict(values)


def steps_needed(t_end: float, params) -> int:
    """Steps of a run to ``t_end``: exactly, at a fixed dt; at least, with adaptive_dt.

    The one place the step count is computed (the driver's loop and the command line's
    step budget both ask here)."""
    return int(math.ceil(t_end / params.dt - 1e-9))


#: most steps of one run at a fixed dt the engine takes (`mps.driver.simulate.run`; the
#: command line's ``--max-steps`` budget is smaller)
STEPS_MAX = 10 ** 8


def check_steps(t_end: float, params, max_steps: int = STEPS_MAX, *, flags: bool = False,
                one_step: bool = True) -> int:
    """``t_end`` against the time step ``params.dt``, the one place it is checked (the
    command line before any work, the driver before a run): at least one step
    (``one_step``) and at most ``max_steps`` steps (with ``adaptive_dt``, dt is the
    largest step, so the count is a lower bound).  Returns the steps at dt
    (`steps_needed`).  ``flags``: the message names the command line's flags.  Raises
    ``ValueError`` naming t_end, dt and the budget."""
    t, d, m = ("--t-end", "--dt", "--max-steps") if flags else ("t_end", "dt", "max_steps")
    if one_step and t_end < params.dt * (1 - 1e-9):
        raise ValueError(f"{t}: t_end={t_end:g} s is shorter than one time step "
                         f"(dt={params.dt:g} s); t_end must be at least dt")
    steps = steps_needed(t_end, params)
    if steps > max_steps:
        least = " at least" if params.adaptive_dt else ""
        raise ValueError(f"{t} {t_end:g} s at {d} {params.dt:g} s needs{least} "
                         f"{steps:,} steps, over the step budget of {max_steps:,}: raise "
                         f"{m}, raise {d} or shorten {t}")
    return steps


# ----------------------------------------------------------------------------------------
def _frozen(d) -> tuple:
    return tuple(sorted((d or {}).items()))


@dataclass(frozen=True)
class RunSpec:
    """One run (or one ensemble of K runs), as plain hashable data.

    ``options`` and ``params`` are sorted (name, value) tuples (see `options_dict`,
    `params_dict`): the scene's own options (`mps.scenes.registry.SceneOption`) and the
    `Params` fields given to its factory.  ``changes``: `Params` fields applied to the
    built scene (`Scene.with_params`: e.g. a scheme of `mps.params.SCHEMES`; the factory's
    own refusals do not see them).
    ``t_end`` [s]; ``backend`` 'auto', 'numpy' or 'numba'; ``count`` K runs (1: a single
    run), ``seed`` and ``jitter`` (units of l0) the ensemble's perturbation
    (`mps.ensemble.member`).  Make one with `make_spec`, which checks everything."""
    scene: str
    options: tuple = ()
    params: tuple = ()
    changes: tuple = ()
    t_end: float = 1.0
    backend: str = "auto"
    count: int = 1
    seed: int = 0
    jitter: float = JITTER

    @property
    def options_dict(self) -> dict:
        return dict(self.options)

    @property
    def params_dict(self) -> dict:
        return dict(self.params)

    @property
    def changes_dict(self) -> dict:
        return dict(self.changes)

    def entry(self):
        """The scene's `mps.scenes.registry.SceneEntry`."""
        from mps.scenes.registry import get
        return get(self.scene)

    def build(self):
        """The run's scene (unperturbed: member 0 of an ensemble), built through the
        registry, with ``changes`` applied."""
        built = self.entry().build(self.options_dict, self.params_dict)
        if self.changes:
            built = built.with_params(**self.changes_dict)
        return built

    def with_(self, **changes) -> "RunSpec":
        """A checked copy: ``options``/``params`` given as dicts replace (not merge)."""
        d = self.to_dict()
        d.update(changes)
        return make_spec(**d)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["options"], d["params"] = self.options_dict, self.params_dict
        d["changes"] = self.changes_dict
        return d

    @classmethod
    def from_dict(cls, d) -> "RunSpec":
        return make_spec(**d)

    def key(self) -> str:
        """The spec's one cache key: SHA-256 (32 hex digits) of its canonical JSON."""
        text = json.dumps(self.to_dict(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:32]


def make_spec(scene, options=None, params=None, *, changes=None, scheme=None, t_end=None,
              backend="auto", count=1, seed=0, jitter=JITTER, label=None) -> RunSpec:
    """Build and check a `RunSpec` (the one function that does).

    ``scene``: a registry name; ``options``: its own options, each checked by its
    `SceneOption` (unknown ones refused); ``params``: `Params` fields for the factory,
    each checked against its range; ``changes``: `Params` fields applied to the built
    scene, on top of those of ``scheme`` (a name of `mps.params.SCHEMES`); ``t_end`` None: the scene's default for these options.
    ``label(name)``: how the caller names a `Params` field in an error (the command line:
    its flag, `mps.cli.flags.flag_of`).
    Raises ``ValueError`` naming the parameter and its allowed range."""
    from mps.scenes.registry import get
    entry = get(scene)
    for name, value in (("options", options), ("params", params), ("changes", changes)):
        if value is not None and not isinstance(value, Mapping):
            raise ValueError(f"{name}={value!r}: must be a dict of names to values (or None), "
                             f"not {type(value).__name__}")
    options = dict(options or {})
    known = {o.name: o for o in entry.options}
    unknown = set(options) - set(known)
    if unknown:
        raise ValueError(f"scene {entry.name!r} has no parameter(s) {sorted(unknown)}; "
                         f"known: {sorted(known)}")
    options = {k: known[k].check(v) for k, v in options.items()}
    params = check_param_fields(dict(params or {}), label)
    changes = check_param_fields({**SCHEMES[check_scheme(scheme)], **(changes or {})}
                                 if scheme is not None else dict(changes or {}))
    t_end = check_t_end(entry.t_end(options) if t_end is None else t_end)
    if backend not in BACKENDS:
        raise ValueError(f"backend={backend!r} is not known; backend must be one of "
                         f"{', '.join(BACKENDS)}")
    return RunSpec(scene=entry.name, options=_frozen(options), params=_frozen(params),
                   changes=_frozen(changes), t_end=float(t_end), backend=backend,
                   count=check_count(count), seed=check_seed(seed),
                   jitter=check_jitter(jitter))


#: the keywords of `class_spec` and `weir_spec` that are the spec's own (not the scene's)
SPEC_KEYS = frozenset({"t_end", "backend", "count", "seed", "jitter", "changes", "scheme"})


def class_spec(slope_deg: float = 10.0, pond: bool = True, **changes) -> RunSpec:
    """The class scene (`mps.scenes.weir.class_scene`) as a spec of the registry's
    ``weir``: its reduced resolution `CLASS_SCENE`; another ``l0`` scales the largest step
    as `class_scene` does unless ``dt`` is given.  ``changes`` may also hold the spec's
    own fields (``t_end``, ``backend``, ``count``, ``seed``, ``jitter``, ``changes``,
    ``scheme``)."""
    from mps.scenes.weir import CLASS_SCENE, class_dt
    spec_keys = SPEC_KEYS
    own = {k: changes.pop(k) for k in list(changes) if k in spec_keys}
    kw = dict(CLASS_SCENE)
    if "l0" in changes and "dt" not in changes:
        kw["dt"] = class_dt(changes["l0"])
    kw.update(changes)
    return weir_spec(slope_deg=slope_deg, pond=pond, **kw, **own)


def weir_spec(**kw) -> RunSpec:
    """A spec of the registry's ``weir`` from one flat set of keywords (its options, the
    `Params` fields, the spec's own fields), as `mps.scenes.weir.weir_surge` takes them."""
    from mps.scenes.registry import get
    names = {o.name for o in get("weir").options}
    spec_keys = SPEC_KEYS
    own = {k: kw.pop(k) for k in list(kw) if k in spec_keys}
    options = {k: v for k, v in kw.items() if k in names}
    params = {k: v for k, v in kw.items() if k not in names}
    return make_spec("weir", options, params, **own)


#: the two weir scenes by the names the sweep's ``--scene`` and the records written before
#: the run spec use (``scene`` + ``scene_kwargs`` + ``params``)
NAMED = {"weir_surge": weir_spec, "class_scene": class_spec}


def named_spec(scene: str, scene_kwargs=None, *, params=None, t_end=3.0, count=1, seed=0,
               jitter=JITTER, backend="numba") -> RunSpec:
    """The spec of ``scene(**scene_kwargs)`` with the `Params` overrides ``params`` applied to
    the built scene, for a name of `NAMED`: how a sweep's ``--scene`` and a record written
    before the run spec (a member's ``scene``, ``scene_kwargs``, ``params``) name a run."""
    if scene not in NAMED:
        raise ValueError(f"scene={scene!r} is not known; scene must be one of "
                         f"{', '.join(NAMED)}")
    return NAMED[scene](**dict(scene_kwargs or {}), changes=dict(params or {}), t_end=t_end,
                        count=count, seed=seed, jitter=jitter, backend=backend)


def build_scene(spec: RunSpec):
    """The scene of ``spec`` (`RunSpec.build`)."""
    return spec.build()


__all__ = ["RunSpec", "make_spec", "class_spec", "weir_spec", "build_scene", "steps_needed",
           "check_steps", "STEPS_MAX",
           "check_count", "check_seed", "check_jitter", "check_t_end", "JITTER"]
