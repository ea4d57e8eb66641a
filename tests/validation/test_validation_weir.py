"""A weir's rating curve, textbook scheme, numba: q over the crest against the weir
formula valid at each point's H/L (`mps.validation.weir_formula_q`).

Scene: `mps.scenes.rating.weir_rating`, l0 = 0.01 m, the paper's weir 0.2 m high, an
initial head H0 = 0.1 m (H/l0 = 10 at the start, about 5 at the end of the quasi-steady
part), a reservoir 1.2 m long, 2 s (5,000 steps of 0.4 ms, about 4,500 particles).  Two
crest lengths: the default 0.1 m (H/L from 0.9 to 0.5: the transition between broad- and
sharp-crested) and 0.04 m (H/L from 2 to 1.2: sharp-crested, then transition).  Head: the
free-surface height 5 H0 upstream of the weir (the formulas' "at least 4 H"); q: the count
form at the crest's middle; compared over the quasi-steady part (after the first
drawdown wave, while H > 2 l0; `mps.validation.rating_measurement`).

Tolerances: the mean of q/q_formula - 1 within 10%, its RMS within 20%.  Why: the
formulas' own uncertainty is 5-10% (Rehbock's coefficient is a fit to sharp-crested
experiments good to a few per cent in its range; a square-edged broad-crested weir's
C_d = 0.848 carries 5-10% depending on edge and H/L, Bos 1989; the transition's linear
interpolation is this project's assumption, and measured short-crested coefficients
scatter by about 10% about any such curve, Hager & Schwalt 1994), which bounds the bias;
each point adds its own scatter: q is counted in whole particles (l0^2 per 0.02 s window
is 0.005 m^2/s, 0.001-0.002 after the 0.1 s average, 5% of q ~ 0.03 m^2/s) and the head
at the station rises and falls with the reservoir's seiche, the reflected drawdown wave
of amplitude about q/sqrt(g (P + H)) ~ 0.02 m, which the weir feels 0.3 s later: about
15% per point in q(H), hence 20% RMS.  A pressure off by a factor, or a crest that leaks,
moves q by tens of per cent (the head read as the particle count instead of the surface,
low by the scheme's few-per-cent volume drift, gave +30% mean in this project's runs:
`mps.driver.gauges.DepthProfile`).

Measured (2026-12-17): L = 0.1 m: RMS 18.5%, mean +1.9% (56 points, H 0.051-0.091 m, all
transition); L = 0.04 m: RMS 13.2%, mean +3.8% (35 sharp, 21 transition).  Head by count:
RMS 47% / 44%, mean +38% / +38%.  At H0 = 0.08 m over a 0.8 m reservoir (H/l0 6 to 3)
RMS 40%: under-resolved.
"""
import pytest

from mps.driver.simulate import run
from mps.scenes.rating import weir_rating
from mps.validation import (rating_measurement, RATING_MEAN_BOUND as MEAN_TOL,
                            RATING_RMS_BOUND as RMS_TOL)

L0, HEAD, RESERVOIR, T_END = 0.01, 0.1, 1.2, 2.0


@pytest.fixture(scope="module", params=[0.1, 0.04], ids=["L=0.1", "L=0.04"])
def rating(request):
    scene = weir_rating(l0=L0, head=HEAD, weir_thickness=request.param, reservoir=RESERVOIR)
    result = run(scene, T_END, backend="numba")
    m = rating_measurement(result)
    c = rating_measurement(result, measure="count")
    print(f"\nweir rating L = {request.param} m: RMS {100 * m['rating_rms_error']:.1f}%, mean "
          f"{100 * m['rating_mean_error']:+.1f}% over {m['n_quasi_steady']} points from "
          f"t = {m['quasi_steady_from']:.2f} s, H {m['head_range']}, regimes {m['regimes']}; "
          f"head by count: RMS {100 * c['rating_rms_error']:.1f}%, mean "
          f"{100 * c['rating_mean_error']:+.1f}%; {result.meta['wall_seconds']:.0f} s wall")
    return request.param, result, m


def test_rating_run_is_clean(rating):
    L, result, m = rating
    assert result.ok
    assert m["n_quasi_steady"] >= 40
    expected = {0.1: {"transition"}, 0.04: {"sharp", "transition"}}[L]
    assert set(m["regimes"]) == expected


def test_rating_follows_the_weir_formula(rating):
    L, result, m = rating
    assert abs(m["rating_mean_error"]) <= MEAN_TOL
    assert m["rating_rms_error"] <= RMS_TOL
