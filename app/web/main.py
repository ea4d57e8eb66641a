"""The page's entry (PyScript, main thread): wires `page` to the DOM and the canvas.

Explore mode needs only the standard library.  Live mode starts worker.mjs, which loads
Pyodide with numpy from ``site.json``'s ``pyodide_url``; if numpy has not loaded within
``live_timeout_s`` (or the worker reports that it cannot be had) the page says so and
stays in explore mode.  All computation is in page.py and canvas.py (unit-tested in
CPython).
"""
import json
import sys
import traceback

from pyodide.ffi import create_proxy, to_js
from pyscript import document, window

import canvas
import page

T0 = window.performance.now()


def el(i):
    return document.getElementById(i)


def js_obj(d):
    return to_js(d, dict_converter=window.Object.fromEntries)


def set_status(state, text):
    s = el("status")
    s.dataset.state = state
    s.textContent = text


class App:
    def __init__(self, bundle, site):
        self.bundle, self.site = bundle, site
        sc = bundle.scene
        self.l0 = sc["l0"]
        self.slope_i = self.default_slope_index()
        self.pond = True
        self.run = bundle.get(bundle.slopes[self.slope_i], True)
        self.frame = 0
        self.timer = None
        self.live = None           # the worker and its state while a live run goes
        cv = el("scene")
        self.ctx = cv.getContext("2d")
        self.view = canvas.View(cv.width, cv.height, (sc["domain"][0], sc["x_end"]),
                              (sc["domain"][2], 0.85))
        hv = el("hydro")
        self.hctx = hv.getContext("2d")
        self.hw, self.hh = hv.width, hv.height
        self.proxies = []

    def default_slope_index(self):
        s = self.bundle.slopes
        return s.index(self.bundle.nearest_slope(10.0))

    # -- wiring ---------------------------------------------------------------------
    def on(self, element_id, event, fn):
        p = create_proxy(fn)
        self.proxies.append(p)
        el(element_id).addEventListener(event, p)

    def start(self):
        slope = el("slope")
        slope.max = str(len(self.bundle.slopes) - 1)
        slope.value = str(self.slope_i)
        for i in ("slope", "pond", "play", "frame", "live-run"):
            el(i).disabled = False
        self.on("slope", "input", self.on_slope)
        self.on("pond", "change", self.on_pond)
        self.on("frame", "input", self.on_frame)
        self.on("play", "click", self.on_play)
        self.on("live-run", "click", self.on_live_run)
        self.on("live-cancel", "click", self.on_live_cancel)
        self.tick_proxy = create_proxy(self.tick)
        self.select(self.run)

    # -- explore --------------------------------------------------------------------
    def select(self, run):
        self.run = run
        fr = el("frame")
        fr.max = str(run.n_frames - 1)
        self.frame = page.clamp_frame(self.frame, run.n_frames)
        fr.value = str(self.frame)
        el("slope-label").textContent = (f"{self.bundle.slopes[self.slope_i]:g}\u00b0"
                                         if not run.meta.get("live") else
                                         f"{run.slope_deg:g}\u00b0 (live)")
        self.draw()

    def on_slope(self, evt):
        self.slope_i = int(el("slope").value)
        self.select(self.bundle.get(self.bundle.slopes[self.slope_i], self.pond))

    def on_pond(self, evt):
        self.pond = bool(el("pond").checked)
        self.select(self.bundle.get(self.bundle.slopes[self.slope_i], self.pond))

    def on_frame(self, evt):
        self.frame = int(el("frame").value)
        self.draw()

    def on_play(self, evt):
        if self.timer is None:
            if self.frame >= self.run.n_frames - 1:
                self.frame = 0
            interval = 1000 * self.bundle.header["grid"]["frame_interval"]
            self.timer = window.setInterval(self.tick_proxy, max(20, int(interval)))
            el("play").textContent = "\u275a\u275a pause"
        else:
            self.stop()

    def stop(self):
        if self.timer is not None:
            window.clearInterval(self.timer)
            self.timer = None
        el("play").textContent = "\u25b6 play"

    def tick(self):
        if self.frame >= self.run.n_frames - 1:
            self.stop()
            return
        self.frame += 1
        el("frame").value = str(self.frame)
        self.draw()

    # -- drawing --------------------------------------------------------------------
    def draw(self):
        t0 = window.performance.now()
        self.draw_scene()
        self.draw_hydro()
        for k, v in page.readouts(self.run, self.frame, self.bundle).items():
            el(k).textContent = v
        el("scene").dataset.frame = str(self.frame)
        el("scene").dataset.run = self.run.key
        el("scene").dataset.drawMs = f"{window.performance.now() - t0:.1f}"

    def draw_scene(self):
        ctx, v, sc = self.ctx, self.view, self.bundle.scene
        ctx.clearRect(0, 0, v.width, v.height)
        ctx.fillStyle = page.COLOURS["wall"]
        for x0, x1, y0, y1 in sc["solids"]:
            ctx.fillRect(*v.rect(x0, min(x1, v.x1), y0, y1))
        ctx.strokeStyle = "#999"
        ctx.setLineDash(to_js([4, 4]))
        for x in sc["sections"]:
            a, b = v.px(x, 0.0), v.px(x, v.y1)
            ctx.beginPath()
            ctx.moveTo(a[0], a[1])
            ctx.lineTo(b[0], b[1])
            ctx.stroke()
        ctx.setLineDash(to_js([]))
        for g, rects in canvas.particle_rects(self.run, self.frame, v, self.l0).items():
            ctx.fillStyle = page.COLOURS.get(g, "#000")
            for x, y, s in rects:
                ctx.fillRect(x, y, s, s)

    def draw_hydro(self):
        ctx, w, h, run = self.hctx, self.hw, self.hh, self.run
        band, band_label = page.band_of(run, self.bundle)
        L = canvas.hydro_lines(run, w, h, band=band)
        to_px = L["to_px"]
        ctx.clearRect(0, 0, w, h)
        if band:
            # the ensemble's band (lowest to highest run) and its mean, under run 0's lines;
            # a live run is shown against the nearest bundle ensemble's band, in grey
            live = run.ensemble is None
            for tag in ("in", "weir"):
                ctx.fillStyle = "rgba(120,120,120,0.22)" if live else \
                    page.COLOURS[tag] + "33"
                ctx.beginPath()
                for i, (x, y) in enumerate(L[f"band_{tag}"]):
                    if i == 0:
                        ctx.moveTo(x, y)
                    else:
                        ctx.lineTo(x, y)
                ctx.closePath()
                ctx.fill()
                ctx.strokeStyle = "#888" if live else page.COLOURS[tag]
                ctx.lineWidth = 0.8
                ctx.setLineDash(to_js([2, 3]))
                ctx.beginPath()
                for i, (x, y) in enumerate(L[f"mean_{tag}"]):
                    if i == 0:
                        ctx.moveTo(x, y)
                    else:
                        ctx.lineTo(x, y)
                ctx.stroke()
                ctx.setLineDash(to_js([]))
        el("hydro").dataset.band = band_label
        ctx.font = "11px sans-serif"
        ctx.fillStyle = "#444"
        ctx.strokeStyle = "#bbb"
        ctx.lineWidth = 1
        o = to_px(0, 0)
        e = to_px(L["tmax"], L["qmax"])
        ctx.strokeRect(o[0], e[1], e[0] - o[0], o[1] - e[1])
        t = 0.0
        while t <= L["tmax"] + 1e-9:
            p = to_px(t, 0)
            ctx.fillText(f"{t:g}", p[0] - 6, p[1] + 13)
            t += 0.5
        ctx.fillText("t [s]", e[0] - 28, e[1] + 11)
        n = canvas.tick_divisions(L["qmax"])
        for k in range(n + 1):
            q = L["qmax"] * k / n
            p = to_px(0, q)
            ctx.fillText(f"{q:.2f}", 2, p[1] + 4)
        ctx.fillText("q [m\u00b2/s]" + (f"   shaded: {band_label} (lowest to highest), "
                                        f"dotted: their mean" if band else ""),
                     o[0] + 4, e[1] + 11)
        for tag in ("in", "weir"):
            pts = L[tag]
            ctx.strokeStyle = page.COLOURS[tag]
            ctx.lineWidth = 1.6
            ctx.beginPath()
            for i, (x, y) in enumerate(pts):
                if i == 0:
                    ctx.moveTo(x, y)
                else:
                    ctx.lineTo(x, y)
            ctx.stroke()
            q, tp = run.peaks[f"peak_q_{tag}"], run.peaks[f"t_peak_{tag}"]
            if q:
                x, y = to_px(tp, q)
                ctx.fillStyle = page.COLOURS[tag]
                ctx.beginPath()
                ctx.arc(x, y, 3.5, 0, 6.2832)
                ctx.fill()
        ctx.lineWidth = 1
        ct = run.t[self.frame]
        a, b = to_px(ct, 0), to_px(ct, L["qmax"])
        ctx.strokeStyle = "#222"
        ctx.beginPath()
        ctx.moveTo(a[0], a[1])
        ctx.lineTo(b[0], b[1])
        ctx.stroke()

    # -- live -------------------------------------------------------------------------
    def live_status(self, state, text):
        s = el("live-status")
        s.dataset.state = state
        s.textContent = text

    def on_live_run(self, evt):
        if self.live is not None:
            return
        try:
            req = page.live_request(el("live-slope").value, bool(el("live-pond").checked),
                                    el("live-tend").value)
        except ValueError as e:
            self.live_status("error", f"Cannot run: {e}")
            return
        grid_t = self.bundle.header["grid"]["t_end"]
        if self.bundle.has(req["slope_deg"], req["pond"]) and req["t_end"] <= grid_t:
            self.stop()
            self.slope_i = self.bundle.slopes.index(round(req["slope_deg"], 1))
            self.pond = req["pond"]
            el("slope").value = str(self.slope_i)
            el("pond").checked = self.pond
            self.select(self.bundle.get(req["slope_deg"], req["pond"]))
            self.live_status("idle", "That run is in the explore bundle: shown above.")
            return
        url = self.site["pyodide_url"]
        timeout = float(self.site.get("live_timeout_s", 9.0))
        self.live_status("loading", f"Loading Pyodide and numpy from {url} (gives up after "
                                    f"{timeout:g} s)\u2026")
        w = window.Worker.new("./worker.mjs", js_obj({"type": "module"}))
        self.live = {"worker": w, "ready": False, "req": req,
                     "t0": window.performance.now()}
        self.live["onmsg"] = create_proxy(self.on_worker_message)
        self.live["onerr"] = create_proxy(self.on_worker_error)
        self.live["ontimeout"] = create_proxy(self.on_live_timeout)
        w.addEventListener("message", self.live["onmsg"])
        w.addEventListener("error", self.live["onerr"])
        self.live["timer"] = window.setTimeout(self.live["ontimeout"], int(timeout * 1000))
        el("live-run").disabled = True
        el("live-cancel").disabled = False
        el("live-progress").value = 0
        npw = self.site.get("numpy_wheel") or {}
        w.postMessage(js_obj({"cmd": "run", "pyodide_url": url, "numpy_wheel": npw.get("file"),
                              "why": npw.get("why"), **req}))

    def end_live(self):
        lv, self.live = self.live, None
        if lv is None:
            return
        window.clearTimeout(lv["timer"])
        lv["worker"].terminate()
        for k in ("onmsg", "onerr", "ontimeout"):
            lv[k].destroy()
        el("live-run").disabled = False
        el("live-cancel").disabled = True

    def unavailable(self, why):
        self.end_live()
        self.live_status("unavailable", f"Live mode is not available: {why}. The page stays "
                                        f"in explore mode (the precomputed runs above).")

    def on_live_timeout(self):
        lv = self.live
        if lv is None or lv["ready"]:
            return
        if lv.get("found"):
            self.unavailable("Pyodide and numpy did not load from "
                             f"{self.site['pyodide_url']} within "
                             f"{self.site.get('live_load_timeout_s', 120.0):g} s")
        else:
            self.unavailable("numpy could not be loaded from "
                             f"{self.site['pyodide_url']}: no answer within "
                             f"{self.site.get('live_timeout_s', 9.0):g} s")

    def on_worker_error(self, evt):
        msg = getattr(evt, "message", None) or (
            "the live mode's worker (worker.mjs) did not start; build the page with "
            "`python -m app.web build` and serve it with `python -m app.web serve`")
        if self.live is not None and not self.live["ready"]:
            self.unavailable(str(msg))
        else:
            self.end_live()
            self.live_status("error", f"Live run failed: {msg}")

    def on_live_cancel(self, evt):
        if self.live is not None:
            self.end_live()
            self.live_status("idle", "Live run cancelled.")

    def on_worker_message(self, evt):
        d = evt.data
        if self.live is None:
            return
        kind = d.type
        if kind == "status":
            self.live_status("loading" if not self.live["ready"] else "running", d.text)
        elif kind == "found":
            # the distribution has numpy: downloading Pyodide and numpy may take a while
            # online, so the short deadline gives way to the (longer) load deadline
            window.clearTimeout(self.live["timer"])
            load = float(self.site.get("live_load_timeout_s", 120.0))
            self.live["found"] = True
            self.live["timer"] = window.setTimeout(self.live["ontimeout"], int(load * 1000))
            self.live_status("loading", f"numpy found ({d.file}); loading Pyodide and numpy "
                                        f"in the worker (gives up after {load:g} s)\u2026")
        elif kind == "ready":
            self.live["ready"] = True
            el("live-status").dataset.readyS = \
                f"{(window.performance.now() - self.live['t0']) / 1000:.2f}"
            window.clearTimeout(self.live["timer"])
            self.live_status("running", f"numpy {d.numpy} loaded; running the class scene "
                                        f"on the numpy path\u2026")
        elif kind == "progress":
            frac = min(1.0, d.t / d.t_end) if d.t_end else 0.0
            el("live-progress").value = frac
            self.live_status("running", f"t = {d.t:.3f} of {d.t_end:g} s, step {d.step}, "
                                        f"{d.wall:.0f} s so far")
        elif kind == "done":
            data = d.bytes.to_bytes()
            wall = (window.performance.now() - self.live["t0"]) / 1000
            self.end_live()
            run = page.single_run(data)
            el("live-progress").value = 1
            note = "" if run.meta.get("status") == "ok" else f" ({run.meta.get('message')})"
            self.live_status("done", f"Live run done in {wall:.0f} s (one run, no "
                                     f"ensemble; the table says where it falls): slope "
                                     f"{run.slope_deg:g}\u00b0, pond "
                                     f"{'on' if run.pond else 'off'}, t_end "
                                     f"{run.meta.get('t_end'):g} s{note}. Shown above; move "
                                     f"a control to return to the bundle.")
            el("live-status").dataset.result = json.dumps(dict(page.live_fingerprint(run),
                                                               page_seconds=round(wall, 3)))
            self.stop()
            self.select(run)
        elif kind == "error":
            if not self.live["ready"]:
                self.unavailable(str(d.message))
            else:
                self.end_live()
                self.live_status("error", f"Live run failed: {d.message}")


async def fetch_bytes(url):
    resp = await window.fetch(url)
    if not resp.ok:
        raise RuntimeError(f"{url}: HTTP {resp.status}")
    return (await resp.arrayBuffer()).to_bytes()


async def boot():
    try:
        t_py = window.performance.now()
        site = json.loads((await fetch_bytes("./site.json")).decode("utf-8"))
        t1 = window.performance.now()
        data = await fetch_bytes("./explore.bin")
        bundle = page.Bundle(data)
        t2 = window.performance.now()
        app = App(bundle, site)
        app.start()
        t3 = window.performance.now()
        s = el("status")
        s.dataset.readyMs = str(round(t3))
        s.dataset.bundleMs = str(round(t2 - t1))
        s.dataset.bundleBytes = str(len(data))
        set_status("ready", f"Ready: {len(bundle.runs)} precomputed runs "
                            f"({len(data) / 1e6:.2f} MB) loaded in {(t2 - t1) / 1000:.2f} s; "
                            f"page ready {t3 / 1000:.1f} s after opening.")
        el("load-info").textContent = (
            f"Runtime: PyScript {site['runtime']['@pyscript/core']}, Pyodide "
            f"{site['runtime']['pyodide']}, Python {sys.version.split()[0]}; Python started {t_py / 1000:.1f} s after opening. "
            f"Bundle built {site.get('built', '?')}.")
        return app
    except Exception as e:  # the page must say what went wrong, not hang
        set_status("error", f"The page could not start: {e}")
        traceback.print_exc()


APP = await boot()  # noqa: F704 - PyScript runs this module with top-level await
