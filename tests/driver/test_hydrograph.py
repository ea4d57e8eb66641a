"""Hydrograph gauges against synthetic particle tracks whose discharge is known exactly."""
import numpy as np
import pytest

from mps.driver.hydrograph import HydrographGauge, moving_average, peaks
from mps.physics.kinds import FLUID, GHOST
from mps.physics.step import State

L0 = 0.02


def sheet(h, x0, x1):
    """A lattice sheet of water h deep between x0 and x1 (centres at (i + 1/2) l0)."""
    xs = np.arange(x0 + L0 / 2, x1, L0)
    ys = np.arange(L0 / 2, h, L0)
    x, y = np.meshgrid(xs, ys, indexing="ij")
    return np.column_stack([x.ravel(), y.ravel()])


def feed(gauge, pos0, vel, dt, steps, kind=None):
    kind = np.full(len(pos0), FLUID, np.int8) if kind is None else kind
    for k in range(steps + 1):
        pos = pos0 + np.outer(np.full(len(pos0), k * dt), [1, 0]) * vel[:, :1]
        gauge.record(k * dt, State(pos, vel, np.zeros(len(pos)), kind))


def test_uniform_sheet_discharge_is_u_times_h():
    # a sheet 0.2 m deep moving at U = 1.3 m/s: q = U h = 0.26 m^2/s at every section
    U, h = 1.3, 0.2
    pos0 = sheet(h, -2.0, 3.0)              # long enough to cover both sections for 1 s
    vel = np.tile([U, 0.0], (len(pos0), 1))
    g = HydrographGauge([1.0, 2.0], L0, t_end=1.0)
    feed(g, pos0, vel, 1e-3, 1000)
    ex = g.extra()
    # the count form is exact per crossing: over 1 s, U h / l0^2 particles cross, up to one
    # column (h / l0 particles) depending on where the lattice stands at the start and the
    # end, so the mean over the second is U h within l0 h / (1 s)
    for s in range(2):
        mean_q = ex["q_count"][s].mean()
        assert mean_q == pytest.approx(U * h, abs=L0 * h / 1.0 + 1e-12)
        # velocity form: every slab holds one column (h / l0 particles) moving at U
        np.testing.assert_allclose(ex["q_velocity"][s], U * h, rtol=0.06)
    # the smoothed series of a steady flow is the same steady value
    np.testing.assert_allclose(ex["q_count_smooth"][:, 5:-5].mean(axis=1), U * h, rtol=0.02)


def test_volume_closure_counts_every_crossing_once():
    rng = np.random.default_rng(3)
    n = 400
    x0 = rng.uniform(0.0, 2.0, n)
    u = rng.normal(0.4, 0.8, n)               # some particles go upstream
    pos0 = np.column_stack([x0, rng.uniform(0, 0.2, n)])
    vel = np.column_stack([u, np.zeros(n)])
    X = 1.0
    g = HydrographGauge([X], L0, t_end=1.0)
    feed(g, pos0, vel, 1e-3, 1000)
    crossed = g.extra()["q_crossings"][0].sum()
    end = pos0[:, 0] + u * 1.0
    expected = int(np.sum(end >= X)) - int(np.sum(x0 >= X))
    assert crossed == expected
    # volume that crossed = particles that crossed x l0^2
    vol = g.extra()["q_count"][0].sum() * 0.02
    assert vol == pytest.approx(expected * L0 ** 2, rel=1e-12)


def test_particle_leaving_the_domain_in_the_step_it_crosses_is_counted():
    g = HydrographGauge([1.0], L0, t_end=0.1)
    pos = np.array([[0.999, 0.01]])
    vel = np.array([[2.0, 0.0]])
    g.record(0.0, State(pos, vel, np.zeros(1), np.array([FLUID], np.int8)))
    g.record(0.001, State(pos + [0.002, 0], vel, np.zeros(1), np.array([GHOST], np.int8)))
    assert g.extra()["q_crossings"][0].sum() == 1


def test_moving_average_is_centred_and_keeps_constants():
    a = np.zeros(11)
    a[5] = 5.0
    m = moving_average(a, 5)[0]
    np.testing.assert_allclose(m[3:8], 1.0)
    assert m[:3].sum() == 0 and m[8:].sum() == 0
    np.testing.assert_allclose(moving_average(np.full(9, 2.5), 5)[0], 2.5)


def test_peaks_of_synthetic_hydrographs():
    t = (np.arange(150) + 0.5) * 0.02
    q_in = 0.4 * np.exp(-((t - 1.3) / 0.2) ** 2)
    q_out = 0.5 * np.exp(-((t - 1.9) / 0.2) ** 2)
    q = np.vstack([q_in, q_out])
    ex = {"q_t": t, "q_sections": np.array([4.0, 6.02]), "q_count": q,
          "q_count_smooth": moving_average(q, 5)}
    pk = peaks(ex)
    assert pk["raw"]["t_peak_in"] == pytest.approx(1.29, abs=0.011)
    assert pk["raw"]["t_peak_weir"] == pytest.approx(1.89, abs=0.011)
    assert pk["raw"]["peak_ratio"] == pytest.approx(1.25, rel=0.01)
    assert pk["smooth"]["peak_ratio"] == pytest.approx(1.25, rel=0.02)
    with pytest.raises(ValueError, match="no hydrograph section"):
        peaks(ex, inflow=3.0)
