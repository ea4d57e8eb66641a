"""The table of pressure schemes: every PPE source term by name, and the other choices.

One line per source term: its `Params.source` name, the ``"module:NAME"`` of its
`mps.schemes.SourceTerm` (numpy function, compiled kernel, the `Params` fields it reads)
and what it is in a few words.  `mps.params.Params` takes its ``source`` choices from here
(``SOURCES`` is a live view of this table) and its help text (`source_doc`), and so do the
command line, the dashboard's menu (`SCHEMES`), the sweep and the tests.  A new source
term is one module in `mps/schemes/` and one line here (then paste the regenerated
parameter table into README.md: `python -c "from mps.params import parameter_table;
print(parameter_table())"`, which tests/test_readme.py compares).
"""
from __future__ import annotations

#: PPE source terms (`Params.source`): name -> ("module:object" of its `SourceTerm`,
#: what it is)
SOURCE_TERMS = {
    "textbook": ("mps.schemes.textbook:TERM", "gamma/dt^2 (n*-n0)/n0"),
    "mixed": ("mps.schemes.mixed:TERM", "Tanaka & Masunaga (2010) density + divergence mix"),
    "hs": ("mps.schemes.hs:TERM",
           "Khayyer & Gotoh (2009) higher-order source (Dn/Dt)*/(n0 dt)"),
    "hs-ecs": ("mps.schemes.hs_ecs:TERM", "hs + their error-compensating source (2011)"),
}
#: the source names, in table order (a live view: `Params` checks against the table)
SOURCES = SOURCE_TERMS.keys()


def source_doc() -> str:
    """``Params.source``'s help: every term of the table as 'name' = what it is."""
    return "; ".join(f"{name!r} = {what}" for name, (_, what) in SOURCE_TERMS.items())


#: pressure gradients (`Params.gradient`; `mps.physics.operators.gradient`, `gradient_cmps`)
GRADIENTS = ("textbook", "cmps")
#: forms of the compressibility term (`Params.compressibility_form`;
#: `mps.physics.pressure.assemble`, `quasi_compressible_term`)
COMPRESSIBILITY_FORMS = ("textbook", "quasi-compressible")
#: the PPE's Laplacian (`Params.laplacian`; `mps.physics.operators.laplacian_coefficients`)
LAPLACIANS = ("textbook", "higher-order")

#: The pressure schemes by name: the changes to `Params` each one makes (the benchmark's
#: scheme table, the dashboard's menu, the stability and hard-case tests use these names)
SCHEMES = {
    "textbook": dict(),
    "mixed+QC": dict(source="mixed", mixed_weight=0.02, compressibility=1e-7),
    "mixed+QC-partner": dict(source="mixed", mixed_weight=0.02, compressibility=1e-7,
                             compressibility_form="quasi-compressible"),
    "hs": dict(source="hs"),
    "hs-ecs": dict(source="hs-ecs"),
    "textbook+CMPS": dict(gradient="cmps"),
    "hs-ecs+HL": dict(source="hs-ecs", laplacian="higher-order"),
    "hs-ecs+HL+CMPS": dict(source="hs-ecs", laplacian="higher-order", gradient="cmps"),
}
