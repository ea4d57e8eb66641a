"""Bad input gives a ValueError naming the parameter (and exit 2 on the command line)."""
import math
import subprocess
import sys

import pytest

from mps.params import Params
from mps.scenes import hydrostatic_tank, dam_break
from mps.scenes.weir import weir_surge
from mps.driver.simulate import run, make_backend

NAN, INF = math.nan, math.inf

PARAM_CASES = [
    (dict(l0=0.0), "l0"), (dict(l0=-0.01), "l0"), (dict(l0=NAN), "l0"), (dict(l0=INF), "l0"),
    (dict(dt=0.0), "dt"), (dict(dt=-1e-3), "dt"), (dict(dt=NAN), "dt"), (dict(dt=INF), "dt"),
    (dict(rho=0.0), "rho"), (dict(nu=-1.0), "nu"), (dict(beta=1.0), "beta"),
    (dict(gamma=0.0), "gamma"), (dict(cg_tol=0.0), "cg_tol"), (dict(cg_maxiter=0), "cg_maxiter"),
    (dict(cg_maxiter=2.5), "cg_maxiter"), (dict(source="magic"), "source"),
    (dict(adaptive_dt="yes"), "adaptive_dt"), (dict(courant=0.0), "courant"),
    (dict(restitution=1.5), "restitution"), (dict(l0="0.02"), "l0"),
]


@pytest.mark.parametrize("kw, name", PARAM_CASES, ids=[f"{n}={v}" for (k, n) in PARAM_CASES
                                                       for v in k.values()])
def test_params_reject(kw, name):
    with pytest.raises(ValueError, match=name):
        Params(**kw)


def test_unknown_parameter_is_named():
    with pytest.raises(ValueError, match="unknown parameter.*bogus"):
        Params().replace(bogus=1)


SCENE_CASES = [
    (lambda: hydrostatic_tank(l0=0.0), "l0"),
    (lambda: hydrostatic_tank(height=-0.5), "height"),
    (lambda: hydrostatic_tank(width=NAN), "width"),
    (lambda: hydrostatic_tank(l0=0.8, height=0.5), "l0"),          # particle bigger than water
    (lambda: dam_break("tsunami"), "geometry"),
    (lambda: dam_break(l0=0.3), "l0"),
    (lambda: dam_break(l0=1e-4), "max_particles"),                  # too many particles
    (lambda: dam_break(dt=INF), "dt"),
    (lambda: weir_surge(slope_deg=60), "slope_deg"),
    (lambda: weir_surge(slope_deg=NAN), "slope_deg"),
    (lambda: weir_surge(weir_x=9.95), "weir_x"),
    (lambda: weir_surge(weir_height=0.0, pond=True), "weir_height"),
    (lambda: weir_surge(weir_height=-0.1), "weir_height"),
    (lambda: weir_surge(sections=(4.0, 12.0)), "section"),
    (lambda: weir_surge(x_end=11.0), "x_end"),
    (lambda: weir_surge(pond="yes"), "pond"),
    (lambda: weir_surge(l0=0.001), "max_particles"),
]


@pytest.mark.parametrize("build, name", SCENE_CASES, ids=[n for _, n in SCENE_CASES])
def test_scenes_reject(build, name):
    with pytest.raises(ValueError, match=name):
        build()


def test_particle_limit_message_gives_count_and_memory():
    with pytest.raises(ValueError, match=r"about [\d,]+ particles \(about [\d,]+ MB\)"):
        dam_break(l0=1e-4)


@pytest.mark.parametrize("t_end", [0.0, -1.0, NAN, INF])
def test_run_rejects_bad_t_end(t_end):
    with pytest.raises(ValueError, match="t_end"):
        run(dam_break(l0=0.05), t_end)


def test_unknown_backend_and_solver():
    scene = dam_break(l0=0.05)
    with pytest.raises(ValueError, match="backend"):
        run(scene, 0.01, backend="cuda")
    with pytest.raises(ValueError, match="solver"):
        run(scene, 0.01, solver="magic")


def test_l0_mismatch_is_refused():
    scene = dam_break(l0=0.05)
    with pytest.raises(ValueError, match="l0"):
        run(scene, 0.01, params=scene.params.replace(l0=0.04))


def test_numba_missing(monkeypatch):
    """Without numba: backend='numba' is a clear error, 'auto' falls back with a warning."""
    import mps.driver.simulate as sim
    monkeypatch.setattr(sim, "numba_available", lambda: False)
    scene = dam_break(l0=0.05)
    with pytest.raises(ValueError, match="numba"):
        make_backend("numba", scene, scene.params, None)
    with pytest.warns(RuntimeWarning, match="numba is not installed"):
        r = run(scene, 0.002, backend="auto")
    assert r.meta["backend"] == "numpy"


def test_engine_imports_and_runs_without_numba():
    code = ("import sys; sys.modules['numba'] = None\n"
            "import mps.driver.simulate, mps.scenes\n"
            "r = mps.driver.simulate.run(mps.scenes.dam_break(l0=0.05), 0.006, backend='numpy')\n"
            "print(r.meta['backend'], r.meta['steps'])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["numpy", "3"]


@pytest.mark.parametrize("args, name", [
    (["dam-break", "--l0", "-1"], "l0"),
    (["dam-break", "--t-end", "nan"], "t_end"),
    (["dam-break", "--backend", "gpu"], "backend"),
    (["hydrostatic", "--height", "0"], "height"),
    (["weir", "--slope", "50", "--l0", "0.05"], "slope_deg"),
])
def test_cli_exit_2_names_the_parameter(tmp_path, args, name):
    out = subprocess.run([sys.executable, "-m", "mps", *args, "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, out.stderr
    assert name in out.stderr
    assert "Traceback" not in out.stderr
