"""``python -m app.timings``: how long the notebooks and the pages take here, as a table.

The tests assert no wall time (a loaded machine is slower than a quiet one and must not
fail them); the times they used to assert are measured by this command instead:

    python -m app.timings                    # all three parts
    python -m app.timings --notebooks        # each lesson, top to bottom (nbclient)
    python -m app.timings --dashboard        # the Voila dashboard in headless Chromium:
                                             # page usable, fresh run, cached run, kernel RSS
    python -m app.timings --web [DIR]        # the built PyScript page (default app/web/build):
                                             # cold and warm load, bundle, no-numpy notice
    python -m app.timings --web-live [DIR]   # a live run of the class scene (3 s) in the
                                             # browser against CPython numpy and numba, side
                                             # by side (--save: results/web-live.json)
    python -m app.timings --ensemble [K]     # one class run against a class click of K runs
                                             # (default 4) on the cores, side by side: what
                                             # the dashboard's default K is chosen from

Chromium is ``$MPS_CHROMIUM`` or /usr/bin/chromium.  Nothing is written but the table
(the dashboard part uses a temporary results cache).
"""
from __future__ import annotations

import argparse
import functools
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LESSONS = ROOT / "lessons"
CHROMIUM = os.environ.get("MPS_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--disable-dev-shm-usage"]
#: every wait below is a hang guard, never a limit on the measured time  # hang guard
HANG_S = 900


def _row(rows, what, value, unit="s", note=""):
    rows.append((what, value if isinstance(value, str) else f"{value:.2f}", unit, note))


def notebook_times(rows, paths=None):
    import nbformat
    from app.nbrun import NotebookRunner
    paths = paths or sorted(LESSONS.glob("[0-9][0-9]_*.ipynb")) + [ROOT / "app/dashboard.ipynb"]
    for path in paths:
        nb = nbformat.read(path, as_version=4)
        client = NotebookRunner(nb, timeout=HANG_S, kernel_name="python3",
                                resources={"metadata": {"path": str(path.parent)}})
        t0 = time.perf_counter()
        try:
            client.execute()
            note = ""
        except Exception as e:          # report it and go on with the others
            note = f"FAILED {type(e).__name__}"
        _row(rows, f"notebook {path.relative_to(ROOT)}", time.perf_counter() - t0, "s", note)


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _children(pid):
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                stat = Path(f"/proc/{d}/stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(d))
    return out


def _rss_mb(pid):
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


@functools.lru_cache(maxsize=None)
def _playwright():
    from playwright.sync_api import sync_playwright
    return sync_playwright


def _wait_up(url, proc):
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < HANG_S:
        if proc.poll() is not None:
            raise RuntimeError(f"the server exited ({proc.returncode})")
        try:
            with urllib.request.urlopen(url, timeout=10):
                return
        except OSError:
            time.sleep(0.3)
    raise RuntimeError(f"{url} did not answer")


def dashboard_times(rows):
    port = _free_port()
    cache = tempfile.mkdtemp(prefix="mps-timings-cache-")
    env = dict(os.environ, MPS_CACHE_DIR=cache, NUMBA_NUM_THREADS="1")
    log = tempfile.TemporaryFile()
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "app.serve", f"--port={port}",
                             "--no-browser"], cwd=ROOT, env=env, stdout=log,
                            stderr=subprocess.STDOUT)
    peak = {"kernel": 0.0, "server": 0.0}
    stop = threading.Event()

    def sample():
        while not stop.is_set():
            peak["server"] = max(peak["server"], _rss_mb(proc.pid))
            for k in _children(proc.pid):
                peak["kernel"] = max(peak["kernel"], _rss_mb(k))
            stop.wait(0.3)

    try:
        url = f"http://127.0.0.1:{port}/"
        _wait_up(url + "voila/static/voila.js", proc)
        _row(rows, "dashboard server start", time.perf_counter() - t0)
        threading.Thread(target=sample, daemon=True).start()
        with _playwright()() as pw:
            b = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = b.new_page()
            page.set_default_timeout(HANG_S * 1000)
            t0 = time.perf_counter()
            page.goto(url, wait_until="commit")
            page.wait_for_selector(".mps-slope .noUi-handle")
            _row(rows, "dashboard page usable", time.perf_counter() - t0)
            idle = max((_rss_mb(k) for k in _children(proc.pid)), default=0.0)
            for label in ("dashboard class click, fresh", "dashboard class click, cached"):
                n = int(page.get_attribute(".mps-status", "data-run")) + 1
                t0 = time.perf_counter()
                page.locator("button.mps-run").click()
                page.wait_for_function(
                    "(n) => { const e = document.querySelector('.mps-status');"
                    " return parseInt(e.dataset.run) == n && /mps-(done|failed|cancelled)/"
                    ".test(e.className); }", arg=n)
                _row(rows, label, time.perf_counter() - t0, "s",
                     page.inner_text(".mps-status")[:60])
            b.close()
        stop.set()
        _row(rows, "dashboard kernel memory, page open", idle, "MB", "RSS")
        _row(rows, "dashboard kernel memory, peak", peak["kernel"], "MB",
             "RSS, after a class run")
        _row(rows, "dashboard server memory, peak", peak["server"], "MB", "RSS")
        from .serve import MEMORY_SHARE, available_mb, default_max_kernels
        avail = available_mb()
        if avail:
            _row(rows, "dashboard kernels that fit (--max-kernels default)",
                 str(default_max_kernels(avail)), "",
                 f"{MEMORY_SHARE:.0%} of {avail / 1024:.1f} GiB available")
    finally:
        stop.set()
        proc.terminate()
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()


def ensemble_times(rows, runs=4, workers=None, t_end=3.0):
    """A single class run and a dashboard click of ``runs`` runs (an ensemble on
    ``workers`` processes, default every core) side by side, in this process: the first
    ensemble includes the start of the fork server (once per kernel), the second not."""
    from .dashboard import RunSpec, default_backend, run_spec, workers_for
    backend = default_backend()
    run_spec(RunSpec(t_end=0.05), backend=backend)             # numba's cache loaded
    t0 = time.perf_counter()
    run_spec(RunSpec(t_end=t_end), backend=backend)
    single = time.perf_counter() - t0
    _row(rows, "class run, single", single, "s", f"10°, pond, {t_end:g} s simulated")
    spec = RunSpec(t_end=t_end, ensemble=runs)
    w = workers_for(spec, workers)
    for label in ("first in this process, fork server starts", "again"):
        t0 = time.perf_counter()
        result, _ = run_spec(spec, backend=backend, workers=workers)
        took = time.perf_counter() - t0
        _row(rows, f"class click of {runs} runs on {w} workers, {label}", took, "s",
             f"{took / single:.2f} x the single run; its run 0 took "
             f"{result.meta['wall_seconds']:.1f} s")


def web_times(rows, folder):
    from .web import serve
    srv = serve.make_server(folder, 0, quiet=True)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    url = f"http://127.0.0.1:{srv.server_address[1]}/"
    try:
        with _playwright()() as pw:
            b = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = b.new_page()
            page.set_default_timeout(HANG_S * 1000)
            ready = '#status[data-state="ready"], #status[data-state="error"]'
            page.goto(url)
            page.wait_for_selector(ready)
            _row(rows, "web page load, cold", int(page.get_attribute("#status",
                                                                      "data-ready-ms")) / 1e3)
            _row(rows, "web explore bundle fetch + parse",
                 int(page.get_attribute("#status", "data-bundle-ms")) / 1e3, "s",
                 f"{int(page.get_attribute('#status', 'data-bundle-bytes')) / 1e6:.1f} MB")
            page.reload()
            page.wait_for_selector(ready)
            _row(rows, "web page load, warm", int(page.get_attribute("#status",
                                                                      "data-ready-ms")) / 1e3)
            page.fill("#live-slope", "12.5")
            t0 = time.perf_counter()
            page.click("#live-run")
            page.wait_for_selector('#live-status[data-state="unavailable"], '
                                   '#live-status[data-state="error"], '
                                   '#live-status[data-state="done"]')
            _row(rows, "web live run: notice or result", time.perf_counter() - t0, "s",
                 page.get_attribute("#live-status", "data-state"))
            b.close()
    finally:
        srv.shutdown()
        srv.server_close()


def web_live_times(rows, folder, save=False):
    """`app.web.livebench.measure` as rows (and with ``save`` results/web-live.json)."""
    from .web import livebench
    d = livebench.measure(folder, chromium=CHROMIUM, args=CHROMIUM_ARGS)
    base = d["rows"][1]["ms_per_step"]
    for r in d["rows"]:
        _row(rows, f"live run, {r['path']}", r["ms_per_step"], "ms", f"per step, "
             f"{r['ms_per_step'] / base:.2f}x CPython numpy; {r['steps']} steps; peak ratio "
             f"{r['peaks'].get('peak_ratio')}")
    br = d["browser"]
    _row(rows, "live mode usable (click to numpy loaded)", br["ready_s"])
    _row(rows, "live run from the click to its result", br["page_seconds"])
    _row(rows, "live run frames bitwise equal to CPython's", str(d["bitwise_equal_frames"]),
         "", f"of {d['frames']} (to t = {d['bitwise_equal_to_s']} s)")
    if save:
        from benchmarks.readme import save as save_result
        _row(rows, "written", "-", "", str(save_result(livebench.NAME, d)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m app.timings", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 allow_abbrev=False)
    ap.add_argument("--notebooks", action="store_true", help="time every notebook")
    ap.add_argument("--dashboard", action="store_true", help="time the Voila dashboard")
    ap.add_argument("--web", nargs="?", const=str(ROOT / "app/web/build"), default=None,
                    metavar="DIR", help="time the built web page (default app/web/build)")
    ap.add_argument("--web-live", nargs="?", const=str(ROOT / "app/web/build"), default=None,
                    metavar="DIR", help="a live run in the browser against CPython numpy and "
                                        "numba (a build with numpy's wheel, default "
                                        "app/web/build)")
    ap.add_argument("--save", action="store_true",
                    help="with --web-live: write results/web-live.json (the README's block)")
    ap.add_argument("--ensemble", nargs="?", type=int, const=4, default=None, metavar="K",
                    help="a single class run against a click of K runs (default 4)")
    ap.add_argument("--workers", type=int, default=None,
                    help="with --ensemble: worker processes (default every core)")
    args = ap.parse_args(argv)
    everything = not (args.notebooks or args.dashboard or args.web or args.ensemble
                      or args.web_live)
    web = args.web or (str(ROOT / "app/web/build") if everything else None)
    if (args.dashboard or args.web or everything) and not os.path.exists(CHROMIUM):
        ap.error(f"Chromium not found at {CHROMIUM} (set MPS_CHROMIUM)")
    if args.web and not (Path(args.web) / "index.html").exists():
        ap.error(f"--web={args.web} holds no built page: run `python -m app.web build`")
    if args.web_live and not (Path(args.web_live) / "site.json").exists():
        ap.error(f"--web-live={args.web_live} holds no built page: run "
                 f"`python -m app.web build`")
    if args.web_live and not os.path.exists(CHROMIUM):
        ap.error(f"Chromium not found at {CHROMIUM} (set MPS_CHROMIUM)")
    rows = []
    try:
        if args.notebooks or everything:
            notebook_times(rows)
        if args.ensemble or everything:
            ensemble_times(rows, args.ensemble or 4, args.workers)
        if args.dashboard or everything:
            dashboard_times(rows)
        if web and (Path(web) / "index.html").exists():
            web_times(rows, web)
        elif web:
            rows.append(("web page", "-", "", f"no build in {web}: python -m app.web build"))
        if args.web_live:
            try:
                web_live_times(rows, args.web_live, args.save)
            except ValueError as e:       # a page built without numpy's wheel
                ap.error(f"--web-live: {e}")
    except KeyboardInterrupt:
        rows.append(("(interrupted)", "-", "", ""))
    load = os.getloadavg()
    print(f"\ntimings on {socket.gethostname()}, {os.cpu_count()} cores, load "
          f"{load[0]:.1f} {load[1]:.1f} {load[2]:.1f}, {time.strftime('%Y-%m-%d %H:%M')}")
    w = max([len(r[0]) for r in rows] + [10])
    print(f"{'what':{w}s}  {'value':>8s}  unit  note")
    for what, value, unit, note in rows:
        print(f"{what:{w}s}  {value:>8s}  {unit:4s}  {note}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
