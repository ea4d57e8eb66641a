"""Run parameters of the MPS engine: one frozen dataclass, every default documented.

Each field carries, in its metadata, a one-line description (``doc``), where the default
comes from (``source``) and the allowed range (``range``, closed unless a bound is marked
open).  The README's parameter table and the dashboard's limits are generated from this
metadata (`parameter_table`), so there is one place that says what a parameter means.

All quantities are SI: metres, seconds, kilograms, pascals.
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field, fields, asdict, replace

TEXTBOOK = ("Koshizuka, Shibata, Murotani, Introduction to Particle Methods (Maruzen 2014), "
            "sample program")
PAPER = "Arai, Murata, Kanehara (Meijo University), the surge-over-a-weir paper, Section 3"

#: PPE source terms (`Params.source`), pressure gradients (`Params.gradient`), forms
#: of the compressibility term (`Params.compressibility_form`), the PPE's Laplacian
#: (`Params.laplacian`) and the named pressure schemes (`SCHEMES`: the changes to `Params`
#: each makes; the benchmark's scheme table, the dashboard's menu, the stability and
#: hard-case tests use these names): one table, `mps.schemes.table`; see mps/schemes/
#: for each source term's equation
from mps.schemes.table import (COMPRESSIBILITY_FORMS, GRADIENTS, LAPLACIANS,  # noqa: E402
                               SCHEMES, SOURCES, source_doc)
#: the textbook program's artificial compressibility [1/Pa]
TEXTBOOK_COMPRESSIBILITY = 0.45e-9


#: Recommended presets by name (`Params.preset`): each is one of the named schemes above;
#: README.md ("Which pressure scheme") says why, from the scheme table (results/schemes.json):
#: 'accurate' is the textbook scheme, the only one within every validation bound there
PRESETS = {"accurate": "textbook"}


def _p(default, doc, source, lo=None, hi=None, lo_open=False, hi_open=False, choices=None):
    return field(default=default, metadata=dict(doc=doc, source=source, lo=lo, hi=hi,
                                                lo_open=lo_open, hi_open=hi_open,
                                                choices=choices))


@dataclass(frozen=True)
class Params:
    """Numerical and physical parameters of one run (SI units).

    The defaults are the textbook program's, which the paper's code was based on; see each
    field's ``metadata['source']``.  Construct with keywords; invalid values raise
    ``ValueError`` naming the parameter and its allowed range.
    """

    l0: float = _p(0.025, "particle size (initial lattice spacing) [m]", TEXTBOOK,
                   0.0, 1.0, lo_open=True)
    dt: float = _p(0.001, "time step; the maximum time step when adaptive_dt is on [s]",
                   TEXTBOOK + "; the paper uses the same", 0.0, 0.1, lo_open=True)
    nu: float = _p(1.0e-6, "kinematic viscosity [m^2/s]", PAPER + " (clear water)", 0.0, 1.0)
    rho: float = _p(1000.0, "fluid density [kg/m^3]", TEXTBOOK, 0.0, 1.0e5, lo_open=True)
    g: float = _p(9.81, "magnitude of gravity [m/s^2]; the scene gives its direction",
                  TEXTBOOK, 0.0, 100.0)
    re_n_ratio: float = _p(2.1, "influence radius of number density and gradient, in l0",
                           PAPER + " / " + TEXTBOOK, 1.0, 5.0, lo_open=True)
    re_lap_ratio: float = _p(3.1, "influence radius of the Laplacian, in l0",
                             PAPER + " / " + TEXTBOOK, 1.0, 5.0, lo_open=True)
    beta: float = _p(0.97, "free-surface threshold: n* < beta n0 is free surface", TEXTBOOK,
                     0.0, 1.0, lo_open=True, hi_open=True)
    collision_ratio: float = _p(0.5, "collision distance, in l0", TEXTBOOK, 0.0, 1.0)
    restitution: float = _p(0.2, "coefficient of restitution of the collision model", TEXTBOOK,
                            0.0, 1.0)
    gamma: float = _p(0.2, "relaxation of the PPE source term (1.0 is Eq. (8) as printed)",
                      TEXTBOOK, 0.0, 1.0, lo_open=True)
    compressibility: float = _p(TEXTBOOK_COMPRESSIBILITY, "artificial compressibility; adds c/dt^2 to the "
                                "PPE diagonal [1/Pa]", TEXTBOOK, 0.0, 1.0e-3)
    source: str = _p("textbook", "PPE source term: " + source_doc(),
                     TEXTBOOK + "; Tanaka & Masunaga, J. Comput. Phys. 229 (2010); "
                     "Khayyer & Gotoh, Coastal Eng. 56 (2009) 419-440 and J. Comput. Phys. "
                     "230 (2011) 3093-3118", choices=SOURCES)
    gradient: str = _p("textbook", "pressure gradient: 'textbook' = Eq. (3) with "
                       "(P_j - P-hat_i); 'cmps' = Khayyer & Gotoh's antisymmetric, "
                       "momentum-conserving form with (P_i + P_j), exact for a linear "
                       "field like (3) (the quoted form that also subtracts P-hat_i + "
                       "P-hat_j has no gradient for one: see operators.gradient_cmps)",
                       TEXTBOOK + "; Khayyer & Gotoh, Coastal Eng. J. 50 (2008) 179-207",
                       choices=GRADIENTS)
    compressibility_form: str = _p("textbook", "'textbook' = c/dt^2 P^{k+1} on the PPE "
                                   "diagonal only (the target density n0 (1 + c P): a "
                                   "steady pressure depends on c); 'quasi-compressible' = "
                                   "c (P^{k+1} - P^k)/dt^2, the discretised c DP/Dt (a "
                                   "steady pressure is the incompressible one at any c, dt)",
                                   TEXTBOOK + "; the quasi-compressible form: this project",
                                   choices=COMPRESSIBILITY_FORMS)
    laplacian: str = _p("textbook", "Laplacian of the PPE's matrix: 'textbook' = Eq. (6); "
                        "'higher-order' = Khayyer & Gotoh's higher-order Laplacian "
                        "(1/n0) sum (P_j - P_i) 3 re/r^3 (see "
                        "operators.laplacian_coefficients); the viscosity keeps (6)",
                        TEXTBOOK + "; Khayyer & Gotoh, Applied Ocean Research 32 (2010) "
                        "124-131", choices=LAPLACIANS)
    mixed_weight: float = _p(0.01, "weight of the density term in the 'mixed' source "
                             "(Tanaka & Masunaga 2010 use about 0.01; 0.02 with "
                             "compressibility=1e-7 meets the still-tank target: "
                             "benchmarks.cases.ACCURATE; on the paper's weir scene at a "
                             "fixed 1 ms it stops unstable near 1.43 s at 0.01 and 0.2 "
                             "alike, 2.0 s with ACCURATE: use adaptive_dt there; the weir "
                             "scene refuses the fixed step at l0 <= 0.02 m)",
                             "Tanaka & Masunaga, J. Comput. Phys. 229 (2010)", 0.0, 1.0)
    cg_tol: float = _p(1.0e-8, "relative residual at which the pressure CG stops",
                       "this project (the textbook solves exactly)", 1.0e-14, 1.0e-1)
    cg_maxiter: int = _p(2000, "iteration cap of the pressure CG; exceeding it is an error",
                         "this project", 1, 10**7)
    adaptive_dt: bool = _p(False, "choose dt each step from the Courant limit, under dt",
                           "this project")
    courant: float = _p(0.2, "target Courant number max|u| dt / l0 of the adaptive step",
                        "this project (a common MPS choice)", 0.0, 1.0, lo_open=True)
    courant_stop: float = _p(1.0, "a step whose Courant number exceeds this stops the run",
                             "this project: a particle must not move more than l0 a step",
                             0.0, 10.0, lo_open=True)
    idle_walls: bool = _p(False, "leave wall and dummy particles with no fluid within "
                          "re_lap out of every loop until water comes near", "this project")
    max_particles: int = _p(400_000, "refuse scenes with more particles than this",
                            "this project (memory guard)", 1, 10**8)

    def __post_init__(self):
        for f in fields(self):
            _check(f, getattr(self, f.name))

    # Derived radii ---------------------------------------------------------------
    @property
    def re_n(self) -> float:
        """Influence radius of number density and gradient, Eq. (5) with 2.1 l0 [m]."""
        return self.re_n_ratio * self.l0

    @property
    def re_lap(self) -> float:
        """Influence radius of the Laplacian, Eq. (6) with 3.1 l0 [m]."""
        return self.re_lap_ratio * self.l0

    @property
    def collision_distance(self) -> float:
        return self.collision_ratio * self.l0

    @classmethod
    def preset(cls, name: str, **changes) -> "Params":
        """The parameters of a recommended preset (`PRESETS`: ``"accurate"``), with
        ``changes`` on top; an unknown name is a ``ValueError`` naming the presets."""
        if name not in PRESETS:
            raise ValueError(f"preset={name!r} is not known; preset must be one of "
                             f"{', '.join(repr(k) for k in PRESETS)}")
        return cls(**{**SCHEMES[PRESETS[name]], **changes})

    def replace(self, **changes) -> "Params":
        """A copy with some fields changed (validated again)."""
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            raise ValueError(f"unknown parameter(s) {sorted(unknown)}; known: "
                             f"{[f.name for f in fields(self)]}")
        return replace(self, **changes)

    def to_dict(self) -> dict:
        return asdict(self)


def _range_text(md):
    if md["choices"] is not None:
        return "one of " + ", ".join(repr(c) for c in md["choices"])
    lo, hi = md["lo"], md["hi"]
    if lo is None and hi is None:
        return "True or False"
    left = "(" if md["lo_open"] else "["
    right = ")" if md["hi_open"] else "]"
    return f"{left}{lo:g}, {hi:g}{right}"


def _check(f, value):
    md = f.metadata
    name = f.name
    if md["choices"] is not None:
        if value not in md["choices"]:
            raise ValueError(f"{name}={value!r} is not allowed; {name} must be "
                             f"{_range_text(md)}")
        return
    if f.type in ("bool", bool):
        if not isinstance(value, bool):
            raise ValueError(f"{name}={value!r} must be True or False")
        return
    if isinstance(value, bool) or not isinstance(value, (numbers.Integral, float)):
        raise ValueError(f"{name}={value!r} must be a number in {_range_text(md)}")
    if f.type in ("int", int):
        _check_whole(name, value, md)
        return
    if not math.isfinite(value):
        raise ValueError(f"{name}={value!r} must be a finite number in {_range_text(md)}")
    lo, hi = md["lo"], md["hi"]
    bad = ((lo is not None and (value < lo or (md["lo_open"] and value == lo))) or
           (hi is not None and (value > hi or (md["hi_open"] and value == hi))))
    if bad:
        raise ValueError(f"{name}={value!r} is out of range; {name} must be in "
                         f"{_range_text(md)} ({md['doc']})")


def _check_whole(name, value, md):
    """An integer field: an int (not a float such as 2000.0), within its range; compared
    as integers, so a huge one (10**400) is out of range rather than an OverflowError."""
    if not isinstance(value, numbers.Integral):
        raise ValueError(f"{name}={value!r} must be a whole number (an int, not "
                         f"{type(value).__name__}) in {_range_text(md)}")
    lo, hi = md["lo"], md["hi"]
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        shown = value if abs(value) < 10**30 else f"a {len(str(abs(value)))}-digit number"
        raise ValueError(f"{name}={shown} is out of range; {name} must be in "
                         f"{_range_text(md)} ({md['doc']})")


def check_positive(name: str, value, hi: float | None = None, allow_zero=False) -> float:
    """Validate a scene dimension or a time: a finite number > 0 (or >= 0), below ``hi``.

    Raises ``ValueError`` naming the parameter and the allowed range.
    """
    rng = f"{'[' if allow_zero else '('}0, {hi if hi is not None else 'inf'}]"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name}={value!r} must be a number in {rng}")
    if not math.isfinite(value) or value < 0 or (value == 0 and not allow_zero) or \
            (hi is not None and value > hi):
        raise ValueError(f"{name}={value!r} is out of range; {name} must be in {rng}")
    return float(value)


def check_range(name: str, value, lo: float, hi: float) -> float:
    """Validate a finite number in [lo, hi]; ``ValueError`` names the parameter and range."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name}={value!r} must be a number in [{lo:g}, {hi:g}]")
    if not math.isfinite(value) or value < lo or value > hi:
        raise ValueError(f"{name}={value!r} is out of range; {name} must be in "
                         f"[{lo:g}, {hi:g}]")
    return float(value)


def parameter_table() -> str:
    """Markdown table of every parameter: name, default, range, meaning, source."""
    rows = ["| parameter | default | allowed | meaning | source of the default |",
            "|---|---|---|---|---|"]
    for f in fields(Params):
        md = f.metadata
        rows.append(f"| `{f.name}` | `{f.default!r}` | {_range_text(md)} | {md['doc']} | "
                    f"{md['source']} |")
    return "\n".join(rows)
