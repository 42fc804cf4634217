"""``reachbot export-html``: one self-contained HTML file that replays a run offline.

Why our own renderer: viser's wheel ships its client as one 800 KB HTML page, but that client
gets its scene over a websocket from a Python server, and its recorded-playback mode fetches the
recording from a URL, which a page opened from ``file://`` cannot do. So the file carries a small
renderer of its own (:data:`_JS`, about 300 lines of JavaScript on a 2D canvas with a perspective
camera) and the scene's data; nothing is fetched from anywhere.

One renderer for both dimensions, as the scene is one (:class:`~reachbot.replay.scene.Scene`:
a planar run at z = 0 with a yaw attitude): the terrain mesh as shaded triangles drawn back to
front, each only from the side it faces (so the near wall of a tube or module seen from outside
is left out and the robot is seen inside), or, in the plane, a floor grid and the walls as thin
vertical strips; the anchors, the body (a box at its attitude, the planar body a plate), the
booms from their shoulders to their tips coloured by load or by factor of safety, the grippers
(filled closed, hollow open, ringed in the boom's own colour as the figures draw it), the paths
and targets; each boom's number on it (:data:`~reachbot.replay.scene.LABEL_AT` of the way out)
and, in a planned scenario or when asked, each anchor's index in ``world.anchors``; a colour
bar (:class:`reachbot.replay.style.ColorScale`: the quantity, its unit, its range and the load
scale, the run's largest ``|tension|`` or the force limit, switched in the page). The first
camera looks at the body of frame 0 at the distance that shows its shoulders and boom tips
(:func:`_camera`). The panel shows per boom the joint efforts against their limits, the grip,
the tension, the factor of safety and the grip margin, and the least factor of safety; a run
whose log holds no factors of safety says so (and offers no colouring by them).

Size: the scene is decimated in time to :data:`DEFAULT_FPS` frames per simulated second (the
last logged row at or before each instant, every waypoint's first row kept), and every per-frame
channel is quantised to 16-bit integers between its own least and greatest value (a step of
(max - min) / 65534: 0.2 mm over a 13 m hallway, 11 ms over 691 s; one code marks NaN), then
base64-encoded; a channel of one value throughout (the z of a planar run) is stored as that value.
The mesh of a 3D run is stored once, as float32 vertices and uint32 faces in base64, simplified
to at most :data:`MAX_HTML_FACES` faces.
"""

from __future__ import annotations

import base64
import html
import json
import re
import time

import numpy as np

from reachbot.replay import style
from reachbot.replay.scene import LABEL_AT, Scene, decimated_rows

#: Frames per simulated second kept in the HTML file.
DEFAULT_FPS = 20.0
#: Finite factors of safety above this are stored as this (drawn the same: green; shown as
#: ">= 99"); an infinite one (an unloaded boom) as ``FOS_CAP + 1`` (shown as infinity).
FOS_CAP = 99.0
#: The integer code of a missing value (NaN).
NAN_CODE = -32768
#: Most terrain faces stored in the file of a 3D run (a finer mesh is simplified).
MAX_HTML_FACES = 30_000
#: Text near the start of every file we write (``reachbot.outputs.check_file`` looks for it
#: before overwriting a file).
SIGNATURE = "written by reachbot"
#: The colours of :mod:`reachbot.replay.style` the page uses.
_COLORS = ("BODY", "BODY_EDGE", "NOMINAL", "ACTUAL", "WALL", "ANCHOR", "TARGET", "GRIP_CLOSED",
           "GRIP_OPEN", "BACKGROUND", "UNLOADED", "TENSION", "COMPRESSION", "TERRAIN",
           "TERRAIN_DARK")


def _channels(scene: Scene) -> dict:
    """The per-frame channels of the page: time, stage, waypoint, pose, targets and, per boom
    ``i``, the tip, grip, tension, force, torques, factor of safety (if logged) and margin."""
    ch = {"t": scene.t, "stage": scene.stage, "waypoint": scene.waypoint,
          "ee_boom": scene.ee_boom}
    for j, a in enumerate(("x", "y", "z", "qw", "qx", "qy", "qz")):
        ch[f"body_{a}"] = scene.body[:, j]
    for j, a in enumerate("xyz"):
        ch[f"ref_{a}"] = scene.ref[:, j]
        ch[f"ee_ref_{a}"] = scene.ee_ref[:, j]
    for i in range(scene.n_booms):
        for j, a in enumerate("xyz"):
            ch[f"tip{i}_{a}"] = scene.tips[:, i, j]
        ch[f"att{i}"] = scene.attached[:, i].astype(float)
        ch[f"ten{i}"] = scene.tension[:, i]
        ch[f"f{i}"] = scene.force[:, i]
        ch[f"taz{i}"] = scene.torque[:, i]
        if scene.dimension == 3:
            ch[f"tel{i}"] = scene.torque_el[:, i]
        if scene.fos_logged:
            fos = scene.fos[:, i]
            ch[f"fos{i}"] = np.where(np.isposinf(fos), FOS_CAP + 1, np.minimum(fos, FOS_CAP))
        ch[f"grip{i}"] = scene.grip_margin[:, i]
    return ch


def quantise(values) -> dict:
    """A channel as 16-bit codes: ``{"min", "step", "data"}`` (base64 of little-endian int16);
    value = min + (code + 32767) * step, code -32768 = NaN. A channel of one value throughout
    (or NaN throughout) is ``{"fill": value}`` (``None`` for NaN)."""
    v = np.asarray(values, float)
    finite = np.isfinite(v)
    if not finite.any():
        return {"fill": None}
    lo, hi = float(v[finite].min()), float(v[finite].max())
    if lo == hi and finite.all():
        return {"fill": lo}
    step = (hi - lo) / 65534 if hi > lo else 1.0
    codes = np.full(v.shape, NAN_CODE, np.int32)
    codes[finite] = np.round((v[finite] - lo) / step).astype(np.int32) - 32767
    data = codes.clip(-32768, 32767).astype("<i2").tobytes()
    return {"min": lo, "step": step, "data": base64.b64encode(data).decode("ascii")}


def mesh_payload(vertices, faces, max_faces: int = MAX_HTML_FACES) -> dict:
    """The terrain as stored in the file: ``n_vertices``, ``n_faces`` and base64 of the
    little-endian float32 vertices and uint32 faces (simplified to ``max_faces``)."""
    from reachbot.replay.scene import simplify_mesh

    v, f = simplify_mesh(vertices, faces, max_faces)
    return {"n_vertices": int(len(v)), "n_faces": int(len(f)),
            "vertices": base64.b64encode(np.asarray(v, "<f4").tobytes()).decode("ascii"),
            "faces": base64.b64encode(np.asarray(f, "<u4").tobytes()).decode("ascii")}


#: Half the smaller side of the page's view over its focal length: the tangent of the view's
#: half-angle along its smaller side (the page's ``focal()``).
HALF_VIEW = 0.3
#: The share of :data:`HALF_VIEW` the first view fills with the robot (room for the labels,
#: the colour bar and the timeline bar).
FILL = 0.72


def _camera(scene: Scene) -> dict:
    """The page's first camera: orbiting the body at frame 0 from
    :data:`~reachbot.replay.scene.DEFAULT_VIEW` (``yaw``, ``pitch`` rad, ``pitch`` within
    ``pitch_range``), at the distance ``dist`` (m) that shows the body, the shoulders and every
    boom tip of frame 0 (:func:`~reachbot.replay.scene.fit_distance`); ``half_view`` is
    :data:`HALF_VIEW`."""
    from reachbot.replay.scene import DEFAULT_VIEW, fit_distance

    yaw, pitch = DEFAULT_VIEW[scene.dimension]
    dist = fit_distance(scene.robot_points(0), scene.body[0, :3], yaw, pitch,
                        FILL * HALF_VIEW)
    return {"yaw": yaw, "pitch": pitch, "dist": float(min(dist, 200.0)),
            "half_view": HALF_VIEW,
            "pitch_range": [0.1, 1.55] if scene.dimension == 2 else [-1.5, 1.5]}


def payload(scene: Scene, full: Scene | None = None, load_scale: str = "run") -> dict:
    """The data the page draws: static geometry, the mesh (if any), quantised channels and
    the colour scales (of the whole run ``full``, default ``scene``; the load's first scale
    ``load_scale``, ``run`` or ``limit``, :func:`reachbot.replay.style.color_scale`)."""
    full = scene if full is None else full
    lo, hi = scene.bounds()
    effort = np.where(np.isfinite(scene.effort), scene.effort, 0.0)
    scales = {basis: style.color_scale(full, "load", basis).as_dict()
              for basis in style.LOAD_SCALES}
    scales["fos"] = style.color_scale(full, "fos").as_dict()
    return {
        "dimension": scene.dimension, "name": scene.name, "kind": scene.kind,
        "status": scene.status, "message": scene.message, "body_size": list(scene.body_size),
        "n_booms": scene.n_booms, "force_limit": scene.force_limit, "label_at": LABEL_AT,
        "effort": effort.tolist(), "shoulders": scene.shoulders.tolist(),
        "fos_logged": bool(scene.fos_logged), "fos_cap": FOS_CAP,
        "walls": scene.walls.tolist(),
        "anchors": scene.anchors.tolist(),
        "anchor_normals": np.round(scene.anchor_normals(), 4).tolist(),
        "nominal": scene.nominal.tolist(),
        "waypoints": [{k: w.get(k) for k in ("number", "kind", "boom", "anchor", "target",
                                             "start")} for w in scene.waypoints],
        "bounds": [lo.tolist(), hi.tolist()], "camera": _camera(scene),
        "scales": scales, "load_scale": load_scale, "anchor_numbers": scene.kind == "plan",
        "n": scene.n_frames, "mesh": mesh_payload(scene.vertices, scene.faces),
        "colors": {k: style.hex_color(getattr(style, k)) for k in _COLORS},
        "boom_colors": list(style.boom_identity_colors(scene.n_booms)),
        "channels": {k: quantise(v) for k, v in _channels(scene).items()},
    }


def _script_json(data) -> str:
    """JSON safe inside ``<script>``: no ``</`` and no HTML-significant characters."""
    text = json.dumps(data, allow_nan=False, separators=(",", ":"))
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


#: How each slot of the page is escaped for the place it fills: text of the HTML document
#: (the title), JSON inside ``<script>`` (the data) and the package's own code (as it is).
_ESCAPES = {"text": lambda v: html.escape(str(v), quote=True), "json": _script_json,
            "code": str}
_SLOT = re.compile(r"__([A-Z]+)__")


def fill(template: str, **slots) -> str:
    """``template`` with every ``__NAME__`` slot given in ``slots`` (``NAME=(kind, value)``,
    ``kind`` a key of :data:`_ESCAPES`) replaced by its escaped value, in one pass: a value
    (a scenario name holding ``__SCRIPT__`` or ``</script>``) is never read as a slot or as
    markup. Slots not given are left as they are."""
    filled = {name: _ESCAPES[kind](value) for name, (kind, value) in slots.items()}
    return _SLOT.sub(lambda m: filled.get(m.group(1), m.group(0)), template)


def render_html(scene: Scene, fps: float = DEFAULT_FPS, load_scale: str = "run") -> str:
    """The whole HTML file of a scene (decimated to ``fps`` frames per simulated second; a plan
    keeps all its stances); the load colours first scaled by ``load_scale`` (``run``: the
    run's largest ``|tension|``, ``limit``: the force limit; the page offers both)."""
    if load_scale not in style.LOAD_SCALES:
        raise ValueError(f"load_scale must be one of {style.LOAD_SCALES} (got {load_scale!r})")
    small = scene if scene.kind == "plan" else scene.decimate(fps)
    import reachbot

    return fill(_TEMPLATE, SIGNATURE=("code", f"{SIGNATURE} {reachbot.__version__}"),
                TITLE=("text", scene.name),
                DATA=("json", payload(small, full=scene, load_scale=load_scale)),
                SCRIPT=("code", _JS))


def export_html(scene: Scene, path, fps: float = DEFAULT_FPS, field: str = "--output",
                load_scale: str = "run") -> dict:
    """Write the replay of ``scene`` to ``path`` atomically (see :mod:`reachbot.outputs`: an
    existing file is replaced only if reachbot wrote it); ``load_scale`` as
    :func:`render_html`.

    Returns
    -------
    dict
        ``path``, ``bytes``, ``frames`` and ``seconds`` (time taken).
    """
    from reachbot.outputs import write_file

    started = time.perf_counter()
    text = render_html(scene, fps, load_scale)
    full = write_file(path, text, field=field, signature=SIGNATURE)
    frames = (scene.n_frames if scene.kind == "plan"
              else len(decimated_rows(scene.t, fps, scene.waypoint)))
    return {"path": full, "bytes": len(text.encode("utf-8")), "frames": frames,
            "seconds": time.perf_counter() - started}


_TEMPLATE = """<!DOCTYPE html>
<!-- __SIGNATURE__: an offline replay; everything it needs is in this file -->
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>reachbot replay: __TITLE__</title>
<style>
html,body{margin:0;height:100%;font:13px/1.35 system-ui,sans-serif;background:#f4f4f2;color:#222}
#wrap{display:flex;height:100%}
#view{flex:1;position:relative;min-width:0}
#cv{width:100%;height:100%;display:block;cursor:grab}
#side{width:300px;overflow:auto;padding:10px 12px;border-left:1px solid #ccc;background:#fff}
#bar{position:absolute;left:0;right:0;bottom:0;padding:6px 10px;background:rgba(255,255,255,.85);
display:flex;gap:8px;align-items:center}
#slider{flex:1}
table{border-collapse:collapse;width:100%}td,th{padding:1px 4px;text-align:right}
th:first-child,td:first-child{text-align:left}
.meter{display:inline-block;width:48px;height:8px;background:#e5e5e5;position:relative}
.meter i{position:absolute;left:0;top:0;bottom:0;background:#555}
h1{font-size:15px;margin:0 0 6px}.k{color:#666}
#colorbar{position:absolute;left:10px;top:10px;width:230px;padding:6px 8px;font-size:12px;
background:rgba(255,255,255,.85);border:1px solid #ccc;pointer-events:none}
#cb-grad{height:12px;margin:3px 0 1px;border:1px solid #999}
#cb-ticks{position:relative;height:15px}#cb-ticks span{position:absolute;white-space:nowrap}
#cb-title{font-weight:bold}#cb-note{color:#555}
</style></head><body>
<div id="wrap"><div id="view"><canvas id="cv"></canvas>
<div id="colorbar"><div id="cb-title"></div><div id="cb-grad"></div><div id="cb-ticks"></div>
<div id="cb-note"></div></div>
<div id="bar"><button id="play">play</button>
<input id="slider" type="range" min="0" max="0" value="0" step="1">
<span id="clock">0.0 s</span>
<label>speed <select id="speed"><option>1</option><option>2</option><option>5</option>
<option selected>10</option><option>20</option><option>50</option><option>100</option></select>x</label>
</div></div>
<div id="side"><h1 id="title"></h1><div id="status" class="k"></div>
<p><label>jump to waypoint <select id="wp"></select></label></p>
<p><label>booms coloured by <select id="mode"><option value="load">load</option>
<option value="fos">factor of safety</option></select></label>
<label><input id="follow" type="checkbox" checked> follow</label></p>
<p><label>load scale <select id="scale"><option value="run">this run's largest load</option>
<option value="limit">force limit</option></select></label>
<label><input id="anchor-numbers" type="checkbox"> anchor numbers</label></p>
<div id="panel"></div>
<p class="k">drag: orbit; shift-drag: pan; wheel: zoom. Tension blue, compression red.
Numbers: booms (from 0, in the order of [[robot.booms]], in their colours) and, with anchor
numbers, anchors (the indices start.grasp takes). Grippers: filled closed, hollow open, ringed in the boom's colour. Dashed: nominal path; solid:
actual path.</p>
</div></div>
<script id="scene-data" type="application/json">__DATA__</script>
<script>__SCRIPT__</script>
</body></html>
"""

#: The playback controls (frame search, slider, play, waypoint jump, animation tick, resize
#: and the start of a drag) of both pages, written once.
_PLAYBACK = r"""function frameAt(t){ let a = 0, b = N - 1; if (t <= T[0]) return 0; while (a < b) { const m = (a + b + 1) >> 1; if (T[m] <= t + 1e-9) a = m; else b = m - 1; } return a; }
function setFrame(k){ frame = Math.max(0, Math.min(N - 1, k)); simTime = T[frame]; slider.value = String(frame); draw(); }
function setTime(t){ setFrame(frameAt(t)); }
function setPlaying(p){ playing = p && N > 1; playBtn.textContent = playing ? "pause" : "play"; if (playing) last = null; }
slider.addEventListener("input", () => { setPlaying(false); setFrame(parseInt(slider.value, 10)); });
playBtn.addEventListener("click", () => { if (!playing && frame >= N - 1) setFrame(0); setPlaying(!playing); });
wpSel.addEventListener("change", () => { const w = S.waypoints.find(q => q.number === parseInt(wpSel.value, 10));
  if (w) { const i = Array.prototype.findIndex.call(D.waypoint, v => Math.round(v) === w.number); if (i >= 0) setFrame(i); } });
modeSel.addEventListener("change", draw); follow.addEventListener("change", draw);
scaleSel.addEventListener("change", draw); anchorBox.addEventListener("change", draw);
let last = null;
function tick(now){
  if (playing) {
    if (last !== null) {
      simTime += (now - last) / 1000 * parseFloat(speedSel.value) * (S.kind === "plan" ? 0.1 : 1);
      const k = frameAt(simTime);
      if (k >= N - 1) { setFrame(N - 1); setPlaying(false); } else if (k !== frame) { frame = k; slider.value = String(k); draw(); }
    }
    last = now;
  }
  requestAnimationFrame(tick);
}
function resize(){
  const r = cv.getBoundingClientRect(); W = Math.max(1, r.width); H = Math.max(1, r.height);
  cv.width = Math.round(W * devicePixelRatio); cv.height = Math.round(H * devicePixelRatio); draw();
}
let drag = null;
cv.addEventListener("mousedown", e => { drag = {x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 2}; });
window.addEventListener("mouseup", () => { drag = null; });
"""

# The renderer of every run, planar or 3D: the page of _TEMPLATE, a perspective camera orbiting
# the body.
_JS = r"""
"use strict";
(function(){
const S = JSON.parse(document.getElementById("scene-data").textContent);
const C = S.colors, N = S.n, NB = S.n_booms, PLANE = S.dimension === 2;
function decode(c){
  if ("fill" in c) return new Float64Array(N).fill(c.fill === null ? NaN : c.fill);
  const bin = atob(c.data), buf = new ArrayBuffer(bin.length), u8 = new Uint8Array(buf);
  for (let i = 0; i < bin.length; i++) u8[i] = bin.charCodeAt(i);
  const q = new Int16Array(buf), out = new Float64Array(q.length);
  for (let i = 0; i < q.length; i++) out[i] = q[i] === -32768 ? NaN : c.min + (q[i] + 32767) * c.step;
  return out;
}
function bytes(s){
  const bin = atob(s), u8 = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) u8[i] = bin.charCodeAt(i);
  return u8.buffer;
}
const D = {};
for (const k in S.channels) D[k] = decode(S.channels[k]);
const T = D.t;
// the terrain (none in the plane): vertices, faces, unit face normals (into the free space), centroids
const MV = new Float32Array(bytes(S.mesh.vertices)), MF = new Uint32Array(bytes(S.mesh.faces));
const NV = MV.length / 3, NF = MF.length / 3;
const FN = new Float64Array(3 * NF), FC = new Float64Array(3 * NF);
for (let f = 0; f < NF; f++) {
  const a = 3 * MF[3 * f], b = 3 * MF[3 * f + 1], c = 3 * MF[3 * f + 2];
  const ux = MV[b] - MV[a], uy = MV[b + 1] - MV[a + 1], uz = MV[b + 2] - MV[a + 2];
  const vx = MV[c] - MV[a], vy = MV[c + 1] - MV[a + 1], vz = MV[c + 2] - MV[a + 2];
  const nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
  const l = Math.hypot(nx, ny, nz) || 1;
  FN[3 * f] = nx / l; FN[3 * f + 1] = ny / l; FN[3 * f + 2] = nz / l;
  for (let j = 0; j < 3; j++) FC[3 * f + j] = (MV[a + j] + MV[b + j] + MV[c + j]) / 3;
}
const cv = document.getElementById("cv"), ctx = cv.getContext("2d");
const slider = document.getElementById("slider"), clock = document.getElementById("clock");
const playBtn = document.getElementById("play"), speedSel = document.getElementById("speed");
const wpSel = document.getElementById("wp"), modeSel = document.getElementById("mode");
const follow = document.getElementById("follow"), panel = document.getElementById("panel");
const scaleSel = document.getElementById("scale"), anchorBox = document.getElementById("anchor-numbers");
scaleSel.value = S.load_scale; anchorBox.checked = S.anchor_numbers;
if (!S.fos_logged) {  // an older run, or a plan: no factors of safety to colour by
  while (modeSel.options.length > 1) modeSel.remove(1);
  modeSel.title = "this log holds no factors of safety";
}
document.getElementById("title").textContent = S.name + (S.kind === "plan" ? " (planned)" : "") + (PLANE ? "" : " (3D)");
document.getElementById("status").textContent = S.status + (S.message ? ": " + S.message : "");
slider.max = String(N - 1);
function heading(q){ return 2 * Math.atan2(q[3], q[0]); }
for (const w of S.waypoints) {
  const o = document.createElement("option");
  o.value = String(w.number);
  const to = PLANE ? [w.target[0], w.target[1], heading(w.target.slice(3, 7))] : w.target.slice(0, 3);
  o.textContent = w.number + ": " + (w.kind === "body" ? "body to (" + to.map(v => v.toFixed(2)).join(", ") + ")"
                                                     : "boom " + w.boom + " to anchor " + w.anchor);
  wpSel.appendChild(o);
}
const lo = S.bounds[0], hi = S.bounds[1], PR = S.camera.pitch_range;
const cam = {yaw: S.camera.yaw, pitch: S.camera.pitch, dist: S.camera.dist,
             cx: D.body_x[0], cy: D.body_y[0], cz: D.body_z[0]};
let frame = 0, playing = false, simTime = T[0], W = 1, H = 1, drawnFaces = 0;
function hexRgb(h){ return [parseInt(h.slice(1,3),16), parseInt(h.slice(3,5),16), parseInt(h.slice(5,7),16)]; }
function mix(a, b, s){ return [0,1,2].map(i => Math.round(a[i] + (b[i] - a[i]) * s)); }
function rgb(c){ return "rgb(" + c[0] + "," + c[1] + "," + c[2] + ")"; }
function scale(){ return modeSel.value === "fos" && S.fos_logged ? S.scales.fos : S.scales[scaleSel.value]; }
function loadColor(t, full){
  if (!isFinite(t)) return hexRgb(C.UNLOADED);
  if (full === undefined) full = S.scales[scaleSel.value].scale;
  const s = Math.sqrt(Math.min(Math.abs(t) / Math.max(full, 1e-12), 1));
  return mix(hexRgb(C.UNLOADED), hexRgb(t >= 0 ? C.TENSION : C.COMPRESSION), s);
}
function fosColor(f){
  if (isNaN(f)) return hexRgb(C.UNLOADED);
  const g = [0x1a,0x98,0x50], y = [0xf0,0xc0,0x20], r = [0xd7,0x26,0x1e];
  if (f >= 4) return g; if (f >= 2) return mix(y, g, (f - 2) / 2); if (f > 1) return mix(r, y, f - 1); return r;
}
function boomColor(i, k){
  return modeSel.value === "fos" && S.fos_logged ? fosColor(D["fos" + i][k]) : loadColor(D["ten" + i][k]);
}
// terrain shades: dark to light by the cosine to the eye, half way to the background (faint)
const SHADES = [];
for (let j = 0; j <= 32; j++) SHADES.push(rgb(mix(mix(hexRgb(C.TERRAIN_DARK), hexRgb(C.TERRAIN), j / 32), hexRgb(C.BACKGROUND), 0.45)));
const BODY_SHADES = [];
for (let j = 0; j <= 16; j++) BODY_SHADES.push(rgb(mix(mix(hexRgb(C.BODY_EDGE), hexRgb(C.BODY), 0.55), hexRgb(C.BODY), j / 16)));
// camera: orbit about (cx, cy, cz), z up
function basis(){
  const cp = Math.cos(cam.pitch), sp = Math.sin(cam.pitch), cy = Math.cos(cam.yaw), sy = Math.sin(cam.yaw);
  const eye = [cam.cx + cam.dist * cp * cy, cam.cy + cam.dist * cp * sy, cam.cz + cam.dist * sp];
  const f = [cam.cx - eye[0], cam.cy - eye[1], cam.cz - eye[2]], fl = Math.hypot(f[0], f[1], f[2]);
  f[0] /= fl; f[1] /= fl; f[2] /= fl;
  let r = [f[1], -f[0], 0]; const rl = Math.hypot(r[0], r[1]) || 1; r = [r[0] / rl, r[1] / rl, 0];
  const u = [r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2], r[0] * f[1] - r[1] * f[0]];
  return {eye, f, r, u};
}
let B = basis();
function focal(){ return 0.5 * Math.min(W, H) / S.camera.half_view; }
function project(x, y, z){
  const d = [x - B.eye[0], y - B.eye[1], z - B.eye[2]];
  const zc = d[0] * B.f[0] + d[1] * B.f[1] + d[2] * B.f[2];
  if (zc < 0.05) return null;
  const foc = focal();
  return [W / 2 + foc * (d[0] * B.r[0] + d[1] * B.r[1] + d[2] * B.r[2]) / zc,
          H / 2 - foc * (d[0] * B.u[0] + d[1] * B.u[1] + d[2] * B.u[2]) / zc, zc];
}
function poly(pts, fill, stroke, lw){
  const p = pts.map(q => project(q[0], q[1], q[2]));
  if (p.some(q => q === null)) return;
  ctx.beginPath(); ctx.moveTo(p[0][0], p[0][1]);
  for (let i = 1; i < p.length; i++) ctx.lineTo(p[i][0], p[i][1]);
  ctx.closePath();
  if (fill) { ctx.fillStyle = fill; ctx.fill(); }
  if (stroke) { ctx.strokeStyle = stroke; ctx.lineWidth = lw || 1; ctx.stroke(); }
}
function path(pts, stroke, lw, dash){
  ctx.beginPath(); let on = false;
  for (const q of pts) {
    const p = isFinite(q[0]) && isFinite(q[1]) && isFinite(q[2]) ? project(q[0], q[1], q[2]) : null;
    if (!p) { on = false; continue; }
    if (on) ctx.lineTo(p[0], p[1]); else { ctx.moveTo(p[0], p[1]); on = true; }
  }
  ctx.strokeStyle = stroke; ctx.lineWidth = lw; ctx.setLineDash(dash || []); ctx.stroke(); ctx.setLineDash([]);
}
function dot(x, y, z, r, fill, stroke, lw){
  const p = project(x, y, z); if (!p) return;
  const rad = Math.max(2, r * focal() / p[2]);
  ctx.beginPath(); ctx.arc(p[0], p[1], rad, 0, 2 * Math.PI);
  if (fill) { ctx.fillStyle = fill; ctx.fill(); }
  if (stroke) { ctx.strokeStyle = stroke; ctx.lineWidth = lw || 1.5; ctx.stroke(); }
}
const PV = new Float64Array(3 * NV), ORDER = new Uint32Array(NF), DEPTH = new Float64Array(NF);
function drawTerrain(){
  const e = B.eye, f = B.f, r = B.r, u = B.u, foc = focal();
  for (let v = 0; v < NV; v++) {
    const dx = MV[3 * v] - e[0], dy = MV[3 * v + 1] - e[1], dz = MV[3 * v + 2] - e[2];
    const zc = dx * f[0] + dy * f[1] + dz * f[2];
    if (zc < 0.05) { PV[3 * v] = NaN; continue; }
    PV[3 * v] = W / 2 + foc * (dx * r[0] + dy * r[1] + dz * r[2]) / zc;
    PV[3 * v + 1] = H / 2 - foc * (dx * u[0] + dy * u[1] + dz * u[2]) / zc;
    PV[3 * v + 2] = zc;
  }
  let m = 0;
  for (let k = 0; k < NF; k++) {  // each face only from the side it faces
    const ex = e[0] - FC[3 * k], ey = e[1] - FC[3 * k + 1], ez = e[2] - FC[3 * k + 2];
    if (ex * FN[3 * k] + ey * FN[3 * k + 1] + ez * FN[3 * k + 2] <= 0) continue;
    if (isNaN(PV[3 * MF[3 * k]]) || isNaN(PV[3 * MF[3 * k + 1]]) || isNaN(PV[3 * MF[3 * k + 2]])) continue;
    ORDER[m] = k; DEPTH[k] = -(ex * f[0] + ey * f[1] + ez * f[2]); m++;
  }
  const list = Array.from(ORDER.subarray(0, m)).sort((a, b) => DEPTH[b] - DEPTH[a]);
  ctx.lineWidth = 0.7; ctx.lineJoin = "round";
  for (const k of list) {
    const ex = e[0] - FC[3 * k], ey = e[1] - FC[3 * k + 1], ez = e[2] - FC[3 * k + 2];
    const cos = (ex * FN[3 * k] + ey * FN[3 * k + 1] + ez * FN[3 * k + 2]) / (Math.hypot(ex, ey, ez) || 1);
    const col = SHADES[Math.max(0, Math.min(32, Math.round(32 * cos)))];
    const a = 3 * MF[3 * k], b = 3 * MF[3 * k + 1], c = 3 * MF[3 * k + 2];
    ctx.beginPath(); ctx.moveTo(PV[a], PV[a + 1]); ctx.lineTo(PV[b], PV[b + 1]); ctx.lineTo(PV[c], PV[c + 1]); ctx.closePath();
    ctx.fillStyle = col; ctx.strokeStyle = col; ctx.fill(); ctx.stroke();
  }
  drawnFaces = list.length;
}
function drawFloor(){  // the plane: a 1 m grid and the walls as thin vertical strips on z = 0
  ctx.globalAlpha = 0.35;
  for (let gx = Math.floor(lo[0]); gx <= hi[0]; gx++) path([[gx, lo[1], 0], [gx, hi[1], 0]], "#c8c8c8", 1);
  for (let gy = Math.floor(lo[1]); gy <= hi[1]; gy++) path([[lo[0], gy, 0], [hi[0], gy, 0]], "#c8c8c8", 1);
  ctx.globalAlpha = 1;
  for (const w of S.walls) {
    ctx.globalAlpha = 0.45;
    poly([[w[0][0], w[0][1], 0], [w[1][0], w[1][1], 0], [w[1][0], w[1][1], 0.25], [w[0][0], w[0][1], 0.25]], C.WALL);
    ctx.globalAlpha = 1;
    path([[w[0][0], w[0][1], 0], [w[1][0], w[1][1], 0]], C.WALL, 3);
  }
}
function rotation(k){
  let w = D.body_qw[k], x = D.body_qx[k], y = D.body_qy[k], z = D.body_qz[k];
  const l = Math.hypot(w, x, y, z) || 1; w /= l; x /= l; y /= l; z /= l;
  return [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
          [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
          [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]];
}
function toWorld(k, R, q){
  return [D.body_x[k] + R[0][0] * q[0] + R[0][1] * q[1] + R[0][2] * q[2],
          D.body_y[k] + R[1][0] * q[0] + R[1][1] * q[1] + R[1][2] * q[2],
          D.body_z[k] + R[2][0] * q[0] + R[2][1] * q[1] + R[2][2] * q[2]];
}
const CORNERS = [];
for (const sx of [-1, 1]) for (const sy of [-1, 1]) for (const sz of [-1, 1]) CORNERS.push([sx, sy, sz]);
const BOX = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]];
function drawBody(k, R){
  const h = [S.body_size[0] / 2, S.body_size[1] / 2, (S.body_size[2] || 0) / 2];
  const c = CORNERS.map(q => toWorld(k, R, [q[0] * h[0], q[1] * h[1], q[2] * h[2]]));
  if (PLANE) { poly(BOX[5].map(i => c[i]), C.BODY, C.BODY_EDGE, 1.5); return; }  // a plate
  const mid = [D.body_x[k], D.body_y[k], D.body_z[k]];
  for (const face of BOX) {
    const fc = [0, 1, 2].map(j => (c[face[0]][j] + c[face[2]][j]) / 2);
    const n = [0, 1, 2].map(j => fc[j] - mid[j]);  // outward (a box face's centre minus the box centre)
    const toEye = [0, 1, 2].map(j => B.eye[j] - fc[j]);
    const dn = n[0] * toEye[0] + n[1] * toEye[1] + n[2] * toEye[2];
    if (dn <= 0) continue;
    const p = face.map(i => project(c[i][0], c[i][1], c[i][2]));
    if (p.some(q => q === null)) continue;
    const cos = dn / ((Math.hypot(n[0], n[1], n[2]) * Math.hypot(toEye[0], toEye[1], toEye[2])) || 1);
    ctx.beginPath(); ctx.moveTo(p[0][0], p[0][1]);
    for (let i = 1; i < 4; i++) ctx.lineTo(p[i][0], p[i][1]);
    ctx.closePath(); ctx.fillStyle = BODY_SHADES[Math.max(0, Math.min(16, Math.round(16 * cos)))]; ctx.fill();
    ctx.strokeStyle = C.BODY_EDGE; ctx.lineWidth = 1.2; ctx.stroke();
  }
}
// the colour bar: what the boom colours measure, in which unit, over which range
let shownBar = null;
function colorBar(){
  const sc = scale();
  if (sc === shownBar) return; shownBar = sc;
  const lo = sc.range[0], hi = sc.range[1];
  document.getElementById("cb-title").textContent = "boom colour: " + sc.title;
  document.getElementById("cb-grad").style.background = "linear-gradient(to right, " + sc.stops.map(s => s[1] + " " + (100 * (s[0] - lo) / (hi - lo)).toFixed(2) + "%").join(", ") + ")";
  const ticks = document.getElementById("cb-ticks"); ticks.textContent = "";
  for (const [v, text] of sc.ticks) {
    const e = document.createElement("span"), f = (v - lo) / (hi - lo);
    e.textContent = text; e.dataset.value = String(v);
    e.style.left = (100 * f).toFixed(2) + "%"; e.style.transform = "translateX(" + (-100 * f).toFixed(0) + "%)";
    ticks.appendChild(e);
  }
  document.getElementById("cb-note").textContent = sc.note;
}
let boomLabels = [], anchorLabels = [];
function label(text, x, y, color, size){
  ctx.font = "bold " + size + "px system-ui, sans-serif"; ctx.textAlign = "center"; ctx.textBaseline = "middle";
  ctx.lineWidth = 3.5; ctx.strokeStyle = "rgba(255,255,255,0.9)"; ctx.strokeText(text, x, y);
  ctx.fillStyle = color; ctx.fillText(text, x, y);
}
const trailIdx = []; { const step = Math.max(1, Math.floor(N / 3000)); for (let i = 0; i < N; i += step) trailIdx.push(i); }
function draw(){
  const k = frame;
  if (follow.checked) { cam.cx = D.body_x[k]; cam.cy = D.body_y[k]; cam.cz = D.body_z[k]; }
  B = basis();
  ctx.setTransform(devicePixelRatio, 0, 0, devicePixelRatio, 0, 0);
  ctx.fillStyle = C.BACKGROUND; ctx.fillRect(0, 0, W, H);
  if (PLANE) drawFloor();
  drawTerrain();
  const facing = [];
  S.anchors.forEach((a, j) => {  // the anchors on the faces drawn
    const n = S.anchor_normals[j];
    if ((B.eye[0] - a[0]) * n[0] + (B.eye[1] - a[1]) * n[1] + (B.eye[2] - a[2]) * n[2] > 0) { dot(a[0], a[1], a[2], PLANE ? 0.04 : 0.03, C.ANCHOR); facing.push(j); }
  });
  path(S.nominal, C.NOMINAL, 2, [8, 5]);
  const trail = [];
  for (const i of trailIdx) { if (i > k) break; trail.push([D.body_x[i], D.body_y[i], D.body_z[i]]); }
  trail.push([D.body_x[k], D.body_y[k], D.body_z[k]]);
  path(trail, C.ACTUAL, 1.5);
  if (isFinite(D.ref_x[k])) {
    const p = project(D.ref_x[k], D.ref_y[k], D.ref_z[k]);
    if (p) { ctx.strokeStyle = C.TARGET; ctx.lineWidth = 2; ctx.beginPath();
      ctx.moveTo(p[0] - 7, p[1] - 7); ctx.lineTo(p[0] + 7, p[1] + 7); ctx.moveTo(p[0] + 7, p[1] - 7); ctx.lineTo(p[0] - 7, p[1] + 7); ctx.stroke(); }
  }
  if (isFinite(D.ee_ref_x[k])) dot(D.ee_ref_x[k], D.ee_ref_y[k], D.ee_ref_z[k], 0.07, null, C.TARGET);
  const R = rotation(k);
  drawBody(k, R);
  for (let i = 0; i < NB; i++) {
    const s = toWorld(k, R, S.shoulders[i]);
    path([s, [D["tip" + i + "_x"][k], D["tip" + i + "_y"][k], D["tip" + i + "_z"][k]]], rgb(boomColor(i, k)), 3.5);
  }
  for (let i = 0; i < NB; i++) {  // filled closed, hollow open; ringed in the boom's own colour
    const closed = D["att" + i][k] > 0.5;
    dot(D["tip" + i + "_x"][k], D["tip" + i + "_y"][k], D["tip" + i + "_z"][k], 0.06, closed ? C.GRIP_CLOSED : C.GRIP_OPEN, S.boom_colors[i], 3);
  }
  anchorLabels = [];  // each anchor's index in world.anchors (what start.grasp names), beside it
  if (anchorBox.checked) for (const j of facing) {
    const a = S.anchors[j], p = project(a[0], a[1], a[2]);
    if (!p) continue;
    label(String(j), p[0] + 9, p[1] - 9, C.ANCHOR, 12); anchorLabels.push({text: String(j), index: j, x: p[0], y: p[1]});
  }
  boomLabels = [];  // each boom's number on the boom, LABEL_AT of the way out
  for (let i = 0; i < NB; i++) {
    const s = toWorld(k, R, S.shoulders[i]), t = [D["tip" + i + "_x"][k], D["tip" + i + "_y"][k], D["tip" + i + "_z"][k]];
    const q = [0, 1, 2].map(j => s[j] + S.label_at * (t[j] - s[j])), p = q.every(isFinite) ? project(q[0], q[1], q[2]) : null;
    if (!p) continue;
    label(String(i), p[0], p[1], S.boom_colors[i], 14); boomLabels.push({text: String(i), boom: i, x: p[0], y: p[1]});
  }
  colorBar();
  panelUpdate(k);
}
function fmt(v, d){ return isFinite(v) ? v.toFixed(d) : "-"; }
function meter(v, lim){
  const s = isFinite(v) && lim > 0 ? Math.min(Math.abs(v) / lim, 1) : 0;
  return '<span class="meter" style="width:24px"><i style="width:' + (100 * s).toFixed(0) + '%;background:' + (s >= 0.999 ? "#d7261e" : "#555") + '"></i></span>';
}
// the effort columns: label, channel prefix, column of S.effort
const EFFORTS = PLANE ? [["force N", "f", 2], ["torque N m", "taz", 0]]
                      : [["az. N m", "taz", 0], ["el. N m", "tel", 1], ["force N", "f", 2]];
// the capped codes (FOS_CAP; FOS_CAP + 1 for infinity) decode to within a quantisation step
function fosText(f){ return f > S.fos_cap + 0.5 ? "&infin;" : f >= S.fos_cap - 0.01 ? "&ge; " + S.fos_cap : fmt(f, 2); }
function leastFos(k){
  let least = Infinity, which = -1;
  for (let i = 0; i < NB; i++) { const f = D["fos" + i][k]; if (f < least) { least = f; which = i; } }
  return [least, which];
}
function boomCell(i){ return '<td style="color:' + S.boom_colors[i] + ';font-weight:bold">' + i + "</td>"; }
function panelUpdate(k){
  clock.textContent = (S.kind === "plan" ? "stance " + T[k].toFixed(0) : T[k].toFixed(1) + " s");
  const w = Math.round(D.waypoint[k]), wp = S.waypoints.find(q => q.number === w);
  if (wp && document.activeElement !== wpSel) wpSel.value = String(w);
  let h = "<table><tr><th>time</th><td colspan=4>" + (S.kind === "plan" ? "stance " + T[k].toFixed(0) : T[k].toFixed(2) + " s") + "</td></tr>";
  h += "<tr><th>waypoint</th><td colspan=4>" + (w ? w + " of " + S.waypoints.length : "start") + (wp ? (wp.kind === "body" ? " (body)" : " (boom " + wp.boom + " to " + wp.anchor + ")") : "") + "</td></tr>";
  h += "<tr><th>stage</th><td colspan=4>" + (Math.round(D.stage[k]) === 1 ? "end-effector" : "body") + "</td></tr>";
  h += "<tr><th>body</th><td colspan=4>(" + (PLANE ? [D.body_x[k], D.body_y[k]] : [D.body_x[k], D.body_y[k], D.body_z[k]]).map(v => fmt(v, 2)).join(", ") + ") m"
     + (PLANE ? ", " + fmt(heading([D.body_qw[k], 0, 0, D.body_qz[k]]), 3) + " rad" : "") + "</td></tr>";
  let least = "not logged";
  if (S.kind === "plan") least = "not simulated";
  else if (S.fos_logged) { const [f, i] = leastFos(k); least = f > S.fos_cap + 0.5 ? "unloaded" : fosText(f) + (f < S.fos_cap - 0.01 ? " (boom " + i + ")" : ""); }
  h += '<tr><th>least factor of safety</th><td colspan=4 id="least-fos">' + least + "</td></tr></table>";
  h += "<table><tr><th>boom</th>" + EFFORTS.map(e => "<th colspan=2>" + e[0] + "</th>").join("") + "</tr>";
  for (let i = 0; i < NB; i++)
    h += "<tr>" + boomCell(i) + EFFORTS.map(e => "<td>" + fmt(D[e[1] + i][k], 2) + "</td><td>" + meter(D[e[1] + i][k], S.effort[i][e[2]]) + "</td>").join("") + "</tr>";
  const limits = S.effort.map(L => EFFORTS.map(e => L[e[2]]).join(" / ")).filter((v, i, a) => a.indexOf(v) === i);
  h += "</table><p class=k>meters: each joint's effort against its limit (" + limits.join("; ") + ")</p>";
  h += '<table id="booms"><tr><th>boom</th><th>grip</th><th>tension N</th><th>FoS</th><th>margin N</th></tr>';
  for (let i = 0; i < NB; i++) {
    const f = S.fos_logged ? D["fos" + i][k] : NaN;
    const fos = !S.fos_logged ? "n/a" : fosText(f);
    h += "<tr>" + boomCell(i) + "<td>" + (D["att" + i][k] > 0.5 ? "closed" : "open") + "</td><td>" + fmt(D["ten" + i][k], 2) + '</td><td class="fos">' + fos + "</td><td>" + fmt(D["grip" + i][k], 1) + "</td></tr>";
  }
  h += "</table>";
  if (!S.fos_logged && S.kind !== "plan") h += "<p class=k>this run's log holds no factors of safety (written by an older version)</p>";
  panel.innerHTML = h;
}
__PLAYBACK__
window.addEventListener("mousemove", e => {
  if (!drag) return; const dx = e.clientX - drag.x, dy = e.clientY - drag.y; drag.x = e.clientX; drag.y = e.clientY;
  if (drag.pan) { follow.checked = false; const s = cam.dist / 500;
    cam.cx -= (dx * B.r[0] - dy * B.u[0]) * s; cam.cy -= (dx * B.r[1] - dy * B.u[1]) * s; cam.cz -= (dx * B.r[2] - dy * B.u[2]) * s; }
  else { cam.yaw -= dx * 0.005; cam.pitch = Math.max(PR[0], Math.min(PR[1], cam.pitch + dy * 0.005)); }
  draw();
});
cv.addEventListener("contextmenu", e => e.preventDefault());
cv.addEventListener("wheel", e => { e.preventDefault(); cam.dist = Math.max(0.3, Math.min(200, cam.dist * Math.exp(e.deltaY * 0.001))); draw(); }, {passive: false});
window.addEventListener("resize", resize);
function fromHash(){ const m = /(?:^#|&)t=([0-9.eE+-]+)/.exec(location.hash); if (m) { setPlaying(false); setTime(parseFloat(m[1])); return true; } return false; }
window.addEventListener("hashchange", fromHash);
resize();
if (!fromHash()) setFrame(0);
requestAnimationFrame(tick);
window.replay = {
  get frame(){ return frame; }, get time(){ return T[frame]; }, get playing(){ return playing; }, n: N,
  setTime, setFrame, play(){ setPlaying(true); }, pause(){ setPlaying(false); },
  project(x, y, z){ B = basis(); const p = project(x, y, z || 0); return p ? [p[0], p[1]] : null; },
  body(){ return [D.body_x[frame], D.body_y[frame], D.body_z[frame], D.body_qw[frame], D.body_qx[frame], D.body_qy[frame], D.body_qz[frame]]; },
  tips(){ const out = []; for (let i = 0; i < NB; i++) out.push([D["tip" + i + "_x"][frame], D["tip" + i + "_y"][frame], D["tip" + i + "_z"][frame]]); return out; },
  shoulders(){ const R = rotation(frame); return S.shoulders.map(s => toWorld(frame, R, s)); },
  boomColor(i){ return boomColor(i, frame); },
  fos(i){ return S.fos_logged ? D["fos" + i][frame] : null; },
  get drawnFaces(){ return drawnFaces; }, faces: NF, dimension: S.dimension, booms: NB,
  get boomLabels(){ return boomLabels; }, get anchorLabels(){ return anchorLabels; },
  get size(){ return [W, H]; }, get scale(){ return scale(); },
  loadColor, fosColor, ready: true
};
})();
"""

# the shared playback controls in place
_JS = fill(_JS, PLAYBACK=("code", _PLAYBACK.rstrip("\n")))

__all__ = ["DEFAULT_FPS", "MAX_HTML_FACES", "SIGNATURE", "export_html", "mesh_payload", "payload",
           "quantise", "render_html"]
