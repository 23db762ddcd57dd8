"""Workstation responsiveness measured in the browser (issue 10 item 10), on the bundled sample.

    python benchmarks/bench_browser_latency.py [EPISODE] [--edits 8] [--steps 10] [--slider "λ_pos"]
        [--no-trace] [--no-tabs] [--dpr 0.5] [--experiment no-shadows ...] [--render-probe] [--out DIR]

Starts the workstation as deployed (``robopaint-studio serve`` in a new process, from the tree this file is in;
with tracing, the same CLI entry point run by this file with wrappers around the server's methods installed
first), opens it in headless Chromium with SwiftShader WebGL through the test harness (``tests/browser.py``,
1600x1000 window) and measures with timestamps taken in the page (``performance.timeOrigin +
performance.now()``, epoch milliseconds: the same clock as the server's ``time.time()``):

(a) edit to visible: from the click on a Tuning slider's track (a new value each time) to the end of the first
    animation frame that rendered the DexH13 hand's nodes changed (an in-page ``requestAnimationFrame`` wrapper
    compares a signature of the nodes' three.js objects -- poses, instance matrices, geometry -- whenever
    ``__viserTestpoints.rendererInfo.render.frame`` advanced) (budget <= 0.5 s);
(b) drag: the timeline "Frame" slider moved ``--steps`` steps with ArrowRight keydowns, one every ``--interval``
    s, dispatched in the page at the user's moments (not waiting for the page), and per step the time until the
    page shows that frame: the time label's "frame N" in the DOM, the camera ``<img>`` sources replaced and the
    glove's nodes rendered moved (budget <= 0.3 s per step);
(c) two tabs: whether a frame step in one tab moves the other tab's frame.

Also the breakdown: server side from the trace (wrapped Workstation / Studio / EpisodeScene methods, the episode
solve, image encoding, viser's incoming messages and websocket sends, per-thread CPU, the event loop's lag);
browser side from the websocket worker's decoded batches (message kinds, bytes), the rendered frames (their
animation-frame callback times), animation frames asked for and not given, long tasks, and the CPU time of each
Chromium process (SwiftShader runs WebGL and the page's compositing in the GPU process). ``--no-trace`` runs the
real ``python -m robopaint_studio.cli serve`` without any wrapper (browser figures only).

What a fix would gain, without changing the project: ``--dpr 0.5`` opens the page with viser's ``?fixedDpr=0.5``
(the 3D view at half resolution); ``--experiment`` applies a benchmark-only change to the served workstation
(``no-shadows``, ``no-frustum-images``, ``no-gui-images``); ``--render-probe`` only measures the software-WebGL
cost per 3D frame (viser's default lights casting shadows or not, frustum images, an empty scene; full and half
resolution). Writes ``trace.jsonl`` (server), ``page_main.json`` (browser), ``results.json`` and screenshots
under ``--out`` (default: a new temp folder).

The machine matters: on a small one the browser's GPU process, the server and anything else running share the
cores, so compare runs made side by side, and read the CPU lines (they say what the other processes took).
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import os
import queue
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

# --------------------------------------------------------------------------------------------------------------
# Server side (the --_serve mode): wrappers that log calls to a JSON-lines trace, then the real CLI.
# --------------------------------------------------------------------------------------------------------------
_TRACE: Any = None
_TRACE_LOCK = threading.Lock()


def _emit(rec: dict[str, Any]) -> None:
    line = json.dumps(rec, separators=(",", ":"), default=str)
    with _TRACE_LOCK:
        _TRACE.write(line + "\n")


def _now_ms() -> float:
    return time.time() * 1000.0


def _wrap(owner: Any, attr: str, label: str, *, arg: bool = False) -> None:
    fn = getattr(owner, attr)

    @functools.wraps(fn)
    def wrapper(*a: Any, **k: Any) -> Any:
        t0, c0 = _now_ms(), time.thread_time()
        try:
            return fn(*a, **k)
        finally:
            rec = {"ev": "call", "name": label, "t0": t0, "t1": _now_ms(), "cpu": (time.thread_time() - c0) * 1e3,
                   "th": threading.current_thread().name}  # fmt: skip
            if arg and len(a) > 1 and isinstance(a[1], (int, np.integer)):
                rec["arg"] = int(a[1])
            _emit(rec)

    setattr(owner, attr, wrapper)


def _install_server_trace(path: Path) -> None:
    global _TRACE
    _TRACE = open(path, "w", buffering=1)  # noqa: SIM115 - lives as long as the process
    import viser._scene_api as scene_api
    import viser.infra._infra as infra
    import websockets.asyncio.connection as wsconn

    from robopaint_studio.app import scene, studio, workstation
    from robopaint_studio.app.workstation import frames as ws_frames
    from robopaint_studio.app.workstation import page as ws_page
    from robopaint_studio.retarget import jobs

    W, S, E = workstation.Workstation, studio.Studio, scene.EpisodeScene
    for name in ("on_param_edit", "apply_params", "set_frame", "_show_images", "_paint", "_on_progress",
                 "_on_solved", "_on_episode"):  # fmt: skip
        _wrap(W, name, f"Workstation.{name}")
    _wrap(W, "_render", "Workstation._render", arg=True)
    for name in ("set_params", "solution_at", "start_episode_solve", "camera_image", "_series", "solve_robot"):
        _wrap(S, name, f"Studio.{name}")
    _wrap(S, "frame_view", "Studio.frame_view", arg=True)
    for name in ("update", "set_camera_images", "_update_hand"):
        _wrap(E, name, f"EpisodeScene.{name}")
    for module in (ws_frames, ws_page):  # the frame worker's marker and the new series' curves
        _wrap(module, "fill_plots", "fill_plots")
    _wrap(jobs.RetargetSession, "_run", "RetargetSession._run (episode solve)")
    _wrap(scene_api, "cv2_imencode_with_fallback", "viser image encode")
    _install_experiments(os.environ.get("BENCH_EXPERIMENTS", "").split(","))

    orig_incoming = infra.WebsockMessageHandler._handle_incoming_message

    async def incoming(self: Any, client_id: Any, message: Any) -> Any:
        if type(self).__name__ == "WebsockServer":
            rec = {"ev": "recv", "t": _now_ms(), "type": type(message).__name__, "client": int(client_id)}
            if hasattr(message, "uuid"):
                rec["uuid"] = message.uuid
            _emit(rec)
        return await orig_incoming(self, client_id, message)

    infra.WebsockMessageHandler._handle_incoming_message = incoming  # type: ignore[method-assign]

    orig_send = wsconn.Connection.send

    async def send(self: Any, message: Any, *a: Any, **k: Any) -> Any:
        t0 = _now_ms()
        try:
            return await orig_send(self, message, *a, **k)
        finally:
            n = len(message) if isinstance(message, (bytes, bytearray, memoryview, str)) else -1
            _emit({"ev": "send", "t0": t0, "t1": _now_ms(), "n": n, "conn": id(self)})

    wsconn.Connection.send = send  # type: ignore[method-assign]

    orig_server_init = infra.WebsockServer.start

    def start(self: Any) -> Any:
        out = orig_server_init(self)
        threading.Thread(target=_loop_lag_monitor, args=(self,), name="bench-lag", daemon=True).start()
        return out

    infra.WebsockServer.start = start  # type: ignore[method-assign]
    threading.Thread(target=_cpu_sampler, name="bench-cpu", daemon=True).start()


EXPERIMENTS = {
    "no-shadows": "the default lights cast no shadows (server.scene.configure_default_lights(cast_shadow=False))",
    "no-frustum-images": "no camera images on the 3D frustums (EpisodeScene.set_camera_images does nothing)",
    "no-gui-images": "no camera images in the GUI panel (Workstation._show_images does nothing)",
}


def _install_experiments(names: list[str]) -> None:
    """Benchmark-only changes to the served workstation, to measure what a fix would gain."""
    from robopaint_studio.app import scene, workstation

    names = [n for n in names if n]
    for name in names:
        if name not in EXPERIMENTS:
            raise SystemExit(f"unknown experiment {name!r}; known: {', '.join(EXPERIMENTS)}")
    if "no-shadows" in names:
        init = workstation.Workstation.__init__

        def patched_init(self: Any, server: Any, *a: Any, **k: Any) -> None:
            init(self, server, *a, **k)
            server.scene.configure_default_lights(enabled=True, cast_shadow=False)

        workstation.Workstation.__init__ = patched_init  # type: ignore[method-assign]
    if "no-frustum-images" in names:
        scene.EpisodeScene.set_camera_images = lambda self, images: None  # type: ignore[method-assign]
    if "no-gui-images" in names:
        workstation.Workstation._show_images = lambda self, images: None  # type: ignore[method-assign]


def _loop_lag_monitor(server: Any, period_s: float = 0.05) -> None:
    """How late viser's event loop runs a callback posted to it (it serialises and sends every message, and
    dispatches every incoming one): the loop blocked, or this thread or the loop waiting for the interpreter."""
    while getattr(server, "_background_event_loop", None) is None:
        time.sleep(0.05)
    loop = server._background_event_loop
    while True:
        posted = time.perf_counter()

        def ran(posted: float = posted) -> None:
            lag = (time.perf_counter() - posted) * 1e3
            if lag > 20:
                _emit({"ev": "lag", "t": _now_ms(), "ms": lag})

        with contextlib.suppress(RuntimeError):
            loop.call_soon_threadsafe(ran)
        time.sleep(period_s)


def _cpu_sampler(period_s: float = 0.1) -> None:
    """CPU time per thread of this process every period (Python threads by name; the others as native)."""
    tick = os.sysconf("SC_CLK_TCK")
    last: dict[int, float] = {}
    while True:
        t_req = time.perf_counter()
        time.sleep(period_s)
        late = (time.perf_counter() - t_req - period_s) * 1e3
        names = {t.native_id: t.name for t in threading.enumerate()}
        deltas: dict[str, float] = defaultdict(float)
        for entry in os.scandir("/proc/self/task"):
            try:
                with open(f"{entry.path}/stat") as f:
                    parts = f.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            tid = int(entry.name)
            cpu = (int(parts[11]) + int(parts[12])) / tick * 1e3
            d = cpu - last.get(tid, 0.0)
            last[tid] = cpu
            if d > 0:
                name = names.get(tid, "native")
                if name.startswith("ThreadPoolExecutor"):
                    name = name.rsplit("_", 1)[0]
                deltas[name] += d
        _emit({"ev": "cpu", "t": _now_ms(), "late": late, "ms": dict(deltas)})


def _serve_main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trace", type=Path, required=True)
    ap.add_argument("rest", nargs=argparse.REMAINDER)
    args = ap.parse_args(argv)
    from robopaint_studio.cli import limit_malloc_arenas, main

    limit_malloc_arenas()
    _install_server_trace(args.trace)
    return main(args.rest)


# --------------------------------------------------------------------------------------------------------------
# Browser side: the script installed in every page before viser's own.
# --------------------------------------------------------------------------------------------------------------
PAGE_JS = r"""
(() => {
  if (window.__bench) return;
  const T0 = performance.timeOrigin;
  const now = () => T0 + performance.now();
  const B = window.__bench = {
    batches: [], sends: [], renders: [], inputs: [], labels: [], imgs: [], imgloads: [], longtasks: [],
    rafWaits: [],
    groups: {
      dex: ['/episode/dexh13/', '/episode/dex_taxels/', '/episode/dex_skeleton/', '/episode/wrist_axes/dexh13_'],
      glove: ['/episode/glove/', '/episode/glove_taxels/', '/episode/wrist_axes/glove_', '/episode/objects/'],
      frustums: ['/episode/cameras/'],
    },
    sig: {}, lastFrame: -1, label: null,
  };
  for (const type of ['pointerdown', 'keydown']) {
    window.addEventListener(type, (e) => B.inputs.push({t: now(), type, key: e.key || null}), true);
  }
  try {
    new PerformanceObserver((list) => {
      for (const e of list.getEntries()) B.longtasks.push({t: T0 + e.startTime, dur: e.duration});
    }).observe({entryTypes: ['longtask']});
  } catch (e) {}

  // -- the websocket worker's decoded batches (one per websocket frame) and the page's sends ----------------
  const LABEL_RE = /t = [-\d.]+ s \/ [-\d.]+ s, frame (\d+)/;
  function bin(v, depth) {
    if (v == null || depth > 4) return 0;
    if (ArrayBuffer.isView(v)) return v.byteLength;
    if (typeof v !== 'object') return 0;
    let n = 0;
    for (const k in v) n += bin(v[k], depth + 1);
    return n;
  }
  function kind(m) {
    const u = m.updates;
    if (u && typeof u === 'object') return m.type + '[' + Object.keys(u).sort().join(',') + ']';
    return m.type;
  }
  function summarize(messages) {
    const kinds = {}, bytes = {};
    const names = new Set();
    let labelFrame = null, wireBytes = 0;
    for (const m of messages) {
      const k = kind(m);
      kinds[k] = (kinds[k] || 0) + 1;
      const b = bin(m, 0);
      bytes[k] = (bytes[k] || 0) + b;
      if (typeof m.name === 'string') names.add(m.name);
      if (m.updates && typeof m.updates === 'object') {
        for (const key in m.updates) {
          const c = m.updates[key];
          if (typeof c === 'string') { const r = LABEL_RE.exec(c); if (r) labelFrame = +r[1]; }
        }
      }
      // the whole websocket frame: every typed array views the frame's ArrayBuffer
      (function find(v, d) {
        if (v == null || d > 4 || wireBytes) return;
        if (ArrayBuffer.isView(v)) { wireBytes = v.buffer.byteLength; return; }
        if (typeof v === 'object') for (const key in v) find(v[key], d + 1);
      })(m, 0);
    }
    return {kinds, bytes, names: [...names], labelFrame, wireBytes};
  }
  const NativeWorker = window.Worker;
  window.Worker = class extends NativeWorker {
    constructor(...args) {
      super(...args);
      this.addEventListener('message', (e) => {
        const d = e.data;
        if (!d || d.type !== 'message_batch') return;
        const t = now();
        const s = summarize(d.messages);
        s.t = t; s.n = d.messages.length; s.ms = now() - t;
        B.batches.push(s);
      });
    }
    postMessage(data, transfer) {
      if (data && data.type === 'send' && data.message) {
        const m = data.message;
        B.sends.push({t: now(), type: m.type, uuid: m.uuid ?? null,
                      updates: m.updates ? JSON.stringify(m.updates).slice(0, 120) : null});
      }
      return transfer === undefined ? super.postMessage(data) : super.postMessage(data, transfer);
    }
  };

  // -- rendered frames: which groups of scene nodes changed since the previous rendered frame ----------------
  function mix(acc, v) { return (acc * 1.000003 + (+v || 0) * 0.618034) % 1e7; }
  function mixArr(acc, a) {
    if (!a) return acc;
    const step = Math.max(1, Math.floor(a.length / 4096));
    for (let i = 0; i < a.length; i += step) acc = mix(acc, a[i]);
    return mix(acc, a.length);
  }
  function hashStr(s) { let h = 0; for (let i = 0; i < s.length; i++) h = (h * 31 + s.charCodeAt(i)) % 1e6; return h; }
  function sigOf(nodes, prefixes) {
    let acc = 0, n = 0;
    for (const name in nodes) {
      if (!prefixes.some((p) => name.startsWith(p))) continue;
      const o = nodes[name];
      if (!o || !o.traverse) continue;
      o.traverse((c) => {
        n++;
        const p = c.position, q = c.quaternion;
        acc = mix(mix(mix(mix(mix(mix(mix(mix(acc, p.x), p.y), p.z), q.x), q.y), q.z), q.w), c.visible ? 1 : 2);
        const tex = c.matricesTexture;
        if (tex && tex.image && tex.image.data) acc = mixArr(acc, tex.image.data);
        if (c.instanceMatrix) acc = mix(acc, c.instanceMatrix.version);
        const g = c.geometry;
        if (g && g.attributes) {
          acc = mix(acc, hashStr(g.uuid));
          for (const k in g.attributes) { const a = g.attributes[k]; acc = mixArr(mix(acc, a.version), a.array); }
        }
        const mat = c.material;
        if (mat && mat.map) acc = mix(mix(acc, hashStr(mat.map.uuid)), mat.map.version);
      });
    }
    return acc.toFixed(4) + ':' + n;
  }
  function probe(t0) {
    const info = window.__viserTestpoints && window.__viserTestpoints.rendererInfo;
    if (!info) return;
    const f = info.render.frame;
    if (f === B.lastFrame) return;
    B.lastFrame = f;
    const t1 = performance.now();
    const nodes = (window.__viserMutable && window.__viserMutable.nodeRefFromName) || {};
    const changed = [];
    for (const g in B.groups) {
      const s = sigOf(nodes, B.groups[g]);
      if (B.sig[g] !== undefined && s !== B.sig[g]) changed.push(g);
      B.sig[g] = s;
    }
    B.renders.push({t: T0 + t1, dur: t1 - t0, frame: f, calls: info.render.calls, changed,
                    probeMs: performance.now() - t1});
  }
  const nativeRaf = window.requestAnimationFrame.bind(window);
  window.requestAnimationFrame = (cb) => {
    const asked = performance.now();
    return nativeRaf((ts) => {
      const t0 = performance.now();
      // an animation frame asked for and not given for long: the browser could not produce frames
      if (t0 - asked > 50) B.rafWaits.push({t: T0 + asked, ms: t0 - asked});
      try { return cb(ts); } finally { probe(t0); }
    });
  };

  // -- the DOM: the time label's frame, camera <img> sources and their loads -----------------------------------
  const imgIds = new WeakMap(); let nextImg = 0;
  const imgId = (el) => { if (!imgIds.has(el)) imgIds.set(el, nextImg++); return imgIds.get(el); };
  function checkText(text) {
    if (!text) return;
    const r = LABEL_RE.exec(text);
    if (r && +r[1] !== B.label) { B.label = +r[1]; B.labels.push({t: now(), frame: B.label}); }
  }
  let labelEl = null;
  function findLabel() {
    if (labelEl && labelEl.isConnected) return labelEl;
    const r = document.evaluate("//*[not(*)][starts-with(normalize-space(.), 't = ')]", document, null,
                                XPathResult.FIRST_ORDERED_NODE_TYPE, null);
    labelEl = r.singleNodeValue;
    return labelEl;
  }
  function start() {
    new MutationObserver((muts) => {
      for (const m of muts) {
        if (m.type === 'attributes' && m.target.tagName === 'IMG') {
          B.imgs.push({t: now(), id: imgId(m.target)});
        } else if (m.type === 'childList') {
          for (const n of m.addedNodes) {
            if (n.nodeType === 1 && n.tagName === 'IMG') B.imgs.push({t: now(), id: imgId(n), added: true});
          }
        }
      }
      const el = findLabel();
      if (el) checkText(el.textContent);
    }).observe(document.documentElement, {subtree: true, childList: true, characterData: true,
                                          attributes: true, attributeFilter: ['src']});
    document.addEventListener('load', (e) => {
      if (e.target && e.target.tagName === 'IMG') B.imgloads.push({t: now(), id: imgId(e.target)});
    }, true);
  }
  if (document.documentElement) start(); else document.addEventListener('DOMContentLoaded', start);
})();
"""

_JS_TAKE = """() => {
  const B = window.__bench, out = {};
  const keys = ['batches', 'sends', 'renders', 'inputs', 'labels', 'imgs', 'imgloads', 'longtasks', 'rafWaits'];
  for (const k of keys) out[k] = B[k];
  out.label = B.label; out.now = performance.timeOrigin + performance.now();
  return out;
}"""


# --------------------------------------------------------------------------------------------------------------
# The benchmark
# --------------------------------------------------------------------------------------------------------------
def _stats(xs: list[float]) -> str:
    a = np.array([x for x in xs if x is not None and np.isfinite(x)], float)
    if a.size == 0:
        return "n/a"
    return f"median {np.median(a):.0f}, p90 {np.percentile(a, 90):.0f}, max {a.max():.0f} ms (n={a.size})"


def _fmt(x: float | None) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{x:.0f}"


def _read_trace(path: Path | None) -> list[dict[str, Any]]:
    if path is None or not path.exists():
        return []
    out = []
    for line in path.read_text().splitlines():
        with contextlib.suppress(json.JSONDecodeError):
            out.append(json.loads(line))
    return out


def _proc_cpu_ms(pids: list[int]) -> dict[str, float]:
    """CPU ms so far per Chromium process type (browser, renderer, gpu-process, utility, ...)."""
    tick = os.sysconf("SC_CLK_TCK")
    out: dict[str, float] = defaultdict(float)
    for pid in pids:
        try:
            stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace").split()
        except OSError:
            continue
        kind = next((c.split("=", 1)[1] for c in cmd if c.startswith("--type=")), Path(cmd[0]).name if cmd else "?")
        if kind == "chromium":
            kind = "browser"
        out[kind] += (int(stat[11]) + int(stat[12])) / tick * 1e3
    return dict(out)


def _self_cpu_ms(pid: int) -> float:
    tick = os.sysconf("SC_CLK_TCK")
    try:
        stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return float("nan")
    return (int(stat[11]) + int(stat[12])) / tick * 1e3


def _machine_busy_ms() -> float:
    """CPU ms spent so far by the whole machine (every core, every process)."""
    tick = os.sysconf("SC_CLK_TCK")
    f = Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]
    user, nice, system, _idle, _iowait, irq, softirq, steal = (int(x) for x in f[:8])
    return (user + nice + system + irq + softirq + steal) / tick * 1e3


class Server:
    """``robopaint-studio serve`` in a new process (traced: through this file's --_serve mode)."""

    def __init__(self, episode: Path, port: int, trace: Path | None, experiments: list[str] | None = None) -> None:
        if trace is None:
            cmd = [sys.executable, "-m", "robopaint_studio.cli", "serve", str(episode), "--port", str(port),
                   "--user", "bench"]  # fmt: skip
        else:
            cmd = [sys.executable, str(Path(__file__).resolve()), "--_serve", "--trace", str(trace), "serve",
                   str(episode), "--port", str(port), "--user", "bench"]  # fmt: skip
        self.trace = trace
        t0 = time.perf_counter()
        # the server runs the tree this file is in (a checkout of another commit, too), not the installed one
        path = os.pathsep.join(x for x in (str(ROOT), os.environ.get("PYTHONPATH", "")) if x)
        env = {**os.environ, "BENCH_EXPERIMENTS": ",".join(experiments or []), "PYTHONPATH": path}
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT,
                                     env=env)  # fmt: skip
        self.lines: queue.Queue[str] = queue.Queue()
        self.url = ""
        for line in self.proc.stdout:  # type: ignore[union-attr]
            if "robopaint studio: http" in line:
                self.url = line.split("robopaint studio: ", 1)[1].split()[0]
                break
        else:
            raise RuntimeError(f"serve exited with {self.proc.wait()} before it was ready")
        self.ready_s = time.perf_counter() - t0
        threading.Thread(target=self._drain, daemon=True).start()

    def _drain(self) -> None:
        for line in self.proc.stdout:  # type: ignore[union-attr]
            self.lines.put(line)

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(5)


def _snapshot(profile: Path, server_pid: int) -> dict[str, Any]:
    chrome = _proc_cpu_ms(chromium_pids_of(profile))
    return {"t": time.time() * 1000, "chrome": chrome, "server": _self_cpu_ms(server_pid),
            "me": time.process_time() * 1e3, "machine": _machine_busy_ms()}  # fmt: skip


def chromium_pids_of(profile: Path) -> list[int]:
    from tests.browser import chromium_pids

    return chromium_pids(profile)


def _cpu_line(a: dict[str, Any], b: dict[str, Any]) -> str:
    wall = b["t"] - a["t"]
    chrome = _diff(a["chrome"], b["chrome"])
    server, me, machine = b["server"] - a["server"], b["me"] - a["me"], b["machine"] - a["machine"]
    others = machine - server - me - sum(chrome.values())
    return (
        f"    CPU over {wall / 1000:.1f} s on {os.cpu_count()} cores: server {server:.0f} ms, chromium "
        + ", ".join(f"{k} {v:.0f}" for k, v in sorted(chrome.items(), key=lambda kv: -kv[1]))
        + f" ms, this script {me:.0f} ms, other processes on the machine {max(others, 0):.0f} ms"
    )


def _open_tab(page: Any, name: str) -> None:
    page.get_by_role("tab", name=name).click()
    page.wait_for_timeout(300)


def _quiet(page: Any, quiet_ms: float = 400.0, timeout_s: float = 15.0) -> None:
    """Wait until no websocket batch arrived and nothing rendered for quiet_ms (or timeout)."""
    with contextlib.suppress(Exception):
        page.wait_for_function(
            """(q) => { const B = window.__bench, t = performance.timeOrigin + performance.now();
                        const lb = B.batches.length ? B.batches[B.batches.length - 1].t : 0;
                        const lr = B.renders.length ? B.renders[B.renders.length - 1].t : 0;
                        return t - Math.max(lb, lr) > q; }""",
            arg=quiet_ms,
            timeout=timeout_s * 1000,
            polling=100,
        )


_JS_THROUGHPUT = """async ([ms, render]) => {
  const info = window.__viserTestpoints.rendererInfo, m = window.__viserMutable;
  const f0 = info.render.frame, t0 = performance.now();
  let rafs = 0;
  await new Promise((res) => {
    function tick() {
      rafs++;
      if (performance.now() - t0 > ms) return res();
      if (render) m.requestRender();
      requestAnimationFrame(tick);
    }
    requestAnimationFrame(tick);
  });
  const c = m.canvas;
  return {rendered: info.render.frame - f0, rafs, ms: performance.now() - t0, canvas: [c.width, c.height],
          calls: info.render.calls, triangles: info.render.triangles};
}"""


def render_throughput(page: Any, profile: Path, seconds: float = 3.0) -> dict[str, Any]:
    """Animation frames per second with nothing to draw, then with the 3D scene re-rendered every frame, with the
    CPU time of Chromium's GPU process (SwiftShader: where WebGL and the page's compositing run) meanwhile."""

    def gpu() -> float:
        return _proc_cpu_ms(chromium_pids_of(profile)).get("gpu-process", 0.0)

    frame = "() => window.__viserTestpoints.rendererInfo.render.frame"
    g0, f0, t0 = gpu(), page.evaluate(frame), time.perf_counter()
    time.sleep(seconds)  # the page left alone: viser's 1 Hz heartbeat frames only
    g1 = gpu()
    idle = {"rendered": page.evaluate(frame) - f0, "ms": (time.perf_counter() - t0) * 1000}
    rafs = page.evaluate(_JS_THROUGHPUT, [1000, False])  # animation frames with nothing to draw
    idle["gpu_ms"] = g1 - g0
    g1 = gpu()
    idle["rafs_per_s"] = rafs["rafs"] / rafs["ms"] * 1000
    busy = page.evaluate(_JS_THROUGHPUT, [seconds * 1000, True])
    g2 = gpu()
    busy["gpu_ms"] = g2 - g1
    return {"idle": idle, "render": busy}


_JS_VARIANT = """(variant) => {
  // benchmark-only changes to the page's three.js scene, undone by the next call ('default')
  const m = window.__viserMutable, s = m.scene;
  if (!window.__probeSaved) {
    window.__probeSaved = [];
    s.traverse((o) => window.__probeSaved.push([o, o.castShadow, o.layers.mask]));
  }
  for (const [o, cs, mask] of window.__probeSaved) { if (o.isLight) o.castShadow = cs; o.layers.mask = mask; }
  const hide = (o) => o.layers.set(31);  // layers are not inherited: hide each drawable itself
  if (variant.includes('noshadow')) s.traverse((o) => { if (o.isLight) o.castShadow = false; });
  if (variant.includes('nofrustumimg')) {
    for (const name in m.nodeRefFromName) {
      const o = m.nodeRefFromName[name];
      if (o && name.startsWith('/episode/cameras/')) o.traverse((c) => { if (c.material && c.material.map) hide(c); });
    }
  }
  if (variant.includes('empty')) s.traverse((o) => { if (o.isMesh || o.isPoints || o.isLine) hide(o); });
  m.requestRender();
  return variant;
}"""
PROBE_VARIANTS = ("default", "noshadow", "noshadow+nofrustumimg", "empty")


def render_probe(page: Any, profile: Path, rounds: int, seconds: float) -> list[dict[str, Any]]:
    """ms per rendered 3D frame and GPU-process CPU ms per frame for each PROBE_VARIANTS (interleaved rounds)."""
    out = []
    for r in range(rounds):
        for v in PROBE_VARIANTS:
            page.evaluate(_JS_VARIANT, v)
            page.wait_for_timeout(800)  # shader recompiles for the light change
            thr = render_throughput(page, profile, seconds)
            out.append({"round": r, "variant": v, **thr})
    page.evaluate(_JS_VARIANT, "default")
    return out


def _first(seq: list[dict[str, Any]], pred: Any) -> dict[str, Any] | None:
    return next((x for x in seq if pred(x)), None)


def measure_edits(page: Any, label: str, n_edits: int, settle_s: float) -> list[dict[str, Any]]:
    """Click the labelled tuning slider's track at two alternating places; per click, the page times."""
    from tests.browser import gui_control

    root = gui_control(page, label)
    track = root.locator(".mantine-Slider-track")
    track.scroll_into_view_if_needed()
    edits = []
    for k in range(n_edits):
        box = track.bounding_box()
        frac = (0.1, 0.4)[k % 2] + 0.02 * k  # a new value every time: no edit finds its solution cached
        before = page.evaluate("() => window.__bench.inputs.length")
        t_issue = time.time() * 1000
        page.mouse.click(box["x"] + frac * box["width"], box["y"] + box["height"] / 2)
        t_down = page.evaluate(f"() => window.__bench.inputs.slice({before}).find(e => e.type === 'pointerdown').t")
        t_in = min(t_issue, t_down)
        ok = True
        try:
            page.wait_for_function(
                "(t) => window.__bench.renders.some(r => r.t > t && r.changed.includes('dex'))",
                arg=t_in,
                timeout=30_000,
                polling=50,
            )
        except Exception:
            ok = False
        value = float(root.locator('[role="slider"]').get_attribute("aria-valuenow"))
        edits.append({"t_input": t_in, "pointerdown": t_down - t_in, "value": value,
                      "seen": ok})  # fmt: skip
        page.wait_for_timeout(settle_s * 1000)
        _quiet(page)
    return edits


_JS_DRAG = """([uuid, n, interval]) => new Promise((resolve) => {
  // keydowns on the Frame slider's thumb at the times a user would press (not waiting for the page), each timed
  // by its intended moment: a busy main thread delays these timers as it would delay a real keypress
  const thumb = document.querySelector(`[id="${uuid}"] [role="slider"]`);
  thumb.focus();
  const T0 = performance.timeOrigin, start = performance.now() + 50, out = [];
  for (let k = 0; k < n; k++) {
    setTimeout(() => {
      const t = performance.now();
      thumb.dispatchEvent(new KeyboardEvent('keydown', {key: 'ArrowRight', code: 'ArrowRight', bubbles: true}));
      thumb.dispatchEvent(new KeyboardEvent('keyup', {key: 'ArrowRight', code: 'ArrowRight', bubbles: true}));
      out.push({intended: T0 + start + k * interval, t: T0 + t, value: thumb.getAttribute('aria-valuenow')});
      if (out.length === n) resolve(out);
    }, start + k * interval - performance.now());
  }
})"""


def measure_drag(page: Any, n_steps: int, interval_s: float) -> dict[str, Any]:
    """ArrowRight on the Frame slider's thumb, one every interval_s, without waiting for the page."""
    from tests.browser import gui_control

    control = gui_control(page, "Frame")
    thumb = control.locator('[role="slider"]')
    f0 = int(float(thumb.get_attribute("aria-valuenow")))
    _quiet(page)
    presses = page.evaluate(_JS_DRAG, [control.get_attribute("id"), n_steps, interval_s * 1000])
    target = f0 + n_steps
    with contextlib.suppress(Exception):
        page.wait_for_function(f"() => window.__bench.label === {target}", timeout=60_000)
    _quiet(page, 800)
    return {"f0": f0, "keys": [p["intended"] for p in presses], "presses": presses}


def two_tabs(context: Any, page: Any, url: str) -> dict[str, Any]:
    from tests.browser import gui_control, wait_for_viser_scene

    other = context.new_page()
    try:
        other.goto(url, wait_until="domcontentloaded")
        wait_for_viser_scene(other, timeout_s=120, nodes=["/episode/dexh13/right"])
        _quiet(other, 800)
        read = "() => window.__bench.label"
        before_label = other.evaluate(read)
        thumb_o = gui_control(other, "Frame").locator('[role="slider"]')
        before_slider = thumb_o.get_attribute("aria-valuenow")
        thumb = gui_control(page, "Frame").locator('[role="slider"]')
        thumb.focus()
        for _ in range(3):
            page.keyboard.press("ArrowRight")
            page.wait_for_timeout(150)
        page.wait_for_timeout(3000)
        after_label = other.evaluate(read)
        after_slider = thumb_o.get_attribute("aria-valuenow")
        mine = page.evaluate(read)
    finally:
        other.close()
    return {"this_tab_frame": mine, "other_label": (before_label, after_label),
            "other_slider": (before_slider, after_slider),
            "moved": after_label != before_label or after_slider != before_slider}  # fmt: skip


# -- analysis --------------------------------------------------------------------------------------------------
def _calls(trace: list[dict[str, Any]], name: str, t0: float, t1: float) -> list[dict[str, Any]]:
    return [e for e in trace if e.get("ev") == "call" and e["name"] == name and t0 <= e["t0"] < t1]


def _align_sends(trace: list[dict[str, Any]], batches: list[dict[str, Any]]) -> list[float | None]:
    """Server send time (t0, epoch ms) of each page batch: the page's connection is the one whose sends
    line up with the batches (same count at the end, each send before its batch)."""
    by_conn: dict[int, list[float]] = defaultdict(list)
    for e in trace:
        if e.get("ev") == "send":
            by_conn[e["conn"]].append(e["t0"])
    best: list[float] | None = None
    for sends in by_conn.values():
        if len(sends) < len(batches):
            continue
        # the batches are the first len(batches) frames of this connection
        cand = sends[: len(batches)]
        bad = sum(1 for s, b in zip(cand, batches, strict=True) if s > b["t"] + 5)
        if bad <= len(batches) * 0.02 and (best is None or len(sends) < len(best)):
            best = cand
    return list(best) if best is not None else [None] * len(batches)


def analyse_edits(edits: list[dict[str, Any]], page: dict[str, Any], trace: list[dict[str, Any]],
                  t_end: float) -> list[dict[str, Any]]:  # fmt: skip
    """Per edit (ms after the input): the page's send, the server's handling, the websocket frame carrying the
    new hand (the first one with DexH13 nodes after the server's update, when traced), its arrival and the first
    rendered frame after it that shows the hand changed."""
    batches, renders, sends = page["batches"], page["renders"], page["sends"]
    send_t = _align_sends(trace, batches) if trace else [None] * len(batches)
    recvs = [x for x in trace if x.get("ev") == "recv" and x["type"] == "GuiUpdateMessage"]
    rows = []
    for k, e in enumerate(edits):
        t = e["t_input"]
        t_next = edits[k + 1]["t_input"] if k + 1 < len(edits) else t_end
        row: dict[str, Any] = {"value": e["value"], "pointerdown": e.get("pointerdown")}
        s = _first(sends, lambda x, t=t: x["t"] >= t and x["type"] == "GuiUpdateMessage")
        row["send"] = s["t"] - t if s else None
        with contextlib.suppress(TypeError, ValueError, KeyError):
            row["value"] = float(json.loads(s["updates"])["value"])  # what the page sent
        rv = _first(recvs, lambda x, t=t: x["t"] >= t)
        row["recv"] = rv["t"] - t if rv else None
        ope = _first(_calls(trace, "Workstation.on_param_edit", t, t_next), lambda x: True)
        ap = _first(_calls(trace, "Workstation.apply_params", t, t_next), lambda x: True)
        t_queued = t
        if ope:
            row["cb_start"], row["cb_end"] = ope["t0"] - t, ope["t1"] - t
        if ap:
            row["apply_ms"] = ap["t1"] - ap["t0"]
            sp = _first(_calls(trace, "Studio.set_params", ap["t0"], ap["t1"]), lambda x: True)
            up = _first(_calls(trace, "EpisodeScene.update", ap["t0"], ap["t1"]), lambda x: True)
            if sp:
                row["solve_ms"] = sp["t1"] - sp["t0"]
            if up:
                row["scene_update_ms"] = up["t1"] - up["t0"]
                t_queued = up["t1"] - 1  # the hand's messages are queued when the update ends
        jb = [j for j in _calls(trace, "RetargetSession._run (episode solve)", t - 60_000, t_next)
              if j["t0"] <= t <= j["t1"]]  # fmt: skip
        row["solve_running"] = bool(jb)
        ib = next((i for i, b in enumerate(batches) if b["t"] >= t_queued
                   and any(n.startswith("/episode/dexh13/") for n in b["names"])), None)  # fmt: skip
        t_arrive = t
        if ib is not None:
            t_arrive = batches[ib]["t"]
            row["arrive"] = t_arrive - t
            row["arrive_kb"] = batches[ib]["wireBytes"] / 1024
            if send_t[ib] is not None:
                row["wsend"] = send_t[ib] - t
        r = _first(renders, lambda x, ta=t_arrive: x["t"] >= ta and "dex" in x["changed"])
        row["visible"] = r["t"] - t if r else None
        row["render_ms"] = r["dur"] if r else None
        rb = [x for x in renders if t <= x["t"] < t_next]
        row["frames_drawn"] = len(rb)
        # everything this edit caused (the re-render of the frame: images, plots) until the next edit
        lastb = [b for b in batches if t <= b["t"] < t_next]
        row["batches"] = len(lastb)
        row["kb"] = sum(b["wireBytes"] for b in lastb) / 1024
        imgs = [x for x in page["imgs"] if t <= x["t"] < t_next]
        row["imgs_done"] = imgs[-1]["t"] - t if imgs else None
        rows.append(row)
    return rows


def analyse_drag(drag: dict[str, Any], page: dict[str, Any], trace: list[dict[str, Any]]) -> dict[str, Any]:
    """Per step: whether the server rendered that frame, when its websocket frame (the one carrying the frame's
    time label) arrived, and when the page showed it: the label in the DOM, the glove rendered moved (the first
    rendered frame with a glove change after the arrival, before the next frame's arrival) and the images."""
    batches, renders = page["batches"], page["renders"]
    keys, f0 = drag["keys"], drag["f0"]
    if not keys:
        return {"steps": [], "total": None}
    t_first = keys[0]
    label_batches = [b for b in batches if b["t"] >= t_first and b["labelFrame"] is not None]
    renders_srv = _calls(trace, "Workstation._render", t_first, float("inf"))
    steps = []
    shown_all = []
    for k, tk in enumerate(keys):
        frame = f0 + k + 1
        row: dict[str, Any] = {"frame": frame}
        if "presses" in drag:
            row["input_late"] = drag["presses"][k]["t"] - tk
        rn = _first(renders_srv, lambda x, fr=frame: x.get("arg") == fr)
        if rn:
            row["server_render"] = (rn["t0"] - tk, rn["t1"] - tk)
        idx = next((j for j, b in enumerate(label_batches) if b["labelFrame"] == frame), None)
        if idx is None:
            row["status"] = "not rendered by the server (a later frame superseded it)" if trace else "never sent"
            steps.append(row)
            continue
        b = label_batches[idx]
        t_next = label_batches[idx + 1]["t"] if idx + 1 < len(label_batches) else float("inf")
        row["arrive"] = b["t"] - tk
        row["kb"] = b["wireBytes"] / 1024
        lab = _first(page["labels"], lambda x, fr=frame: x["t"] >= t_first and x["frame"] == fr)
        if lab is None:
            row["status"] = "sent, never drawn (the next frame arrived before the page drew one)"
            steps.append(row)
            continue
        row["label"] = lab["t"] - tk
        r = _first(renders, lambda x, ta=b["t"]: x["t"] >= ta and "glove" in x["changed"])
        row["scene"] = r["t"] - tk if r and r["t"] < t_next else None
        imgs = [x for x in page["imgs"] if b["t"] - 1 <= x["t"] < t_next]
        row["imgs"] = imgs[-1]["t"] - tk if imgs else None
        row["n_imgs"] = len(imgs)
        parts = [v for v in (row["label"], row["scene"], row["imgs"]) if v is not None]
        row["shown"] = max(parts)
        shown_all.append(row["shown"] + tk)
        steps.append(row)
    last = steps[-1]
    total = (max(shown_all) - t_first) if shown_all and last.get("shown") is not None else None
    return {"steps": steps, "total": total, "t_first": t_first, "t_last_key": keys[-1]}


def _window_summary(page: dict[str, Any], trace: list[dict[str, Any]], t0: float, t1: float) -> dict[str, Any]:
    """Where the time went between t0 and t1 (epoch ms)."""
    out: dict[str, Any] = {"wall_ms": t1 - t0}
    kinds: Counter[str] = Counter()
    kbytes: Counter[str] = Counter()
    wire = 0
    nb = 0
    for b in page["batches"]:
        if t0 <= b["t"] < t1:
            nb += 1
            wire += b["wireBytes"]
            for k, v in b["kinds"].items():
                kinds[k] += v
                kbytes[k] += b["bytes"].get(k, 0)
    out["batches"], out["wire_kb"] = nb, wire / 1024
    out["kinds"] = kinds.most_common(12)
    out["bin_kb"] = {k: v / 1024 for k, v in kbytes.most_common(8)}
    rs = [r for r in page["renders"] if t0 <= r["t"] < t1]
    out["renders"], out["render_ms"] = len(rs), sum(r["dur"] for r in rs)
    tex = [r["dur"] for r in rs if "frustums" in r["changed"]]
    other = [r["dur"] for r in rs if "frustums" not in r["changed"]]
    out["render_tex"] = (len(tex), float(np.median(tex)) if tex else 0.0)
    out["render_other"] = (len(other), float(np.median(other)) if other else 0.0)
    out["render_max_ms"] = max((r["dur"] for r in rs), default=0.0)
    rw = [x for x in page["rafWaits"] if t0 <= x["t"] < t1]
    out["raf_waits"], out["raf_wait_ms"] = len(rw), sum(x["ms"] for x in rw)
    out["raf_wait_max"] = max((x["ms"] for x in rw), default=0.0)
    lt = [x for x in page["longtasks"] if t0 <= x["t"] < t1]
    out["longtasks"], out["longtask_ms"] = len(lt), sum(x["dur"] for x in lt)
    calls: dict[str, list[float]] = defaultdict(list)
    cpu: dict[str, float] = defaultdict(float)
    for e in trace:
        if e.get("ev") == "call" and t0 <= e["t0"] < t1:
            calls[e["name"]].append(e["t1"] - e["t0"])
        elif e.get("ev") == "cpu" and t0 <= e["t"] < t1:
            for k, v in e["ms"].items():
                cpu[k] += v
    out["calls"] = {k: (len(v), sum(v), max(v)) for k, v in sorted(calls.items(), key=lambda kv: -sum(kv[1]))}
    out["server_cpu"] = dict(sorted(cpu.items(), key=lambda kv: -kv[1]))
    lags = [e["ms"] for e in trace if e.get("ev") == "lag" and t0 <= e["t"] < t1]
    out["loop_lag"] = (len(lags), max(lags, default=0.0))
    late = [e["late"] for e in trace if e.get("ev") == "cpu" and t0 <= e["t"] < t1]
    out["sampler_late_max"] = max(late, default=0.0)
    return out


def _print_window(title: str, w: dict[str, Any], cpu_line: str) -> None:
    print(f"\n  where the time went during {title} ({w['wall_ms'] / 1000:.1f} s of wall time):")
    print(
        f"    websocket: {w['batches']} frames, {w['wire_kb']:.0f} KiB "
        f"(binary payload by message kind, KiB: " + ", ".join(f"{k} {v:.0f}" for k, v in w["bin_kb"].items()) + ")"
    )
    print("    messages: " + ", ".join(f"{k} x{n}" for k, n in w["kinds"]))
    print(
        f"    browser main thread: {w['renders']} rendered frames, {w['render_ms']:.0f} ms in their animation-frame "
        f"callbacks (max {w['render_max_ms']:.0f} ms); {w['longtasks']} long tasks, {w['longtask_ms']:.0f} ms; "
        f"animation frames asked for and given > 50 ms later: {w['raf_waits']} (worst {w['raf_wait_max']:.0f} ms)"
    )
    (nt, mt), (no, mo) = w["render_tex"], w["render_other"]
    print(
        f"    animation-frame callback (median): {mt:.0f} ms in the {nt} frames that uploaded new frustum images, "
        f"{mo:.0f} ms in the {no} others"
    )
    print(cpu_line)
    if w["server_cpu"]:
        print("      by thread: " + ", ".join(f"{k} {v:.0f}" for k, v in list(w["server_cpu"].items())[:8]) + " ms")
    if w["calls"]:
        print("      wall time in (calls, total ms, max ms):")
        for k, (n, tot, mx) in list(w["calls"].items())[:16]:
            print(f"        {k:42s} {n:4d} {tot:8.0f} {mx:8.0f}")
        n, mx = w["loop_lag"]
        print(
            f"      viser event loop late > 20 ms: {n} times (worst {mx:.0f} ms); "
            f"a sleeping thread woke up to {w['sampler_late_max']:.0f} ms late (interpreter contention)"
        )


def _diff(a: dict[str, float], b: dict[str, float]) -> dict[str, float]:
    return {k: b.get(k, 0.0) - a.get(k, 0.0) for k in b if b.get(k, 0.0) - a.get(k, 0.0) > 0}


def _print_probe(probe: list[dict[str, Any]]) -> None:
    print(
        "\n== software WebGL cost per rendered 3D frame (3 s of re-rendering every animation frame per row; "
        "medians over the rounds)"
    )
    print(f"  {'fixedDpr':>8} {'variant':24s} {'canvas':>10} {'ms/frame':>9} {'GPU-proc CPU ms/frame':>22} "
          f"{'idle: frames/s, GPU-proc ms/s':>30} {'draw calls':>10}")  # fmt: skip
    keys = sorted({(p["dpr"], p["variant"]) for p in probe}, key=lambda k: (-k[0], PROBE_VARIANTS.index(k[1])))
    for dpr, v in keys:
        rows = [p for p in probe if p["dpr"] == dpr and p["variant"] == v]
        ms = np.median([r["render"]["ms"] / max(r["render"]["rendered"], 1) for r in rows])
        gpu = np.median([r["render"]["gpu_ms"] / max(r["render"]["rendered"], 1) for r in rows])
        idle = np.median([r["idle"]["gpu_ms"] / r["idle"]["ms"] * 1000 for r in rows])
        idle_f = np.median([r["idle"]["rendered"] / r["idle"]["ms"] * 1000 for r in rows])
        c = rows[0]["render"]["canvas"]
        print(
            f"  {dpr:>8g} {v:24s} {c[0]:>5}x{c[1]:<4} {ms:>9.0f} {gpu:>22.0f} {idle_f:>20.1f} {idle:>9.0f} "
            f"{rows[0]['render']['calls']:>10}"
        )
    print(f"  load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")


def main() -> int:
    if len(sys.argv) > 1 and sys.argv[1] == "--_serve":
        return _serve_main(sys.argv[2:])
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("episode", type=Path, nargs="?")
    ap.add_argument("--edits", type=int, default=8)
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--interval", type=float, default=0.1, help="seconds between drag steps")
    ap.add_argument("--slider", default="λ_pos", help="the Tuning slider to edit (its label)")
    ap.add_argument("--settle", type=float, default=1.5, help="seconds to wait after an edit is visible")
    ap.add_argument("--no-trace", action="store_true", help="serve without the server-side wrappers")
    ap.add_argument("--no-tabs", action="store_true", help="skip the two-tab check")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument(
        "--dpr",
        type=float,
        default=None,
        help="open the page with viser's ?fixedDpr= (e.g. 0.5: the 3D view at half resolution)",
    )
    ap.add_argument(
        "--experiment",
        action="append",
        default=[],
        choices=sorted(EXPERIMENTS),
        help="a benchmark-only change to the served workstation (repeatable; needs the trace): "
        + "; ".join(f"{k}: {v}" for k, v in EXPERIMENTS.items()),
    )
    ap.add_argument(
        "--render-probe",
        action="store_true",
        help="only measure the software-WebGL cost per 3D frame: page variants (shadows off, no frustum "
        "images, empty scene) at full and half resolution",
    )
    ap.add_argument("--probe-rounds", type=int, default=2)
    args = ap.parse_args()
    if args.experiment and args.no_trace:
        ap.error("--experiment needs the traced server (drop --no-trace)")
    sys.path.insert(0, str(ROOT))
    from robopaint_studio.cli import bundled_sample_path
    from tests.browser import browser_page, free_port, gui_control, set_slider, wait_for_viser_scene

    out = args.out or Path(tempfile.mkdtemp(prefix="bench_browser_latency_"))
    out.mkdir(parents=True, exist_ok=True)
    src = (args.episode or bundled_sample_path()).resolve()
    folder = out / "episodes"
    folder.mkdir(exist_ok=True)
    episode = folder / src.name
    if not episode.exists():
        shutil.copy(src, episode)  # the workstation writes review files next to it: keep them out of the cache
    trace_path = None if args.no_trace else out / "trace.jsonl"
    print(
        f"episode {src.name} ({src.stat().st_size / 1e6:.0f} MB); output in {out}; "
        f"load average {os.getloadavg()[0]:.2f}; {os.cpu_count()} CPUs"
    )

    server = Server(episode, free_port(), trace_path, args.experiment)
    url = server.url + (f"/?fixedDpr={args.dpr:g}" if args.dpr else "")
    print(
        f"server {'traced' if trace_path else 'untraced'} ready in {server.ready_s:.1f} s at {url}"
        + (f"; experiments: {', '.join(args.experiment)}" if args.experiment else "")
    )
    profile = out / "chromium-profile"
    results: dict[str, Any] = {}
    ws_frames: list[tuple[float, int]] = []
    try:
        with browser_page(url, screenshot_dir=out / "shots", viewport=(1600, 1000),
                          user_data_dir=profile) as page:  # fmt: skip
            context = page.context
            context.add_init_script(PAGE_JS)

            def on_ws(ws: Any) -> None:
                def on_frame(payload: Any) -> None:
                    ws_frames.append((time.time() * 1000, len(payload)))

                ws.on("framereceived", on_frame)

            page.on("websocket", on_ws)
            page.reload(wait_until="domcontentloaded")  # the init script runs from this load on
            t_load = time.perf_counter()
            wait_for_viser_scene(page, timeout_s=180, nodes=["/episode/dexh13/right", "/episode/glove/right"])
            _quiet(page, 800, 60)
            print(f"page ready in {time.perf_counter() - t_load:.1f} s after the reload")
            n_frames = int(float(gui_control(page, "Frame").locator('[role="slider"]').get_attribute("aria-valuemax")))
            # a frame in the middle, where the hands hold the objects
            set_slider(page, "Frame", n_frames // 2)
            page.wait_for_function(f"() => window.__bench.label === {n_frames // 2}", timeout=60_000)
            _quiet(page, 800, 60)
            if args.render_probe:
                probe = []
                for dpr in [args.dpr] if args.dpr else [1.0, 0.5]:
                    if dpr != args.dpr:
                        page.goto(server.url + f"/?fixedDpr={dpr:g}", wait_until="domcontentloaded")
                        wait_for_viser_scene(page, timeout_s=180, nodes=["/episode/dexh13/right"])
                        _quiet(page, 800, 60)
                    for row in render_probe(page, profile, args.probe_rounds, 3.0):
                        probe.append({"dpr": dpr, **row})
                _print_probe(probe)
                (out / "render_probe.json").write_text(json.dumps(probe))
                return 0

            # (a) edits
            _open_tab(page, "Tuning")
            snap_a0 = _snapshot(profile, server.proc.pid)
            ta0 = snap_a0["t"]
            edits = measure_edits(page, args.slider, args.edits, args.settle)
            snap_a1 = _snapshot(profile, server.proc.pid)
            ta1 = snap_a1["t"]
            page.screenshot(path=str(out / "shots" / "after_edits.png"))

            # (b) drag
            _quiet(page, 1000, 60)
            snap_b0 = _snapshot(profile, server.proc.pid)
            tb0 = snap_b0["t"]
            drag = measure_drag(page, args.steps, args.interval)
            snap_b1 = _snapshot(profile, server.proc.pid)
            tb1 = snap_b1["t"]
            page.screenshot(path=str(out / "shots" / "after_drag.png"))
            _quiet(page, 1000, 60)
            snap_c0 = _snapshot(profile, server.proc.pid)
            thr = render_throughput(page, profile)
            snap_c1 = _snapshot(profile, server.proc.pid)
            pdata = page.evaluate(_JS_TAKE)
            (out / "page_main.json").write_text(json.dumps(pdata))

            # (c) two tabs
            tabs = None if args.no_tabs else two_tabs(context, page, url)
    finally:
        server.stop()
    trace = _read_trace(trace_path)

    # -- report -------------------------------------------------------------------------------------------------
    print(
        "\n== (a) edit to visible: pointerdown on the",
        repr(args.slider),
        "track -> the DexH13 hand rendered changed (ms after the input)",
    )
    rows = analyse_edits(edits, pdata, trace, ta1)
    hdr = (f"  {'#':>2} {'value':>6} {'solve?':>6} {'send':>6} {'recv':>6} {'cb0':>6} {'solve':>6} {'scene':>6} "
           f"{'cb1':>6} {'wsend':>6} {'arrive':>6} {'KiB':>6} {'VISIBLE':>8} {'cb':>5} {'imgs':>6} {'drawn':>5} "
           f"{'frames':>6} {'KiB':>6}")  # fmt: skip
    print(hdr)
    for k, r in enumerate(rows):
        print(
            f"  {k:>2} {r['value']:>6.2f} {'yes' if r.get('solve_running') else 'no':>6} {_fmt(r.get('send')):>6} "
            f"{_fmt(r.get('recv')):>6} {_fmt(r.get('cb_start')):>6} {_fmt(r.get('solve_ms')):>6} "
            f"{_fmt(r.get('scene_update_ms')):>6} {_fmt(r.get('cb_end')):>6} {_fmt(r.get('wsend')):>6} "
            f"{_fmt(r.get('arrive')):>6} {_fmt(r.get('arrive_kb')):>6} {_fmt(r.get('visible')):>8} "
            f"{_fmt(r.get('render_ms')):>5} {_fmt(r.get('imgs_done')):>6} {r['frames_drawn']:>5} {r['batches']:>6} "
            f"{r['kb']:>6.0f}"
        )
    print(
        "  columns: solve? = an episode solve was running at the input; send = the page sent the value (the slider "
        "sends on its next animation frame); recv = viser received it; cb0/cb1 = Workstation.on_param_edit "
        "began/ended; solve = Studio.set_params (ms); scene = its EpisodeScene.update (ms); wsend = the server sent "
        "the websocket frame with the hand; arrive = the page got it (KiB: its size); VISIBLE = the first frame "
        "rendered after that showing the changed hand ended; cb = that animation frame's callback (ms); imgs = the "
        "last camera <img> replaced; drawn = 3D frames rendered until the next edit; frames/KiB = websocket frames "
        "(and their size) until the next edit"
    )
    vis = [r.get("visible") for r in rows]
    print(f"  edit to visible: {_stats(vis)} (budget <= 500 ms)")
    results["edit_to_visible_ms"] = vis

    print(
        f"\n== (b) drag: {args.steps} ArrowRight presses on the Frame slider, one every {args.interval * 1000:.0f} ms "
        "(ms after each press)"
    )
    dres = analyse_drag(drag, pdata, trace)
    print(
        f"  {'step':>4} {'frame':>6} {'late':>5} {'render@srv':>12} {'arrive':>7} {'KiB':>6} {'label':>6} {'3D':>6} "
        f"{'imgs':>6} "
        f"{'n':>3} {'SHOWN':>6}"
    )
    for k, s in enumerate(dres["steps"]):
        sr = s.get("server_render")
        srs = f"{sr[0]:.0f}-{sr[1]:.0f}" if sr else "-"
        late = _fmt(s.get("input_late"))
        if s.get("status"):
            extra = f" {_fmt(s.get('arrive')):>7} {_fmt(s.get('kb')):>6}" if "arrive" in s else ""
            print(f"  {k + 1:>4} {s['frame']:>6} {late:>5} {srs:>12}{extra}  {s['status']}")
            continue
        print(
            f"  {k + 1:>4} {s['frame']:>6} {late:>5} {srs:>12} {_fmt(s.get('arrive')):>7} {_fmt(s.get('kb')):>6} "
            f"{_fmt(s.get('label')):>6} {_fmt(s.get('scene')):>6} {_fmt(s.get('imgs')):>6} {s.get('n_imgs', 0):>3} "
            f"{_fmt(s.get('shown')):>6}"
        )
    print(
        "  columns: late = the keydown ran this long after the user's moment (busy main thread); render@srv = "
        "Workstation._render of that frame began-ended; arrive = the websocket frame with the "
        "frame's time label reached the page (KiB); label = the DOM shows 'frame N'; 3D = the glove rendered moved; "
        "imgs = the last camera <img> replaced (n of them); SHOWN = the latest of label, 3D and images"
    )
    shown = [s.get("shown") for s in dres["steps"] if s.get("shown") is not None]
    n_skip = len(dres["steps"]) - len(shown)
    print(
        f"  per shown step: {_stats(shown)}; {n_skip} of {len(dres['steps'])} steps never shown (budget <= 300 ms each)"
    )
    if dres.get("total") is not None:
        print(
            f"  from the first press to the last frame shown: {dres['total']:.0f} ms (presses span "
            f"{dres['t_last_key'] - dres['t_first']:.0f} ms)"
        )
    results["drag_shown_ms"], results["drag_total_ms"] = shown, dres.get("total")

    if tabs is not None:
        print(
            "\n== (c) two tabs: stepping the frame in one tab moves the other tab's frame: "
            f"{'YES' if tabs['moved'] else 'no'} (other tab's label {tabs['other_label'][0]} -> "
            f"{tabs['other_label'][1]}, slider {tabs['other_slider'][0]} -> {tabs['other_slider'][1]}; "
            f"this tab at {tabs['this_tab_frame']})"
        )
        results["two_tabs_shared"] = tabs["moved"]

    wa = _window_summary(pdata, trace, ta0, ta1)
    _print_window(f"(a), {len(edits)} edits", wa, _cpu_line(snap_a0, snap_a1))
    wb = _window_summary(pdata, trace, tb0, tb1)
    _print_window("(b), the drag", wb, _cpu_line(snap_b0, snap_b1))
    idle, busy = thr["idle"], thr["render"]
    print(
        f"\n== software WebGL: canvas {busy['canvas'][0]}x{busy['canvas'][1]} px, {busy['calls']} draw calls, "
        f"{busy['triangles']} triangles per frame"
    )
    print(
        f"  animation frames with nothing to draw: {idle['rafs_per_s']:.1f}/s; re-rendering the 3D "
        f"scene every frame: {busy['rendered'] / busy['ms'] * 1000:.1f} frames/s "
        f"({busy['ms'] / max(busy['rendered'], 1):.0f} ms per frame, of which GPU-process CPU "
        f"{busy['gpu_ms'] / max(busy['rendered'], 1):.0f} ms); left alone for {idle['ms'] / 1000:.0f} s the page drew "
        f"{idle['rendered']} frames and the GPU process used {idle['gpu_ms'] / idle['ms'] * 1000:.0f} ms CPU per s; "
        "all probes together:"
    )
    print(_cpu_line(snap_c0, snap_c1))
    results["render_ms_per_frame"] = busy["ms"] / max(busy["rendered"], 1)
    if ws_frames:
        fa = [n for t, n in ws_frames if ta0 <= t < ta1]
        fb = [n for t, n in ws_frames if tb0 <= t < tb1]
        print(
            f"\n  websocket frames seen by Playwright: (a) {len(fa)} frames {sum(fa) / 1024:.0f} KiB, "
            f"(b) {len(fb)} frames {sum(fb) / 1024:.0f} KiB"
        )
    (out / "results.json").write_text(
        json.dumps(
            {
                "results": results,
                "edits": rows,
                "drag": dres,
                "window_a": wa,
                "window_b": wb,
                "tabs": tabs,
                "throughput": thr,
                "raw_edits": edits,
                "raw_drag": drag,
            },
            default=str,
        )
    )
    print(
        "\n== summary (in the page, ms)"
        + (f" -- experiments: {', '.join(args.experiment)}" if args.experiment else "")
        + (f" -- fixedDpr {args.dpr:g}" if args.dpr else "")
    )
    print(f"  {'':44s} {'median':>7} {'p90':>7} {'max':>7} {'budget':>7}")

    def line(name: str, xs: list[Any], budget: str) -> None:
        a = np.array([x for x in xs if x is not None], float)
        if a.size:
            print(f"  {name:44s} {np.median(a):7.0f} {np.percentile(a, 90):7.0f} {a.max():7.0f} {budget:>7}")
        else:
            print(f"  {name:44s} {'n/a':>7} {'':>7} {'':>7} {budget:>7}")

    line(f"(a) edit -> DexH13 hand visible (n={len(vis)})", vis, "500")
    line(f"(b) drag step -> frame shown ({len(shown)} of {len(dres['steps'])} shown)", shown, "300")
    total = dres.get("total")
    print(f"  {'(b) first press -> last frame shown':44s} {_fmt(total):>7}")
    if tabs is not None:
        print(f"  {'(c) a frame step in one tab moves another':44s} {'YES' if tabs['moved'] else 'no':>7}")
    print(f"  {'software WebGL, ms per rendered 3D frame':44s} {results['render_ms_per_frame']:7.0f}")
    print(f"  load average at the end {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    print(f"\nraw data: {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
