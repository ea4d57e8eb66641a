"""Members that finish (issue 28, item 7): under the adaptive step a step whose Courant
number passes courant_stop is taken again from the same state, shorter; the stop message
names the step rule in force; a member that stopped after both peaks keeps them, marked."""
import numpy as np
import pytest

from mps.driver import simulate
from mps.driver.simulate import run
from mps.errors import SimulationUnstable
from mps.physics.step import StepInfo
from mps.scenes.weir import weir_surge


class SplashBackend:
    """A step that leaves the state as it is and reports a Courant number of 3 for any
    step longer than ``limit`` seconds: a particle the step itself accelerates, which the
    step-start bound |u| + g dt cannot see (every particle is at rest)."""
    name = "splash"

    def __init__(self, limit):
        self.limit, self.dts = limit, []

    def step(self, state, dt):
        self.dts.append(dt)
        c = 3.0 if dt > self.limit else 0.1
        return state.copy(), StepInfo(0, 0.0, c, 0, 1, 0, 0, 1)


@pytest.fixture(scope="module")
def scene():
    return weir_surge(l0=0.1, pond=False)


def test_the_adaptive_step_retries_a_step_that_passes_the_stop(scene):
    b = SplashBackend(limit=4e-4)
    r = run(scene.with_params(adaptive_dt=True, dt=0.001), 0.01, backend=b)
    assert r.meta["status"] == "ok"
    assert r.meta["courant_retries"] >= 1
    taken = np.asarray(r.series["dt"][1:])
    assert np.all(taken <= 4e-4)                 # no step longer than the splash allows
    assert r.series["t"][-1] == pytest.approx(0.01, rel=1e-9)
    assert np.all(np.asarray(r.series["courant"][1:]) <= 1.0)


def test_the_fixed_step_stops_and_names_its_rule(scene):
    b = SplashBackend(limit=4e-4)
    with pytest.raises(SimulationUnstable, match=r"under the fixed step dt=0\.001 s.*"
                                                 r"adaptive_dt=True"):
        run(scene.with_params(adaptive_dt=False, dt=0.001), 0.01, backend=b)


def test_a_step_that_no_retry_saves_names_the_adaptive_rule(scene, monkeypatch):
    monkeypatch.setattr(simulate, "COURANT_RETRIES", 1)
    b = SplashBackend(limit=1e-9)
    with pytest.raises(SimulationUnstable, match=r"under the adaptive step \(courant=0\.2, "
                                                 r"at most dt=0\.001 s; this step retried 1 "
                                                 r"times"):
        run(scene.with_params(adaptive_dt=True, dt=0.001), 0.01, backend=b)


def test_a_stopped_member_keeps_its_peaks_when_both_came_before_the_stop():
    from mps.driver.hydrograph import hydrograph_arrays
    from mps.ensemble.member import form_record
    t_end, l0, w = 3.0, 0.02, 0.02
    n = int(round(t_end / w))
    t = (np.arange(n) + 0.5) * w
    count = np.zeros((2, n), dtype=np.int64)
    count[0] = np.round(40 * np.exp(-((t - 1.0) / 0.2) ** 2))      # inflow peak at 1 s
    count[1] = np.round(50 * np.exp(-((t - 1.6) / 0.2) ** 2))      # weir peak at 1.6 s
    ex = hydrograph_arrays([4.0, 6.02], count, np.zeros((2, n)), np.full(n, w), l0, w)
    kept = form_record(ex, "unstable", 2.5)
    assert kept["after_both_peaks"] is True
    assert kept["forms"]["raw_count"]["peak_q_weir"] == pytest.approx(50 * l0 * l0 / w,
                                                                      rel=1e-12)
    early = form_record(ex, "unstable", 1.7)         # the weir's peak barely past: no
    assert early["after_both_peaks"] is False


def test_an_ensemble_block_lists_a_stopped_members_kept_peaks():
    from mps.ensemble import ensemble_stats
    forms = {f: dict(peak_ratio=1.1, peak_q_in=0.4, peak_q_weir=0.44)
             for f in ("smoothed", "raw_count", "raw_velocity")}
    ok = dict(index=0, seed=0, status="ok", message="", peak_q_in=0.4, peak_q_weir=0.44,
              t_peak_in=1.3, t_peak_weir=1.8, peak_ratio=1.1, forms=forms)
    late = dict(index=1, seed=0, status="unstable", message="stop", after_both_peaks=True,
                forms=forms, **{k: None for k in ("peak_q_in", "peak_q_weir", "t_peak_in",
                                                  "t_peak_weir", "peak_ratio")})
    early = dict(late, index=2, after_both_peaks=False)
    st = ensemble_stats([ok, late, early], seed=0, jitter=1e-6)
    f = {m["index"]: m for m in st["failed"]}
    assert f[1]["after_both_peaks"] is True and f[1]["peaks"] == forms
    assert f[2]["after_both_peaks"] is False and "peaks" not in f[2]
    assert st["forms"]["smoothed"]["peak_ratio"]["n"] == 1
