"""A pressure source term is one module plus one table line (`mps.schemes`).

The test adds a throwaway term, 'half': the textbook source halved, as its own module
(a numpy function and a compiled numba kernel, written to a temporary folder) and one line
in `mps.schemes.table.SOURCE_TERMS`; nothing else changes.  Then `Params` accepts it and
both backends run it.  The independent reference: halving b of Eq. (8) is the textbook
source with gamma halved (b = gamma/dt^2 (n*-n0)/n0 is linear in gamma), so a step with
'half' at gamma = 0.2 must give the pressure of a textbook step at gamma = 0.1.  The two
systems differ only by rounding (0.5 x (0.2/dt^2) against 0.1/dt^2), and CG stops at the
relative residual cg_tol = 1e-8, so the pressures agree to 1e-6 of their largest value
(100 times the solver's tolerance); numpy and numba agree to the same bound.  They also
differ from the plain textbook step by far more (a halved source halves the pressure's
driving term), so the term is seen to run.
"""
from __future__ import annotations

import textwrap

import numpy as np
import pytest

from mps.params import Params, SOURCES, parameter_table
from mps.physics.step import Constants, NumpyBackend, State
from mps.scenes import dam_break
from mps.schemes import source_term, table

TERM_FILE = '''
"""A throwaway PPE source for the test: half the textbook source."""
import numpy as np
from numba import njit

from mps.physics import pressure as ppe
from mps.physics.pressure import INNER
from mps.schemes import SourceTerm


def numpy_source(pairs_lap, bc, n_star, kind, vel_star, params, consts, dt):
    return 0.5 * ppe.source_term(bc, n_star, consts.n0_n, dt, params.gamma)


@njit(cache=False)
def _halve(bc, b):
    for i in range(b.shape[0]):
        if bc[i] == INNER:
            b[i] = 0.5 * b[i]


def compiled(pos, vel, kind, bc, off, offn, nbr, inv, params, consts, dt, n_star, b):
    _halve(bc, b)


TERM = SourceTerm("half", numpy_source, fused="textbook", compiled=compiled)
'''

REL = 1e-6


@pytest.fixture
def half_term(tmp_path, monkeypatch):
    (tmp_path / "throwaway_half.py").write_text(textwrap.dedent(TERM_FILE))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(table.SOURCE_TERMS, "half",                          # the one line
                        ("throwaway_half:TERM", "half the textbook source"))
    return "half"


def one_step_pressure(scene, params, backend):
    consts = Constants.of(params)
    st = State(scene.pos.copy(), scene.vel.copy(), np.zeros(scene.n), scene.kind.copy())
    if backend == "numpy":
        be = NumpyBackend(scene, params, consts)
    else:
        from mps.fast import NumbaBackend
        be = NumbaBackend(scene, params, consts)
    for _ in range(3):
        st, _ = be.step(st, params.dt)
    return np.asarray(st.p, dtype=float).copy()


def test_the_table_is_what_params_accepts():
    assert list(SOURCES) == list(table.SOURCE_TERMS)
    for name in SOURCES:
        assert source_term(name).name == name
        Params(source=name)
    with pytest.raises(ValueError, match="source='nope' is not allowed"):
        Params(source="nope")
    with pytest.raises(ValueError, match="source='nope' is not allowed"):
        source_term("nope")


def test_a_new_term_is_one_file_and_one_line_and_runs_on_both_backends(half_term):
    assert Params(source=half_term).source == "half"
    assert "'half'" in parameter_table()
    scene = dam_break("textbook", l0=0.04)
    half = scene.params.replace(source="half")
    reference = scene.params.replace(gamma=scene.params.gamma / 2)
    p = {be: one_step_pressure(scene, half, be) for be in ("numpy", "numba")}
    p_ref = one_step_pressure(scene, reference, "numpy")
    p_textbook = one_step_pressure(scene, scene.params, "numpy")
    scale = float(np.max(np.abs(p_ref)))
    assert scale > 0
    np.testing.assert_allclose(p["numpy"], p_ref, rtol=0, atol=REL * scale)
    np.testing.assert_allclose(p["numba"], p["numpy"], rtol=0, atol=REL * scale)
    # and the term did something: the textbook step's pressure is far from it
    assert np.max(np.abs(p_textbook - p_ref)) > 100 * REL * scale


def test_the_command_line_and_the_sweep_offer_the_new_term(half_term):
    from mps.cli.main import build_parser
    ap = build_parser(external=False)
    assert ap.parse_args(["weir", "--source", "half", "--out", "x"]).source == "half"
    assert ap.parse_args(["sweep", "--source", "half", "--out", "x"]).source == "half"
    with pytest.raises(SystemExit):
        ap.parse_args(["weir", "--source", "quarter", "--out", "x"])


def test_the_throwaway_term_is_gone_after_the_test():
    assert "half" not in SOURCES
    with pytest.raises(ValueError):
        Params(source="half")
