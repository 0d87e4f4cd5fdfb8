// art view: a WebGL2 viewer of one articulated object (or a prediction and
// its truth) embedded in a self-contained page by `art view`. Meshes are
// posed with ArtPose (pose.js); shading is the generator's rasteriser's
// (art-raster): flat, two-sided Lambert, ambient 0.45 + diffuse 0.6 with the
// light towards (−1, −2, 2)/3, colours written as they are stored. So the
// page seen through a capture's camera (the Cameras buttons) shows what the
// capture's input views show.
//
// Mouse: drag to orbit, right-drag or shift-drag to pan, wheel to zoom.
// `window.artViewer` is the page's scripting interface (used by the tests).
"use strict";

(() => {
  const scene = JSON.parse(document.getElementById("art-scene").textContent);
  const canvas = document.getElementById("view");
  const panel = document.getElementById("panel");
  const errors = [];
  const api = { scene, errors, ready: false, pose: ArtPose };
  window.artViewer = api;

  const gl = canvas.getContext("webgl2", { antialias: true, preserveDrawingBuffer: true });
  if (!gl) {
    panel.innerHTML = '<p class="error">This browser has no WebGL2: the viewer cannot draw.</p>';
    api.error = "no WebGL2";
    api.ready = true;
    return;
  }

  // ---- small linear algebra (column-major 4×4, as WebGL wants) ------------
  const M4 = {
    multiply(a, b) {
      const o = new Array(16);
      for (let c = 0; c < 4; c++)
        for (let r = 0; r < 4; r++) {
          let s = 0;
          for (let k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k];
          o[c * 4 + r] = s;
        }
      return o;
    },
    // camera_from_world of a camera at `eye` looking at `target`, +Z up
    lookAt(eye, target, up) {
      const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
      const norm = (a) => { const n = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / n, a[1] / n, a[2] / n]; };
      const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
      const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
      const back = norm(sub(eye, target));
      let right = cross(up, back);
      if (Math.hypot(right[0], right[1], right[2]) < 1e-9) right = [1, 0, 0];
      right = norm(right);
      const u = cross(back, right);
      return [
        right[0], u[0], back[0], 0,
        right[1], u[1], back[1], 0,
        right[2], u[2], back[2], 0,
        -dot(right, eye), -dot(u, eye), -dot(back, eye), 1,
      ];
    },
    perspective(fovY, aspect, near, far) {
      const f = 1 / Math.tan(fovY / 2);
      return [f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, -(far + near) / (far - near), -1, 0, 0, -2 * far * near / (far - near), 0];
    },
    // clip_from_camera of a pinhole camera with pixel intrinsics (the NeRF
    // camera frame is OpenGL's: looking down −Z, +Y up; pixel rows go down)
    intrinsics(cam, near, far) {
      const { fl_x: fx, fl_y: fy, cx, cy, width: w, height: h } = cam;
      return [
        2 * fx / w, 0, 0, 0,
        0, 2 * fy / h, 0, 0,
        1 - 2 * cx / w, 2 * cy / h - 1, -(far + near) / (far - near), -1,
        0, 0, -2 * far * near / (far - near), 0,
      ];
    },
    // inverse of a rigid row-major 4×4 (camera-to-world) as column-major
    rigidInverse(m) {
      const r = [m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2]];
      const t = [m[0][3], m[1][3], m[2][3]];
      // (Rᵀ, −Rᵀt), column-major: column c holds row c of R
      const o = [
        r[0], r[1], r[2], 0,
        r[3], r[4], r[5], 0,
        r[6], r[7], r[8], 0,
        0, 0, 0, 1,
      ];
      for (let i = 0; i < 3; i++) o[12 + i] = -(r[i] * t[0] + r[3 + i] * t[1] + r[6 + i] * t[2]);
      return o;
    },
  };

  // ---- shaders -------------------------------------------------------------
  const MESH_VS = `#version 300 es
  uniform mat4 u_clip_from_world;
  uniform mat4 u_world_from_rest;
  in vec3 a_position; in vec2 a_uv; in vec3 a_color;
  out vec3 v_world; out vec2 v_uv; out vec3 v_color;
  void main() {
    vec4 w = u_world_from_rest * vec4(a_position, 1.0);
    v_world = w.xyz; v_uv = a_uv; v_color = a_color;
    gl_Position = u_clip_from_world * w;
  }`;
  const MESH_FS = `#version 300 es
  precision highp float;
  uniform sampler2D u_texture;
  uniform bool u_has_texture;
  uniform vec3 u_base; uniform vec3 u_eye; uniform vec3 u_light;
  uniform vec4 u_tint; uniform float u_alpha;
  in vec3 v_world; in vec2 v_uv; in vec3 v_color;
  out vec4 o_color;
  void main() {
    // flat two-sided Lambert: the face normal turned towards the camera
    vec3 n = normalize(cross(dFdx(v_world), dFdy(v_world)));
    if (dot(n, u_eye - v_world) < 0.0) n = -n;
    float shade = 0.45 + 0.6 * max(dot(n, u_light), 0.0);
    vec3 albedo = u_base * v_color;
    if (u_has_texture) albedo *= texture(u_texture, vec2(v_uv.x, 1.0 - v_uv.y)).rgb;
    albedo = mix(albedo, u_tint.rgb, u_tint.a);
    o_color = vec4(clamp(albedo * shade, 0.0, 1.0), u_alpha);
  }`;
  const LINE_VS = `#version 300 es
  uniform mat4 u_clip_from_world;
  in vec3 a_position; in vec3 a_color;
  out vec3 v_color;
  void main() { v_color = a_color; gl_Position = u_clip_from_world * vec4(a_position, 1.0); }`;
  const LINE_FS = `#version 300 es
  precision highp float;
  in vec3 v_color; out vec4 o_color;
  void main() { o_color = vec4(v_color, 1.0); }`;

  function program(vs, fs) {
    const compile = (type, src) => {
      const s = gl.createShader(type);
      gl.shaderSource(s, src);
      gl.compileShader(s);
      if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
      return s;
    };
    const p = gl.createProgram();
    gl.attachShader(p, compile(gl.VERTEX_SHADER, vs));
    gl.attachShader(p, compile(gl.FRAGMENT_SHADER, fs));
    gl.linkProgram(p);
    if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(p));
    const loc = {};
    const n = gl.getProgramParameter(p, gl.ACTIVE_UNIFORMS);
    for (let i = 0; i < n; i++) {
      const name = gl.getActiveUniform(p, i).name;
      loc[name] = gl.getUniformLocation(p, name);
    }
    for (const a of ["a_position", "a_uv", "a_color"]) loc[a] = gl.getAttribLocation(p, a);
    return { p, loc };
  }
  const meshProgram = program(MESH_VS, MESH_FS);
  const lineProgram = program(LINE_VS, LINE_FS);

  // ---- the scene's meshes on the GPU ----------------------------------------
  function decode(b64, Type) {
    const bin = atob(b64);
    const bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    return new Type(bytes.buffer);
  }
  const PALETTE = [
    [0.55, 0.55, 0.6], [0.9, 0.35, 0.2], [0.2, 0.6, 0.9], [0.35, 0.75, 0.3],
    [0.9, 0.75, 0.2], [0.7, 0.35, 0.8], [0.2, 0.8, 0.75], [0.95, 0.5, 0.65],
  ];
  const partColor = (k) => PALETTE[k % PALETTE.length];

  const pending = [];
  function upload(mesh) {
    const vao = gl.createVertexArray();
    gl.bindVertexArray(vao);
    const attrib = (loc, data, size, type, normalized) => {
      if (loc < 0) return;
      if (data) {
        const buf = gl.createBuffer();
        gl.bindBuffer(gl.ARRAY_BUFFER, buf);
        gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW);
        gl.enableVertexAttribArray(loc);
        gl.vertexAttribPointer(loc, size, type, normalized, 0, 0);
      } else {
        gl.disableVertexAttribArray(loc);
      }
    };
    const L = meshProgram.loc;
    attrib(L.a_position, decode(mesh.positions, Float32Array), 3, gl.FLOAT, false);
    attrib(L.a_uv, mesh.uvs ? decode(mesh.uvs, Float32Array) : null, 2, gl.FLOAT, false);
    attrib(L.a_color, mesh.colors ? decode(mesh.colors, Uint8Array) : null, 3, gl.UNSIGNED_BYTE, true);
    const ibuf = gl.createBuffer();
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, ibuf);
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, decode(mesh.indices, Uint32Array), gl.STATIC_DRAW);
    gl.bindVertexArray(null);
    const g = { vao, count: mesh.triangles * 3, hasColors: !!mesh.colors, texture: null, base: mesh.base_color };
    if (mesh.texture && mesh.uvs) {
      const img = new Image();
      pending.push(new Promise((resolve) => {
        img.onload = () => {
          const tex = gl.createTexture();
          gl.bindTexture(gl.TEXTURE_2D, tex);
          gl.pixelStorei(gl.UNPACK_COLORSPACE_CONVERSION_WEBGL, gl.NONE);
          gl.pixelStorei(gl.UNPACK_FLIP_Y_WEBGL, false);
          gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGB, gl.RGB, gl.UNSIGNED_BYTE, img);
          gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.LINEAR);
          gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
          gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.REPEAT);
          gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.REPEAT);
          g.texture = tex;
          resolve();
        };
        img.onerror = () => { errors.push("a texture could not be decoded"); resolve(); };
      }));
      img.src = mesh.texture;
    }
    return g;
  }

  const objects = scene.objects.map((o, oi) => ({
    ...o,
    index: oi,
    gpu: o.parts.map((p) => (p.mesh ? upload(p.mesh) : null)),
    visible: o.parts.map(() => true),
    values: o.parts.map((p) => (p.values.length ? p.values[0] : 0)),
  }));
  const radius = objects[0].radius || 1;
  const compare = objects.length > 1;

  // ---- lines: grid, axes, joint arrows --------------------------------------
  function lineBuffer(points, colors) {
    const vao = gl.createVertexArray();
    gl.bindVertexArray(vao);
    const put = (loc, data) => {
      const buf = gl.createBuffer();
      gl.bindBuffer(gl.ARRAY_BUFFER, buf);
      gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(data), gl.STATIC_DRAW);
      gl.enableVertexAttribArray(loc);
      gl.vertexAttribPointer(loc, 3, gl.FLOAT, false, 0, 0);
    };
    put(lineProgram.loc.a_position, points);
    put(lineProgram.loc.a_color, colors);
    gl.bindVertexArray(null);
    return { vao, count: points.length / 3 };
  }
  function gridLines(o) {
    let zmin = Infinity;
    for (const p of o.parts) zmin = Math.min(zmin, p.bbox_center[2] - p.bbox_size[2] / 2);
    if (!isFinite(zmin)) zmin = -radius;
    const pts = [], cols = [], n = 8, step = radius / 4, c = [0.82, 0.82, 0.82];
    for (let i = -n; i <= n; i++) {
      pts.push(i * step, -n * step, zmin, i * step, n * step, zmin, -n * step, i * step, zmin, n * step, i * step, zmin);
      for (let k = 0; k < 4; k++) cols.push(...c);
    }
    return lineBuffer(pts, cols);
  }
  function axisLines() {
    const l = radius * 0.5, pts = [], cols = [];
    [[1, 0, 0], [0, 1, 0], [0, 0, 1]].forEach((d, i) => {
      pts.push(0, 0, 0, d[0] * l, d[1] * l, d[2] * l);
      const c = [[0.85, 0.1, 0.1], [0.1, 0.65, 0.1], [0.1, 0.2, 0.9]][i];
      cols.push(...c, ...c);
    });
    return lineBuffer(pts, cols);
  }
  // an arrow along each joint's axis, from its pivot (revolute) or its box
  // centre (prismatic), with a head; revolute joints get a ring around it
  function jointLines(o) {
    const pts = [], cols = [];
    const seg = (a, b, c) => { pts.push(...a, ...b); cols.push(...c, ...c); };
    for (const p of o.parts) {
      if (!p.axis) continue;
      const d = p.axis, len = radius * 0.6;
      const o0 = p.motion === "revolute" ? p.pivot : p.bbox_center;
      const start = o0.map((v, i) => v - d[i] * len * 0.5);
      const tip = o0.map((v, i) => v + d[i] * len * 0.5);
      const c = p.motion === "revolute" ? [1.0, 0.45, 0.0] : [0.0, 0.6, 0.9];
      seg(start, tip, c);
      // two vectors perpendicular to the axis
      const ref = Math.abs(d[2]) < 0.9 ? [0, 0, 1] : [1, 0, 0];
      let u = [d[1] * ref[2] - d[2] * ref[1], d[2] * ref[0] - d[0] * ref[2], d[0] * ref[1] - d[1] * ref[0]];
      const un = Math.hypot(...u); u = u.map((x) => x / un);
      const w = [d[1] * u[2] - d[2] * u[1], d[2] * u[0] - d[0] * u[2], d[0] * u[1] - d[1] * u[0]];
      const h = len * 0.12;
      for (const s of [1, -1]) {
        for (const e of [u, w]) seg(tip, tip.map((v, i) => v - d[i] * h * 1.6 + s * e[i] * h * 0.6), c);
      }
      if (p.motion === "revolute") {
        const ring = 24, rr = len * 0.15;
        for (let k = 0; k < ring; k++) {
          const at = (a) => o0.map((v, i) => v + rr * (Math.cos(a) * u[i] + Math.sin(a) * w[i]));
          seg(at((2 * Math.PI * k) / ring), at((2 * Math.PI * (k + 1)) / ring), c);
        }
      }
    }
    return pts.length ? lineBuffer(pts, cols) : null;
  }
  const grid = gridLines(objects[0]);
  const axes = axisLines();
  for (const o of objects) o.joints = jointLines(o);

  // ---- view state -------------------------------------------------------------
  const home = { target: [0, 0, 0], yaw: Math.atan2(-2, -0.6), pitch: 0.42, distance: 3.6 * radius };
  const view = {
    ...structuredClone(home),
    camera: null, // index into scene.cameras: look through that camera
    grid: true, axes: true, joints: true, partColors: false, layout: "side",
  };

  function eyeOf(v) {
    const cp = Math.cos(v.pitch);
    return [
      v.target[0] + v.distance * cp * Math.cos(v.yaw),
      v.target[1] + v.distance * cp * Math.sin(v.yaw),
      v.target[2] + v.distance * Math.sin(v.pitch),
    ];
  }

  // ---- drawing ------------------------------------------------------------------
  const LIGHT = (() => { const l = [-1, -2, 2], n = Math.hypot(...l); return l.map((x) => x / n); })();

  function drawObject(o, clipFromWorld, eye, alpha) {
    const P = meshProgram, L = P.loc;
    gl.useProgram(P.p);
    gl.uniformMatrix4fv(L.u_clip_from_world, false, clipFromWorld);
    gl.uniform3fv(L.u_eye, eye);
    gl.uniform3fv(L.u_light, LIGHT);
    gl.uniform1f(L.u_alpha, alpha);
    gl.uniform1i(L.u_texture, 0);
    o.parts.forEach((p, k) => {
      const g = o.gpu[k];
      if (!g || !o.visible[k]) return;
      const pose = ArtPose.worldFromRest(p, o.values[k]);
      gl.uniformMatrix4fv(L.u_world_from_rest, false, ArtPose.matrix(pose));
      gl.uniform3fv(L.u_base, g.base);
      const tint = partColor(k);
      gl.uniform4f(L.u_tint, tint[0], tint[1], tint[2], view.partColors ? 0.85 : 0.0);
      gl.uniform1i(L.u_has_texture, g.texture ? 1 : 0);
      gl.activeTexture(gl.TEXTURE0);
      gl.bindTexture(gl.TEXTURE_2D, g.texture);
      gl.bindVertexArray(g.vao);
      if (L.a_color >= 0 && !g.hasColors) gl.vertexAttrib3f(L.a_color, 1, 1, 1);
      if (L.a_uv >= 0 && !g.texture) gl.vertexAttrib2f(L.a_uv, 0, 0);
      gl.drawElements(gl.TRIANGLES, g.count, gl.UNSIGNED_INT, 0);
    });
    gl.bindVertexArray(null);
  }

  function drawLines(buf, clipFromWorld, onTop) {
    if (!buf) return;
    gl.useProgram(lineProgram.p);
    gl.uniformMatrix4fv(lineProgram.loc.u_clip_from_world, false, clipFromWorld);
    gl.depthFunc(onTop ? gl.ALWAYS : gl.LEQUAL);
    gl.bindVertexArray(buf.vao);
    gl.drawArrays(gl.LINES, 0, buf.count);
    gl.bindVertexArray(null);
    gl.depthFunc(gl.LEQUAL);
  }

  // the cameras of one viewport: capture camera, or the orbit camera
  function cameraFor(aspect) {
    const near = radius * 0.01, far = radius * 100;
    if (view.camera !== null) {
      const c = scene.cameras[view.camera];
      const m = c.world_from_camera;
      return {
        clipFromWorld: M4.multiply(M4.intrinsics(c, near, far), M4.rigidInverse(m)),
        eye: [m[0][3], m[1][3], m[2][3]],
      };
    }
    const eye = eyeOf(view);
    // 40° across the narrower side of the viewport
    const half = Math.atan(Math.tan((20 * Math.PI) / 180) / Math.min(1, aspect));
    const proj = M4.perspective(2 * half, aspect, near, far);
    return { clipFromWorld: M4.multiply(proj, M4.lookAt(eye, view.target, [0, 0, 1])), eye };
  }

  function render() {
    const bg = scene.background || [1, 1, 1];
    let w, h;
    const panes = compare && view.layout === "side" ? 2 : 1;
    if (view.camera !== null) {
      const c = scene.cameras[view.camera];
      [w, h] = [c.width * panes, c.height];
      canvas.style.objectFit = "contain";
    } else {
      const dpr = window.devicePixelRatio || 1;
      [w, h] = [Math.max(1, Math.round(canvas.clientWidth * dpr)), Math.max(1, Math.round(canvas.clientHeight * dpr))];
    }
    if (canvas.width !== w || canvas.height !== h) [canvas.width, canvas.height] = [w, h];
    gl.viewport(0, 0, w, h);
    gl.clearColor(bg[0], bg[1], bg[2], 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    gl.depthFunc(gl.LEQUAL);
    const paneWidth = Math.floor(w / panes);
    const drawn = panes === 2 ? [[objects[0]], [objects[1]]] : [objects];
    drawn.forEach((list, i) => {
      gl.viewport(i * paneWidth, 0, paneWidth, h);
      const cam = cameraFor(paneWidth / h);
      if (view.grid) drawLines(grid, cam.clipFromWorld, false);
      list.forEach((o, j) => {
        const overlaid = j > 0; // the truth over the prediction, see-through
        if (overlaid) {
          gl.enable(gl.BLEND);
          // the canvas itself stays opaque (alpha kept at 1)
          gl.blendFuncSeparate(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA, gl.ZERO, gl.ONE);
          gl.depthMask(false);
        }
        drawObject(o, cam.clipFromWorld, cam.eye, overlaid ? 0.4 : 1.0);
        gl.disable(gl.BLEND);
        gl.depthMask(true);
      });
      if (view.axes) drawLines(axes, cam.clipFromWorld, true);
      if (view.joints) list.forEach((o) => drawLines(o.joints, cam.clipFromWorld, true));
    });
    const e = gl.getError();
    if (e !== gl.NO_ERROR) errors.push(`WebGL error ${e}`);
    // the panes' names over the canvas
    paneLabels.forEach((l, i) => {
      l.style.display = compare && (panes === 2 || i === 0) ? "" : "none";
      l.style.left = `${(canvas.clientWidth / panes) * i + 8}px`;
      l.textContent = panes === 2 ? objects[i].label : `${objects[0].label} (solid), ${objects[1] ? objects[1].label : ""} (see-through)`;
    });
  }
  const paneLabels = [0, 1].map(() => {
    const l = document.createElement("div");
    l.className = "pane-label";
    canvas.parentElement.append(l);
    return l;
  });
  let queued = false;
  function requestRender() {
    if (queued) return;
    queued = true;
    requestAnimationFrame(() => { queued = false; render(); });
  }
  new ResizeObserver(requestRender).observe(canvas);

  // ---- mouse ----------------------------------------------------------------------
  let drag = null;
  canvas.addEventListener("contextmenu", (e) => e.preventDefault());
  canvas.addEventListener("pointerdown", (e) => {
    canvas.setPointerCapture(e.pointerId);
    drag = { x: e.clientX, y: e.clientY, pan: e.button === 2 || e.shiftKey };
    if (view.camera !== null) leaveCamera();
  });
  canvas.addEventListener("pointerup", () => { drag = null; });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    [drag.x, drag.y] = [e.clientX, e.clientY];
    if (drag.pan) {
      const s = (view.distance * 0.8) / Math.max(1, canvas.clientHeight);
      const right = [-Math.sin(view.yaw), Math.cos(view.yaw), 0];
      const up = [-Math.sin(view.pitch) * Math.cos(view.yaw), -Math.sin(view.pitch) * Math.sin(view.yaw), Math.cos(view.pitch)];
      for (let i = 0; i < 3; i++) view.target[i] += s * (-dx * right[i] + dy * up[i]);
    } else {
      view.yaw -= dx * 0.01;
      view.pitch = Math.max(-1.55, Math.min(1.55, view.pitch + dy * 0.01));
    }
    requestRender();
  });
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    if (view.camera !== null) leaveCamera();
    view.distance = Math.max(radius * 0.2, Math.min(radius * 40, view.distance * Math.exp(e.deltaY * 0.001)));
    requestRender();
  }, { passive: false });
  // orbit on from where the capture camera was
  function leaveCamera() {
    const eye = cameraFor(1).eye;
    const d = eye.map((v, i) => v - view.target[i]);
    view.distance = Math.hypot(...d) || home.distance;
    view.yaw = Math.atan2(d[1], d[0]);
    view.pitch = Math.asin(Math.max(-1, Math.min(1, d[2] / view.distance)));
    view.camera = null;
    canvas.style.objectFit = "";
    refreshPanel();
  }

  // ---- joints ---------------------------------------------------------------------
  // Sliders run over the first object's joints; a compared object's part of
  // the same index follows at the same fraction of its own range.
  const SLIDER_STEPS = 1000;
  function fractionOf(p, v) { const [lo, hi] = ArtPose.range(p); return (v - lo) / (hi - lo); }
  function valueAt(p, f) { const [lo, hi] = ArtPose.range(p); return lo + f * (hi - lo); }
  function setFraction(k, f) {
    for (const o of objects) {
      const p = o.parts[k];
      if (p && p.axis) o.values[k] = valueAt(p, f);
    }
  }
  function setState(t) {
    for (const o of objects) o.parts.forEach((p, k) => { if (p.values.length) o.values[k] = p.values[Math.min(t, p.values.length - 1)]; });
    view.state = t;
  }
  const unit = (p, v) => (p.motion === "revolute" ? `${(v * 180 / Math.PI).toFixed(1)}°` : v.toFixed(3));

  // ---- the side panel -------------------------------------------------------------
  const el = (tag, attrs = {}, ...children) => {
    const e = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs)) {
      if (k.startsWith("on")) e.addEventListener(k.slice(2), v);
      else if (k === "class") e.className = v;
      else e.setAttribute(k, v);
    }
    for (const c of children) e.append(c);
    return e;
  };
  const fmt3 = (a) => (a ? `(${a.map((x) => x.toFixed(2)).join(", ")})` : "–");
  const sliders = [];
  function buildPanel() {
    panel.replaceChildren();
    panel.append(el("h1", {}, scene.title));
    if (compare) panel.append(el("div", { class: "note" }, objects.map((o) => `${o.label}: ${o.source}`).join(" · ")));

    const states = Math.max(...objects.map((o) => o.state_count));
    if (states > 0) {
      panel.append(el("h2", {}, "States"));
      const row = el("div");
      for (let t = 0; t < states; t++) {
        row.append(el("button", { "data-state": t, onclick: () => { setState(t); refreshPanel(); requestRender(); } }, `state ${t}`));
      }
      panel.append(row);
    }

    const movable = objects[0].parts.filter((p) => p.axis);
    panel.append(el("h2", {}, "Joints"));
    if (!movable.length) panel.append(el("div", { class: "note" }, "no movable parts"));
    for (const p of movable) {
      const k = p.index;
      const input = el("input", { type: "range", min: 0, max: SLIDER_STEPS, step: 1, "data-part": k, "aria-label": `joint of part ${k}` });
      const value = el("span", { class: "value" });
      input.addEventListener("input", () => { setFraction(k, input.value / SLIDER_STEPS); view.state = null; refreshPanel(); requestRender(); });
      sliders.push({ k, input, value, part: p });
      panel.append(el("div", {}, el("span", { class: "swatch", style: `background:${css(partColor(k))}` }), `${p.name} · ${p.motion}`));
      panel.append(el("div", { class: "row" }, input, value));
    }

    panel.append(el("h2", {}, "View"));
    const toggles = el("div");
    const toggle = (key, label) => toggles.append(el("button", { "data-toggle": key, onclick: () => { view[key] = !view[key]; refreshPanel(); requestRender(); } }, label));
    toggle("partColors", "part colours");
    toggle("joints", "joint arrows");
    toggle("axes", "axes");
    toggle("grid", "grid");
    toggles.append(el("button", { onclick: () => { Object.assign(view, structuredClone(home)); view.camera = null; canvas.style.objectFit = ""; refreshPanel(); requestRender(); } }, "reset view"));
    panel.append(toggles);
    if (compare) {
      const lay = el("div");
      for (const [key, label] of [["side", "side by side"], ["overlay", "overlay"]]) {
        lay.append(el("button", { "data-layout": key, onclick: () => { view.layout = key; refreshPanel(); requestRender(); } }, label));
      }
      panel.append(lay);
    }

    if (scene.cameras.length) {
      panel.append(el("h2", {}, "Capture cameras"));
      const row = el("div");
      scene.cameras.forEach((c, i) => row.append(el("button", {
        "data-camera": i,
        title: `state ${c.state}, ${c.width}×${c.height}`,
        onclick: () => { view.camera = i; setState(c.state); refreshPanel(); requestRender(); },
      }, c.label || `camera ${i}`)));
      panel.append(row);
      panel.append(el("div", { class: "note" }, "Looks through a capture camera at its frame's state, at the image's own size."));
    }

    for (const o of objects) {
      panel.append(el("h2", {}, `Parts (${o.label})`));
      const hasScore = o.parts.some((p) => p.existence !== null && p.existence !== undefined);
      const head = el("tr", {}, el("th", {}, ""), el("th", {}, "part"), el("th", {}, "motion"), el("th", {}, "axis / limits"));
      if (hasScore) head.append(el("th", {}, "exists"));
      const table = el("table", {}, head);
      o.parts.forEach((p, k) => {
        const show = el("input", { type: "checkbox", "data-object": o.index, "data-visible": k, title: "show" });
        show.checked = o.visible[k];
        show.addEventListener("change", () => { o.visible[k] = show.checked; requestRender(); });
        const lim = p.limits ? `[${unit(p, p.limits[0])}, ${unit(p, p.limits[1])}]` : "";
        const tr = el("tr", {},
          el("td", {}, show),
          el("td", {}, el("span", { class: "swatch", style: `background:${css(partColor(k))}` }), `${k} ${p.name}`),
          el("td", {}, p.motion),
          el("td", {}, p.axis ? `${fmt3(p.axis)} ${lim}` : "–"));
        if (hasScore) tr.append(el("td", {}, p.existence === null || p.existence === undefined ? "–" : p.existence.toFixed(2)));
        table.append(tr);
      });
      panel.append(table);
    }
    panel.append(el("div", { class: "note" }, "Drag: orbit · right- or shift-drag: pan · wheel: zoom"));
  }
  const css = (c) => `rgb(${c.map((x) => Math.round(x * 255)).join(",")})`;
  function refreshPanel() {
    for (const s of sliders) {
      const o = objects[0], v = o.values[s.k];
      s.input.value = Math.round(fractionOf(s.part, v) * SLIDER_STEPS);
      let text = unit(s.part, v);
      if (compare && objects[1].parts[s.k] && objects[1].parts[s.k].axis) text += ` / ${unit(objects[1].parts[s.k], objects[1].values[s.k])}`;
      s.value.textContent = text;
    }
    panel.querySelectorAll("[data-toggle]").forEach((b) => b.classList.toggle("on", !!view[b.dataset.toggle]));
    panel.querySelectorAll("[data-layout]").forEach((b) => b.classList.toggle("on", view.layout === b.dataset.layout));
    panel.querySelectorAll("[data-state]").forEach((b) => b.classList.toggle("on", view.state === Number(b.dataset.state)));
    panel.querySelectorAll("[data-camera]").forEach((b) => b.classList.toggle("on", view.camera === Number(b.dataset.camera)));
  }

  // ---- the scripting interface -------------------------------------------------
  Object.assign(api, {
    render,
    setState(t) { setState(t); refreshPanel(); render(); },
    /** Sets object `o`'s part `k` to a physical value (no linking). */
    setValue(o, k, v) { objects[o].values[k] = v; view.state = null; refreshPanel(); render(); },
    /** What the slider of part `k` does: fraction `f` of every object's range. */
    setFraction(k, f) { setFraction(k, f); view.state = null; refreshPanel(); render(); },
    values(o) { return objects[o].values.slice(); },
    setVisible(o, k, on) { objects[o].visible[k] = on; render(); },
    useCamera(i) { view.camera = i; setState(scene.cameras[i].state); refreshPanel(); render(); },
    orbit() { if (view.camera !== null) leaveCamera(); render(); },
    setOptions(opts) { Object.assign(view, opts); refreshPanel(); render(); },
    /** Clip-space matrix of the current (single-pane) view. */
    clipFromWorld() { return cameraFor(canvas.width / canvas.height).clipFromWorld; },
  });

  setState(0);
  buildPanel();
  refreshPanel();
  Promise.all(pending).then(() => {
    render();
    api.ready = true;
  });
})();
