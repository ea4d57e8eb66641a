"""The live mode measured: ms per step in the browser against CPython's numpy and numba
paths on the same scene, side by side, and the page's time to a usable live mode.

    python -m app.timings --web-live [DIR]     # prints the table
    python -m app.timings --web-live --save    # ... and writes results/web-live.json,
                                               # the README's web-live block
    python -m mps report                       # renders that block

One run of each, one after the other in one process on one machine (ratios are what
carries over to another machine, not the seconds): the page served by ``app.web.serve``
from DIR (a build with the numpy wheel) in headless Chromium, with every request outside
127.0.0.1 aborted and counted; `app.web.live.run_live` in CPython (the numpy path); the
same scene with backend="numba" after a short warm-up run that compiles it.  The browser
run's frames (positions quantised to 1 mm) are compared with CPython's frame by frame:
the table gives how long they stay bitwise equal and both runs' peaks.
"""
from __future__ import annotations

import json
import os
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
#: the benchmark's scene: off the bundle's grid (so the worker runs it), the full 3 s
SLOPE, POND, T_END = 12.5, True, 3.0
NAME = "web-live"
#: hang guard of one browser run [s], not a limit on what is measured  # hang guard
HANG_S = 1800


def browser_run(folder, slope=SLOPE, pond=POND, t_end=T_END, chromium=None, args=()):
    """One live run in headless Chromium against ``app.web.serve`` on ``folder``: the
    page's fingerprint (`page.live_fingerprint`) plus ready_s (click to numpy loaded),
    page_seconds (click to result shown), boot_s (navigation to the page's Ready) and the
    requests that left the machine."""
    from playwright.sync_api import sync_playwright
    from . import serve
    import threading
    srv = serve.make_server(folder, 0, quiet=True)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    base = f"http://127.0.0.1:{srv.server_address[1]}/"
    outside = []
    try:
        with sync_playwright() as pw:
            b = pw.chromium.launch(executable_path=chromium, args=list(args))
            try:
                ctx = b.new_context()

                def route(r):
                    if r.request.url.startswith(base) or r.request.url.startswith("data:"):
                        r.continue_()
                    else:
                        outside.append(r.request.url)
                        r.abort()
                ctx.route("**/*", route)
                pg = ctx.new_page()
                t0 = time.perf_counter()
                pg.goto(base)
                pg.wait_for_selector('#status[data-state="ready"]', timeout=HANG_S * 1000)
                boot = time.perf_counter() - t0
                pg.fill("#live-slope", f"{slope:g}")
                pg.fill("#live-tend", f"{t_end:g}")
                if pg.is_checked("#live-pond") != pond:
                    pg.click("#live-pond")
                pg.click("#live-run")
                pg.wait_for_selector('#live-status[data-state="done"], '
                                     '#live-status[data-state="error"], '
                                     '#live-status[data-state="unavailable"]',
                                     timeout=HANG_S * 1000)
                state = pg.get_attribute("#live-status", "data-state")
                if state != "done":
                    raise RuntimeError(f"the live run did not finish: "
                                       f"{pg.text_content('#live-status')}")
                out = json.loads(pg.get_attribute("#live-status", "data-result"))
                out["ready_s"] = float(pg.get_attribute("#live-status", "data-ready-s"))
                out["boot_s"] = round(boot, 2)
            finally:
                b.close()
    finally:
        srv.shutdown()
        srv.server_close()
    out["outside_requests"] = len(outside)
    return out


def cpython_run(slope=SLOPE, pond=POND, t_end=T_END):
    from . import live, page
    return page.live_fingerprint(page.single_run(live.run_live(slope, pond, t_end)))


def numba_run(slope=SLOPE, pond=POND, t_end=T_END):
    """(steps, seconds, peaks) of the scene on the numba path, compiled beforehand."""
    from mps.driver.hydrograph import peaks
    from mps.driver.simulate import run
    from mps.scenes.weir import class_scene
    run(class_scene(slope, pond), 0.01, backend="numba")          # compile (and cache)
    t0 = time.perf_counter()
    r = run(class_scene(slope, pond), t_end, backend="numba")
    return int(r.meta["steps"]), time.perf_counter() - t0, peaks(r.extra)["smooth"]


#: the ensemble the browser's peaks are set against: K numba runs, the fluid moved by a
#: seeded JITTER l0 (`mps.ensemble`), as the dashboard's and the bundle's ensembles
ENSEMBLE = 4


def ensemble_range(slope=SLOPE, pond=POND, t_end=T_END, count=ENSEMBLE) -> dict:
    """min/max of each peak over an ensemble of ``count`` numba runs (run 0 the scene
    itself): how far a perturbation far above the last bit moves the peaks."""
    from mps.ensemble.member import JITTER, PEAK_KEYS, member_specs, run_member
    from mps.run import class_spec
    recs = [run_member(s) for s in member_specs(class_spec(slope, pond, count=count,
                                                           t_end=t_end, jitter=JITTER,
                                                           backend="numba"))]
    ok = [r for r in recs if r["status"] == "ok"]
    out = {"count": count, "finished": len(ok), "jitter_l0": JITTER}
    for k in PEAK_KEYS:
        vals = [r[k] for r in ok if r.get(k) is not None]
        if vals:
            out[k] = [min(vals), max(vals)]
    return out


def measure(folder, slope=SLOPE, pond=POND, t_end=T_END, chromium=None, args=(),
            log=print) -> dict:
    """Browser, CPython numpy and numba on the same scene, one after the other."""
    from mps.output.provenance import provenance
    from . import wheel
    site = json.loads((Path(folder) / "site.json").read_text())
    if not (site.get("numpy_wheel") or {}).get("file"):
        raise ValueError(f"{folder} was built without numpy's wheel "
                         f"({(site.get('numpy_wheel') or {}).get('why')}): run "
                         f"`python -m app.web build`")
    load0 = os.getloadavg()[0]
    log(f"browser: class scene, slope {slope:g}, pond {'on' if pond else 'off'}, "
        f"t_end {t_end:g} s ...")
    b = browser_run(folder, slope, pond, t_end, chromium, args)
    log(f"  {b['steps']} steps in {b['engine_seconds']:.1f} s; CPython numpy path ...")
    c = cpython_run(slope, pond, t_end)
    log(f"  {c['steps']} steps in {c['engine_seconds']:.1f} s; numba ...")
    n_steps, n_s, n_peaks = numba_run(slope, pond, t_end)
    log(f"  {n_steps} steps in {n_s:.1f} s; an ensemble of {ENSEMBLE} numba runs ...")
    ens = ensemble_range(slope, pond, t_end)
    equal = 0
    for x, y in zip(b["frame_sha"], c["frame_sha"]):
        if x != y:
            break
        equal += 1
    from .live import FRAME_INTERVAL
    rows = [{"path": "browser (Pyodide, numpy " + wheel.NUMPY_WHEEL["version"] + ")",
             "steps": b["steps"], "seconds": b["engine_seconds"], "peaks": b["peaks"]},
            {"path": "CPython numpy path", "steps": c["steps"],
             "seconds": c["engine_seconds"], "peaks": c["peaks"]},
            {"path": "CPython numba path", "steps": n_steps, "seconds": round(n_s, 3),
             "peaks": {k: (None if v is None else float(v)) for k, v in n_peaks.items()}}]
    for r in rows:
        r["ms_per_step"] = round(1000 * r["seconds"] / max(1, r["steps"]), 2)
    return {"scene": {"slope_deg": slope, "pond": pond, "t_end": t_end,
                      "name": "class_scene"},
            "rows": rows,
            "browser": {"boot_s": b["boot_s"], "ready_s": b["ready_s"],
                        "page_seconds": b["page_seconds"],
                        "outside_requests": b["outside_requests"]},
            "bitwise_equal_frames": equal, "frames": len(c["frame_sha"]),
            "bitwise_equal_to_s": round((equal - 1) * FRAME_INTERVAL, 3) if equal else None,
            "all_equal": b["frame_sha"] == c["frame_sha"],
            "ensemble": ens,
            "load_average_at_start": round(load0, 2),
            "provenance": provenance("python -m app.timings --web-live --save")}


def render(d: dict) -> str:
    """The README's ``<!-- report:web-live -->`` block."""
    base = d["rows"][1]
    sc, br = d["scene"], d["browser"]
    out = [f"The class scene (slope {sc['slope_deg']:g}°, pond "
           f"{'on' if sc['pond'] else 'off'}, {sc['t_end']:g} s), one run on each path, one "
           f"after the other on one machine (load average {d['load_average_at_start']:g} "
           f"at the start: read the ratios):", "",
           "| path | steps | ms per step | against CPython numpy | weir / inflow peak ratio |",
           "|---|---|---|---|---|"]
    for r in d["rows"]:
        ratio = r["peaks"].get("peak_ratio")
        out.append(f"| {r['path']} | {r['steps']} | {r['ms_per_step']:.1f} | "
                   f"{r['ms_per_step'] / base['ms_per_step']:.2f}x | "
                   f"{'-' if ratio is None else f'{ratio:.3f}'} |")
    b0 = d["rows"][0]
    per_min = 60.0 / (b0["ms_per_step"] / 1000) * sc["t_end"] / b0["steps"]
    eq = d["bitwise_equal_to_s"]
    out += ["", f"Time to a usable live mode (click to numpy loaded in the worker): "
                f"{br['ready_s']:.1f} s; the whole {sc['t_end']:g} s run from the click: "
                f"{br['page_seconds']:.0f} s (the page itself was ready "
                f"{br['boot_s']:.1f} s after opening); requests outside 127.0.0.1: "
                f"{br['outside_requests']}.  A minute of stepping in this browser, at that load, "
                f"simulates {per_min:.1f} s of the scene.  The browser's frames equal CPython's bit for "
                f"bit (positions to 1 mm) "
                + ("for the whole run." if d["all_equal"] else
                   f"up to t = {eq:g} s ({d['bitwise_equal_frames']} of {d['frames']} "
                   f"frames); after that the two numpys' last-bit rounding has grown into "
                   f"millimetres.")]
    ens = d.get("ensemble")
    if ens and "peak_ratio" in ens:
        lo, hi = ens["peak_ratio"]
        inside = [r["path"].split(" (")[0] for r in d["rows"]
                  if r["peaks"].get("peak_ratio") is not None
                  and lo - 1e-9 <= r["peaks"]["peak_ratio"] <= hi + 1e-9]
        out += ["", f"Against the spread a perturbation far above the last bit gives (an "
                    f"ensemble of {ens['count']} numba runs, the fluid moved by "
                    f"{ens['jitter_l0']:g} l0, {ens['finished']} finished): their ratio runs "
                    f"from {lo:.3f} to {hi:.3f}; inside that range: "
                    f"{', '.join(inside) or 'none'}."]
    return "\n".join(out) + "\n"      # benchmarks.readme adds the provenance footer
