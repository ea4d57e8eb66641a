"""What a run says before it starts (particles, steps, estimated time) and while it runs.

The estimate uses the engine's measured speed (README "Speed", a quiet 2-core machine,
2026-12-15): numba serial 1.25 million particle-steps per second (the paper scene,
3,721 particles), numpy 0.32 million (the class scene, 1,173 particles at 3.69 ms a
step).  A loaded machine is slower; the progress line shows the real pace.
"""
from __future__ import annotations

import sys

#: particle-steps per second of each backend (see the module docstring)
RATES = {"numba": 1.25e6, "numpy": 3.2e5}
#: a run estimated longer than this [s] says so before it starts
LONG_RUN = 60.0


def estimate_seconds(n_particles: int, steps: int, backend: str) -> float:
    """Wall time of ``steps`` steps of ``n_particles`` particles on ``backend`` [s]."""
    return n_particles * steps / RATES[backend]


def _clock(seconds: float) -> str:
    if seconds != seconds or seconds < 0:
        return "?"
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else \
        f"{s // 60:02d}:{s % 60:02d}"


def minutes(seconds: float) -> str:
    return f"{seconds / 60:.0f} minutes" if seconds < 7200 else f"{seconds / 3600:.1f} hours"


def describe(scene, t_end: float, steps: int, backend: str, stream=None) -> float:
    """Print the run's particle count, steps and time step; for a run estimated over a
    minute, also the estimate.  Returns the estimate [s]."""
    stream = sys.stderr if stream is None else stream
    n = sum(scene.counts().values())
    adaptive = scene.params.adaptive_dt
    est = estimate_seconds(n, steps, backend)
    print(f"{scene.name}: {scene.counts()} particles, l0 = {scene.l0:g} m, "
          f"dt = {scene.params.dt:g} s{' (largest; adaptive)' if adaptive else ''}, "
          f"t_end = {t_end:g} s, {'at least ' if adaptive else ''}{steps:,} steps",
          file=stream)
    if est > LONG_RUN:
        print(f"note: this run is estimated at about {minutes(est)} ({n:,} particles x "
              f"{'at least ' if adaptive else ''}{steps:,} steps at "
              f"{RATES[backend] / 1e6:g} million particle-steps/s on {backend}, a quiet "
              f"machine); Ctrl-C stops it at the end of a step and writes what it has",
              file=stream)
    stream.flush()
    return est


def progress_printer(stream=None):
    """A progress callback ``report(t, t_end, step, wall)``: on a terminal one bar
    redrawn in place (tqdm-style), otherwise a line every 10% of the simulated time."""
    stream = sys.stderr if stream is None else stream
    tty = stream.isatty()
    last = [-1]

    def report(t, t_end, step, wall):
        frac = min(max(t / t_end, 0.0), 1.0)
        left = wall / frac - wall if frac > 0 else float("nan")
        if tty:
            bar = "#" * int(frac * 20)
            stream.write(f"\r{100 * frac:3.0f}%|{bar:<20}| t = {t:.3f}/{t_end:.3f} s, "
                         f"step {step:,} [{_clock(wall)}<{_clock(left)}]"
                         + ("\n" if frac >= 1 - 1e-9 else ""))
            stream.flush()
        elif int(frac * 10) > last[0]:
            last[0] = int(frac * 10)
            stream.write(f"t = {t:7.3f} / {t_end:.3f} s  step {step:6d}  wall {wall:6.1f} s"
                         f"  left ~{left:5.1f} s\n")
            stream.flush()
    return report


def newline_if_tty(stream=None):
    """End a progress bar left mid-line (a run that stopped early)."""
    stream = sys.stderr if stream is None else stream
    if stream.isatty():
        stream.write("\n")
        stream.flush()

