"""Pressure schemes as registered objects (as SPlisHSPlasH registers its methods).

A PPE source term is one module of this package holding one `SourceTerm`: its numpy
function (the reference, what `mps.physics.step.pressure_source` calls), what the fused
compiled kernel computes for it (`mps.fast.stages.number_density_and_source`: the textbook
or the mixed source, serial or on threads) and the compiled kernel that replaces or
completes that (in place, after the fused kernel; None if nothing), and the `Params`
fields it reads.  `mps.schemes.table` lists them by name; `source_term` finds one.

Adding a source term: a module here with its ``TERM`` and one line in
``table.SOURCE_TERMS``; `Params.source` accepts it, both backends run it.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Callable

from mps.schemes.table import (COMPRESSIBILITY_FORMS, GRADIENTS, LAPLACIANS, SCHEMES,  # noqa: F401
                               SOURCE_TERMS, SOURCES)


@dataclass(frozen=True)
class SourceTerm:
    """One PPE source term (the right-hand side b of Eq. (8)).

    ``numpy(pairs_lap, bc, n_star, kind, vel_star, params, consts, dt) -> b``: the numpy
    reference (``pairs_lap`` holds the non-dummy pairs within re_lap).
    ``fused``: the source the fused compiled kernel computes ('textbook' or 'mixed').
    ``compiled(pos, vel, kind, bc, off, offn, nbr, inv, params, consts, dt, n_star, b)``:
    the compiled stage that then rewrites the inner rows of ``b`` in place, or None.
    ``reads``: the `Params` fields the term uses besides dt (for the docs and the menu).
    What the term is in words is its line in the table (`table.source_doc`)."""
    name: str
    numpy: Callable
    fused: str = "textbook"
    compiled: Callable | None = None
    reads: tuple = field(default=())


def source_term(name: str) -> SourceTerm:
    """The `SourceTerm` registered as ``name`` in ``table.SOURCE_TERMS``."""
    line = SOURCE_TERMS.get(name) if isinstance(name, str) else None
    if line is None:
        raise ValueError(f"source={name!r} is not allowed; source must be one of "
                         f"{', '.join(repr(s) for s in SOURCE_TERMS)}")
    module, _, obj = line[0].partition(":")
    return getattr(importlib.import_module(module), obj)
