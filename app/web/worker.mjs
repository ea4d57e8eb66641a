// Live mode's web worker: Pyodide with numpy, then the engine's numpy path on the class scene.
//
// Message in:  {cmd: "run", pyodide_url, numpy_wheel (URL or null), why, slope_deg, pond, t_end}
// Messages out: {type: "status", text} | {type: "found", file} (numpy's wheel is there) |
//   {type: "ready", numpy} | {type: "progress", t, t_end,
//   step, wall} | {type: "done", bytes (Uint8Array: a one-run container, see page.py)} |
//   {type: "error", phase, message}
// Before booting Pyodide (seconds of work) the worker checks that the distribution lists
// numpy and that its wheel is there, so a distribution without numpy fails at once.  With
// ``numpy_wheel`` (the build's pinned wheel beside the runtime) it checks that wheel's tags
// against the runtime's ABI and that the server has it, and loads it by URL.
let phase = "start";
const REBUILD = "build the page with `python -m app.web build` (it fetches the pinned numpy " +
  "wheel by pip, app/web/wheel.py) or give it a full Pyodide with --pyodide-url";

// Why the wheel ``file`` (name-version-python-abi-platform.whl) does not fit the Pyodide
// whose pyodide-lock.json ``info`` is given, or "" when it fits.
function wheelMismatch(file, info) {
  const parts = file.replace(/\.whl$/, "").split("-");
  if (!file.endsWith(".whl") || parts.length < 5) return `${file} is not a wheel file name`;
  const [py, abi, plat] = parts.slice(-3);
  const [maj, min] = String(info.python || "").split(".");
  const tag = `cp${maj}${min}`, need = `pyemscripten_${info.abi_version}_${info.arch || "wasm32"}`;
  const wrong = [];
  if (!py.split(".").includes(tag)) wrong.push(`python ${py} (needs ${tag})`);
  if (abi !== tag) wrong.push(`abi ${abi} (needs ${tag})`);
  if (plat !== need) wrong.push(`platform ${plat} (needs ${need})`);
  return wrong.length ? "wrong " + wrong.join(", ") : "";
}
const post = (m, transfer) => self.postMessage(m, transfer || []);

async function run(m) {
  const base = new URL(m.pyodide_url, self.location.href).href.replace(/\/?$/, "/");
  phase = "probe";
  post({ type: "status", text: `Looking for numpy in the Pyodide distribution at ${base}` });
  let lock;
  try {
    const r = await fetch(base + "pyodide-lock.json");
    if (!r.ok) throw new Error(`HTTP ${r.status}`);
    lock = await r.json();
  } catch (e) {
    throw new Error(`no Pyodide distribution at ${base} (pyodide-lock.json: ${e.message})`);
  }
  let wheelUrl = null, npVersion;
  if (m.numpy_wheel) {
    // the build's pinned wheel, beside the page's own runtime (app/web/wheel.py)
    const file = m.numpy_wheel.split("/").pop();
    const wrong = wheelMismatch(file, lock.info || {});
    if (wrong) {
      throw new Error(`the numpy wheel ${file} does not fit this Pyodide ` +
                      `(Python ${(lock.info || {}).python}): ${wrong}; ` + REBUILD);
    }
    wheelUrl = new URL(m.numpy_wheel, self.location.href).href;
    const head = await fetch(wheelUrl, { method: "HEAD" });
    if (!head.ok && head.status !== 405) {
      throw new Error(`numpy's wheel is not on this server (${file}: HTTP ${head.status}); ` +
                      REBUILD);
    }
    npVersion = file.split("-")[1];
  } else {
    const np = lock.packages && lock.packages.numpy;
    if (!np) throw new Error(`the Pyodide distribution at ${base} lists no numpy`);
    const head = await fetch(base + np.file_name, { method: "HEAD" });
    if (!head.ok && head.status !== 405) {
      throw new Error(`numpy is not in the Pyodide distribution at ${base} ` +
                      `(${np.file_name}: HTTP ${head.status}); ` +
                      (m.why ? `${m.why}; ` : "") + REBUILD);
    }
    wheelUrl = null;
    npVersion = np.version;
  }
  const found = wheelUrl || base + lock.packages.numpy.file_name;
  post({ type: "found", file: found });
  phase = "pyodide";
  post({ type: "status", text: "Starting Pyodide in the worker" });
  const { loadPyodide } = await import(base + "pyodide.mjs");
  const py = await loadPyodide({ indexURL: base, packageBaseUrl: base });
  phase = "numpy";
  post({ type: "status", text: `Loading numpy ${npVersion}` });
  const problems = [];
  await py.loadPackage(wheelUrl || "numpy", { messageCallback: () => {},
                                  errorCallback: (s) => problems.push(s) });
  let version;
  try {
    version = py.runPython("import numpy\nnumpy.__version__");
  } catch (e) {
    throw new Error(`numpy did not load: ${problems.join("; ") || e.message}`);
  }
  post({ type: "ready", numpy: version });
  phase = "run";
  const zr = await fetch(new URL("./live.zip", self.location.href));
  if (!zr.ok) throw new Error(`live.zip: HTTP ${zr.status}`);
  py.unpackArchive(await zr.arrayBuffer(), "zip", { extractDir: "/home/pyodide/live" });
  py.globals.set("post_progress", (t, t_end, step, wall) =>
    post({ type: "progress", t, t_end, step, wall }));
  py.globals.set("request", py.toPy({ slope_deg: m.slope_deg, pond: m.pond, t_end: m.t_end }));
  const out = py.runPython(`
import sys
sys.path.insert(0, "/home/pyodide/live")
from app.web.live import run_live
run_live(request["slope_deg"], request["pond"], request["t_end"], progress=post_progress)
`);
  let bytes;
  const buf = out.getBuffer("u8");
  try {
    bytes = buf.data.slice();  // a copy that outlives the Python object
  } finally {
    buf.release();
    out.destroy();
  }
  post({ type: "done", bytes }, [bytes.buffer]);
}

self.addEventListener("message", (e) => {
  if (!e.data || e.data.cmd !== "run") return;
  run(e.data).catch((err) =>
    post({ type: "error", phase, message: String((err && err.message) || err) }));
});
