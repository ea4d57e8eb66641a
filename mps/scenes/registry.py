"""The scene registry: every scene module declares its scenes as data, found by name.

A scene module (any module of `mps.scenes`) lists its runnable scenes in a module-level
tuple ``SCENES`` of `SceneEntry`: the scene's name, its factory, its own parameters
(`SceneOption`: name, default, range, help) and its default simulated time.  `scenes`
finds them all (as pyro2 finds its problems: by looking, not by a list to keep up to
date), so a new scene module is a new command of ``python -m mps`` without touching the
command line.  The numerical parameters (`mps.params.Params`) are not repeated here: every
factory takes them as keywords.

Nothing here knows the command line; the command line reads this.
"""
from __future__ import annotations

import importlib
import math
import pkgutil
from dataclasses import dataclass, field
from typing import Any, Callable

from mps.params import check_positive, check_range


@dataclass(frozen=True)
class SceneOption:
    """One parameter of a scene that is not a `Params` field (a dimension, a switch).

    ``name`` is the factory's keyword; ``flag`` its command-line spelling when that is not
    the name with dashes (``slope`` for ``slope_deg``).  ``default`` None means "the
    factory decides" (``default_text`` says what it does).  Numbers are checked against
    [lo, hi] (``lo_open``: lo itself excluded); ``choices`` lists allowed strings.
    """
    name: str
    default: Any
    help: str
    type: type = float
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    choices: tuple | None = None
    flag: str | None = None
    default_text: str | None = None

    @property
    def flag_name(self) -> str:
        return self.flag or self.name.replace("_", "-")

    def range_text(self) -> str:
        if self.choices is not None:
            return "one of " + ", ".join(self.choices)
        if self.type is bool:
            return "on or off"
        if self.lo is None and self.hi is None:
            return ""
        left = "(" if self.lo_open else "["
        hi = "inf" if self.hi is None else f"{self.hi:g}"
        return f"{left}{self.lo:g}, {hi}]"

    def check(self, value):
        """``value`` if allowed (None is allowed when the default is None), else
        ``ValueError`` naming the parameter and its allowed range."""
        if value is None and self.default is None:
            return None
        if self.type is tuple:                     # a list of numbers, each in range
            if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
                raise ValueError(f"{self.name}={value!r} must be a list of numbers in "
                                 f"{self.range_text()}")
            items = list(value)
            if not items:
                raise ValueError(f"{self.name}=[] must list at least one number in "
                                 f"{self.range_text()}")
            return tuple(check_range(self.name, v, -math.inf if self.lo is None else self.lo,
                                     math.inf if self.hi is None else self.hi)
                         for v in items)
        if self.choices is not None:
            if value not in self.choices:
                raise ValueError(f"{self.name}={value!r} is not known; {self.name} must be "
                                 f"{self.range_text()}")
            return value
        if self.type is bool:
            if not isinstance(value, bool):
                raise ValueError(f"{self.name}={value!r} must be True or False")
            return value
        if self.type is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"{self.name}={value!r} must be a whole number in "
                                 f"{self.range_text()}")
            if (self.lo is not None and value < self.lo) or (self.hi is not None and
                                                             value > self.hi):
                raise ValueError(f"{self.name}={value!r} is out of range; {self.name} must "
                                 f"be in {self.range_text()}")
            return value
        if self.lo == 0 and self.lo_open:
            return check_positive(self.name, value, self.hi)
        return check_range(self.name, value, -math.inf if self.lo is None else self.lo,
                           math.inf if self.hi is None else self.hi)


@dataclass(frozen=True)
class SceneEntry:
    """A runnable scene: ``factory(**options, **params) -> Scene``.

    ``options``: the scene's own parameters.  ``t_end(options) -> float``: the default
    simulated time [s] given the options (``t_end_text`` says it in words).
    ``param_defaults``: what the factory uses for a `Params` field left out, in words
    (e.g. ``{"l0": "0.02 m, the paper's"}``), for help texts.
    """
    name: str
    help: str
    factory: Callable
    options: tuple = ()
    t_end: Callable[[dict], float] = field(default=lambda options: 1.0)
    t_end_text: str = ""
    param_defaults: dict = field(default_factory=dict)

    def build(self, options: dict, params: dict):
        """Check ``options`` and build the scene (``params``: `Params` fields)."""
        known = {o.name: o for o in self.options}
        unknown = set(options) - set(known)
        if unknown:
            raise ValueError(f"scene {self.name!r} has no parameter(s) {sorted(unknown)}; "
                             f"known: {sorted(known)}")
        checked = {k: known[k].check(v) for k, v in options.items()}
        return self.factory(**checked, **params)


def scenes() -> dict[str, SceneEntry]:
    """Every scene declared by a module of `mps.scenes`, by name (in module order).

    A module that fails to import raises: a broken scene is an error, not a missing
    command."""
    import mps.scenes as pkg
    found = {}
    for mod in sorted(m.name for m in pkgutil.iter_modules(pkg.__path__)):
        if mod == "registry":
            continue
        module = importlib.import_module(f"mps.scenes.{mod}")
        for entry in getattr(module, "SCENES", ()):
            if entry.name in found:
                raise ValueError(f"scene name {entry.name!r} is declared twice "
                                 f"(mps.scenes.{mod})")
            found[entry.name] = entry
    return found


def get(name: str) -> SceneEntry:
    """The scene called ``name``; ``ValueError`` lists the known ones."""
    known = scenes()
    if name not in known:
        raise ValueError(f"scene={name!r} is not known; scene must be one of "
                         f"{', '.join(known)}")
    return known[name]
