"""Issue 27, findings 3 and 8: the API refuses like the command line, and values that
underflow are kept (or said).

Against the code before this change (ead98e7): ``run(None, 0.1)``, ``run("weir", 0.1)``
and ``run(scene, 0.01, params={...})`` ended in AttributeError; ``Params(max_particles=
10**400)`` in OverflowError; a short kind array and huge coordinates in numpy errors; a
scene of kinds 7 and one of 0 particles finished "ok"; one-column positions ran 2000 CG
iterations to "residual nan"; ``Params(cg_maxiter=2000.0)`` stored a float; ``--rho
1e-300`` stored every pressure as 0 (float32 underflow) without a word.
"""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from mps.cli.main import main as cli_main
from mps.driver.simulate import run
from mps.output.fields import field_warnings, stored
from mps.output.result import Result
from mps.params import Params
from mps.scenes.tank import hydrostatic_tank


@pytest.fixture(scope="module")
def scene():
    return hydrostatic_tank(l0=0.05)


def _with(scene, **arrays):
    return dataclasses.replace(scene, **arrays)


def _bad_scenes(s):
    n = s.n
    return {
        "None": (None, "scene"),
        "a name": ("weir", "scene='weir'"),
        "a dict": ({"pos": s.pos}, "scene must be"),
        "short kind": (_with(s, kind=s.kind[:-3]), "scene.kind"),
        "huge coordinates": (_with(s, pos=s.pos * 1e300), "scene.pos"),
        "NaN position": (_with(s, pos=np.where(np.arange(n)[:, None] == 3, np.nan, s.pos)),
                         "scene.pos"),
        "string positions": (_with(s, pos=s.pos.astype(str)), "scene.pos"),
        "all kinds 7": (_with(s, kind=np.full(n, 7, dtype=np.int8)), "scene.kind"),
        "0 particles": (_with(s, pos=s.pos[:0], vel=s.vel[:0], kind=s.kind[:0],
                              group=s.group[:0]), "0 particles"),
        "one-column positions": (_with(s, pos=s.pos[:, :1]), "scene.pos"),
        "short velocities": (_with(s, vel=s.vel[:-1]), "scene.vel"),
        "float kinds": (_with(s, kind=s.kind.astype(float)), "scene.kind"),
    }


@pytest.mark.parametrize("case", list(_bad_scenes(hydrostatic_tank(l0=0.05))))
def test_run_refuses_a_bad_scene_naming_it(scene, case):
    bad, words = _bad_scenes(scene)[case]
    with pytest.raises(ValueError, match=None) as e:
        run(bad, 0.01, backend="numpy")
    assert words in str(e.value), str(e.value)


def test_run_refuses_params_that_are_not_params(scene):
    with pytest.raises(ValueError, match="params must be a mps.params.Params"):
        run(scene, 0.01, params={"dt": 0.001}, backend="numpy")
    with pytest.raises(ValueError, match="params"):
        run(scene, 0.01, params="fast", backend="numpy")


@pytest.mark.parametrize("kw, words", [
    (dict(max_particles=10 ** 400), "max_particles"),
    (dict(cg_maxiter=2000.0), "cg_maxiter"),
    (dict(cg_maxiter="2000"), "cg_maxiter"),
    (dict(max_particles=1.5), "max_particles"),
    (dict(max_particles=-10 ** 400), "max_particles"),
])
def test_integer_fields_refuse_floats_and_huge_values(kw, words):
    with pytest.raises(ValueError) as e:
        Params(**kw)
    assert words in str(e.value)


def test_integer_fields_take_ints_of_numpy_too():
    assert Params(cg_maxiter=np.int64(500)).cg_maxiter == 500
    assert isinstance(Params(cg_maxiter=500).cg_maxiter, int)


def test_a_good_scene_still_runs(scene):
    r = run(scene, 0.01, backend="numpy")
    assert r.ok and r.snapshots["p"].dtype == np.float32


def test_stored_keeps_a_field_that_would_underflow_in_float32():
    """The reference is float64 itself: a field below float32's range is kept exactly."""
    p = np.array([0.0, 3e-299, 7e-300])
    assert stored(p).dtype == np.float64 and np.array_equal(stored(p), p)
    q = np.array([0.0, 1.5, 1e-40])             # an ordinary field: float32 (1e-40 rounds)
    assert stored(q).dtype == np.float32
    assert stored(np.zeros(3)).dtype == np.float32


def test_finding3_rho_1e300_keeps_its_pressures(tmp_path, capsys):
    """``--rho 1e-300`` (inside its range): the stored pressures are the run's own, near
    rho g h ~ 1e-298 Pa, not 0.  Reference: the hydrostatic pressure rho g (H - y) at the
    deepest fluid particle, to 30% (the tank's MPS pressure is within a few % of it at
    the default rho; this is the same run scaled by 1e-303)."""
    out = tmp_path / "o"
    code = cli_main(["hydrostatic", "--l0", "0.05", "--t-end", "0.1", "--backend", "numpy",
                     "--quiet", "--rho", "1e-300", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    r = Result.load(out / "result.npz")
    p = r.snapshots["p"][-1]
    fluid = r.snapshots["kind"][-1] == 0
    y = r.snapshots["pos"][-1][fluid, 1]
    depth = float(y.max() - y.min()) + 0.05
    ref = 1e-300 * 9.81 * depth
    assert 0.7 * ref < p[fluid].max() < 1.3 * ref, (p[fluid].max(), ref)
    assert not json.loads((out / "summary.json").read_text())["warnings"]


def test_a_run_whose_fields_are_all_zero_says_so(tmp_path, capsys):
    """rho = g = 1e-300: pressures underflow even in float64 (rho g ~ 1e-600): said in
    the summary's warnings and on stderr."""
    out = tmp_path / "o"
    code = cli_main(["hydrostatic", "--l0", "0.05", "--t-end", "0.1", "--backend", "numpy",
                     "--quiet", "--rho", "1e-300", "--g", "1e-300", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 0, err
    w = json.loads((out / "summary.json").read_text())["warnings"]
    assert any("pressure" in x and "0 at every frame" in x for x in w), w
    assert "every stored pressure" in err


def test_field_warnings_see_non_finite_fields():
    r = Result(snapshots=dict(t=np.array([0.0, 1.0]), kind=np.zeros((2, 3), np.int8),
                              p=np.array([[0, 0, 0], [1.0, np.nan, 2.0]]),
                              vel=np.ones((2, 3, 2))))
    w = field_warnings(r)
    assert len(w) == 1 and "NaN" in w[0] and "pressure" in w[0]
