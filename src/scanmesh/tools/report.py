"""`triangulate --report DIR`: one self-contained HTML page of a run.

The page holds the summary in the paper's terms, the parameters, the
pictures (PNG, inlined) and an interactive 3D view of the mesh (WebGL, the
mesh inlined as base64 arrays, drag to rotate, wheel to zoom): it opens
offline, from a file, with nothing fetched.
"""

from __future__ import annotations

import base64
import html
import json
import os

import numpy as np

from ..io.conventions import unit_label

VIEWER_JS = r"""
(function () {
  function b64(s, T) { const b = atob(s); const u = new Uint8Array(b.length);
    for (let i = 0; i < b.length; i++) u[i] = b.charCodeAt(i); return new T(u.buffer); }
  const canvas = document.getElementById('view');
  const gl = canvas.getContext('webgl', {preserveDrawingBuffer: true});
  if (!gl) { document.getElementById('viewnote').textContent = 'WebGL is not available in this browser.';
    document.title = 'scanmesh report: no webgl'; return; }
  gl.getExtension('OES_element_index_uint');
  const pos = b64(MESH.positions, Float32Array), idx = b64(MESH.indices, Uint32Array);
  // flat shading: one vertex per facet corner, with the facet's normal
  const n = idx.length, P = new Float32Array(n * 3), N = new Float32Array(n * 3), H = new Float32Array(n);
  let zmin = Infinity, zmax = -Infinity;
  for (let i = 2; i < pos.length; i += 3) { zmin = Math.min(zmin, pos[i]); zmax = Math.max(zmax, pos[i]); }
  for (let f = 0; f < n; f += 3) {
    const a = idx[f] * 3, b = idx[f + 1] * 3, c = idx[f + 2] * 3;
    const ux = pos[b] - pos[a], uy = pos[b + 1] - pos[a + 1], uz = pos[b + 2] - pos[a + 2];
    const vx = pos[c] - pos[a], vy = pos[c + 1] - pos[a + 1], vz = pos[c + 2] - pos[a + 2];
    let nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
    const l = Math.hypot(nx, ny, nz) || 1; nx /= l; ny /= l; nz /= l;
    for (let k = 0; k < 3; k++) { const s = idx[f + k] * 3, d = (f + k) * 3;
      P[d] = pos[s]; P[d + 1] = pos[s + 1]; P[d + 2] = pos[s + 2];
      N[d] = nx; N[d + 1] = ny; N[d + 2] = nz; H[f + k] = (pos[s + 2] - zmin) / ((zmax - zmin) || 1); }
  }
  const vs = 'attribute vec3 p; attribute vec3 nrm; attribute float h; uniform mat4 m; uniform mat3 r;' +
    'varying float shade; varying float hh; void main() { gl_Position = m * vec4(p, 1.0);' +
    'vec3 nn = normalize(r * nrm); shade = 0.25 + 0.75 * abs(dot(nn, normalize(vec3(-0.5, 0.6, 0.62)))); hh = h; }';
  const fs = 'precision mediump float; varying float shade; varying float hh; void main() {' +
    'vec3 c = mix(vec3(0.35, 0.55, 0.75), vec3(0.95, 0.85, 0.6), hh); gl_FragColor = vec4(c * shade, 1.0); }';
  function sh(type, src) { const s = gl.createShader(type); gl.shaderSource(s, src); gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s)); return s; }
  const prog = gl.createProgram(); gl.attachShader(prog, sh(gl.VERTEX_SHADER, vs));
  gl.attachShader(prog, sh(gl.FRAGMENT_SHADER, fs)); gl.linkProgram(prog); gl.useProgram(prog);
  function attr(name, data, size) { const buf = gl.createBuffer(); gl.bindBuffer(gl.ARRAY_BUFFER, buf);
    gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW); const loc = gl.getAttribLocation(prog, name);
    gl.enableVertexAttribArray(loc); gl.vertexAttribPointer(loc, size, gl.FLOAT, false, 0, 0); }
  attr('p', P, 3); attr('nrm', N, 3); attr('h', H, 1);
  const cx = MESH.centre[0], cy = MESH.centre[1], cz = MESH.centre[2], rad = MESH.radius;
  let az = -0.6, el = 0.7, zoom = 1.0;
  function draw() {
    const w = canvas.width, h = canvas.height, s = zoom / rad, asp = w / h;
    const ca = Math.cos(az), sa = Math.sin(az), ce = Math.cos(el), se = Math.sin(el);
    // rotation: about Z by az, then tilt by el; orthographic, depth in [-1, 1]
    const r = [ca, -sa * se, sa * ce, sa, ca * se, -ca * ce, 0, ce, se];
    const m = new Float32Array([r[0] * s / asp, r[1] * s, -r[2] * s * 0.5, 0, r[3] * s / asp, r[4] * s, -r[5] * s * 0.5, 0,
      r[6] * s / asp, r[7] * s, -r[8] * s * 0.5, 0, 0, 0, 0, 1]);
    m[12] = -(m[0] * cx + m[4] * cy + m[8] * cz); m[13] = -(m[1] * cx + m[5] * cy + m[9] * cz);
    m[14] = -(m[2] * cx + m[6] * cy + m[10] * cz);
    gl.uniformMatrix4fv(gl.getUniformLocation(prog, 'm'), false, m);
    gl.uniformMatrix3fv(gl.getUniformLocation(prog, 'r'), false, new Float32Array([r[0], r[1], -r[2], r[3], r[4], -r[5], r[6], r[7], -r[8]]));
    gl.viewport(0, 0, w, h); gl.clearColor(1, 1, 1, 1); gl.enable(gl.DEPTH_TEST);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT); gl.drawArrays(gl.TRIANGLES, 0, n);
  }
  let drag = null;
  canvas.addEventListener('mousedown', e => { drag = [e.clientX, e.clientY]; });
  window.addEventListener('mouseup', () => { drag = null; });
  window.addEventListener('mousemove', e => { if (!drag) return; az += (e.clientX - drag[0]) * 0.01;
    el = Math.max(0.05, Math.min(1.57, el + (e.clientY - drag[1]) * 0.01)); drag = [e.clientX, e.clientY]; draw(); });
  canvas.addEventListener('wheel', e => { e.preventDefault(); zoom *= Math.exp(-e.deltaY * 0.001); draw(); }, {passive: false});
  draw();
  document.title = 'scanmesh report: rendered';
})();
"""


PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>scanmesh report</title>
<style>body{{font-family:sans-serif;margin:1.5em;max-width:1300px}}table{{border-collapse:collapse;margin:0.5em 0}}
td,th{{border:1px solid #bbb;padding:3px 8px;text-align:left}}canvas{{border:1px solid #999;cursor:grab}}
img{{max-width:100%}}</style>
<script>window.onerror = function (m) {{ document.title = 'scanmesh report: error ' + m; }};</script>
</head><body>
<script>if (location.hash === '#view') document.write('<style>body>*:not(canvas){{display:none}}body{{margin:0}}</style>');</script>
<h1>scanmesh: {name}</h1>
<h2>Summary</h2>{summary}
<h2>3D view</h2><p id="viewnote">Drag to rotate, wheel to zoom.</p>
<canvas id="view" width="960" height="600"></canvas>
<h2>Pictures</h2><img alt="shaded view, triangles and error" src="data:image/png;base64,{png}">
<h2>Parameters</h2>{params}
<script>const MESH = {mesh};</script>
<script>{js}</script>
</body></html>
"""


def _table(rows):
    return (
        "<table>"
        + "".join(f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(str(v))}</td></tr>" for k, v in rows)
        + "</table>"
    )


def write_report(folder: str | os.PathLike, result, cloud: np.ndarray, name: str = "mesh") -> str:
    """Write ``folder/report.html`` (and ``folder/view.png``) for a Triangulation of ``cloud``."""
    from ..io.outputs import atomic_write, pending
    from .render import render

    os.makedirs(folder, exist_ok=True)
    s = result.stats
    v = np.asarray(result.vertices, dtype=np.float64)
    origin = np.asarray(s.origin)
    png_path = os.path.join(folder, "view.png")
    unit = unit_label(s.units)
    render(v + origin, result.triangles, png_path, cloud=cloud, precision=s.precision, title=name, unit=unit)
    with open(pending(png_path), "rb") as fh:  # staged with the other outputs until the run ends
        png = base64.b64encode(fh.read()).decode()
    summary = _table(
        [
            (
                f"Error ({unit})",
                f"{s.error:.5f} (precision {s.precision:g}: {'met' if s.precision_met else 'NOT met'})",
            ),
            ("Number of triangles and vertices", f"{s.triangles:,} / {s.vertices:,}"),
            ("Ratio T_height/P_height", f"{s.ratio_height_max:.2f}"),
            ("Points covered", f"{s.points_covered:,} of {s.points:,} ({100 * s.covered_fraction:.3f}%)"),
            (
                "Precision not reachable here",
                f"{s.unreachable_triangles} triangles, max error {s.unreachable_max_error:.5f}",
            ),
            ("Regular grid error", f"{s.regular_error:.5f} ({s.regular_triangles:,} triangles)"),
            ("Processing time", f"{s.seconds:.2f} s: " + ", ".join(f"{k} {t:.2f}" for k, t in s.stage_seconds.items())),
        ]
    )
    params = _table(sorted(s.parameters.items()))
    c = v.mean(axis=0)
    mesh = dict(
        positions=base64.b64encode(v.astype("<f4").tobytes()).decode(),
        indices=base64.b64encode(np.asarray(result.triangles, dtype="<u4").tobytes()).decode(),
        centre=[float(x) for x in c],
        radius=float(max(np.linalg.norm(v - c, axis=1).max(), 1e-9)),
    )
    page = PAGE.format(
        name=html.escape(name), summary=summary, params=params, png=png, mesh=json.dumps(mesh), js=VIEWER_JS
    )
    out = os.path.join(folder, "report.html")
    atomic_write(out, lambda fh: fh.write(page.encode("utf-8")))
    return out
