// mocapcli view: a self-contained motion player (2-D canvas, perspective camera).
// World: metres, Y up. Data layout: see mocapcli/viz/html.py (DATA_VERSION 1).
(function () {
  "use strict";
  var t0 = performance.now();

  var FOV = 45 * Math.PI / 180;
  var NEAR = 0.05;
  var GRID_HALF = 12;            // grid lines drawn this many metres around the target
  var BONE_RADIUS = 0.022;       // metres: bone line half-width at the joint
  var JOINT_RADIUS = 0.028;
  var HOVER_PX = 10;
  var SPEEDS = [0.1, 0.25, 0.5, 1, 2, 4];
  var CONTACT_COLOR = "#d7263d";

  var $ = function (id) { return document.getElementById(id); };
  var canvas = $("view"), ctx = canvas.getContext("2d");
  var strip = $("strip"), sctx = strip.getContext("2d");
  var slider = $("slider"), clock = $("clock"), tip = $("tip");

  function fail(message) {
    var box = $("error");
    box.textContent = "mocapcli view: " + message;
    box.style.display = "flex";
    console.error("mocapcli view: " + message);
  }

  function decodeFloat32(b64) {
    var bytes;
    if (typeof Uint8Array.fromBase64 === "function") {
      bytes = Uint8Array.fromBase64(b64);
    } else {
      var s = atob(b64), n = s.length;
      bytes = new Uint8Array(n);
      for (var i = 0; i < n; i++) bytes[i] = s.charCodeAt(i);
    }
    return new Float32Array(bytes.buffer, bytes.byteOffset, bytes.byteLength >> 2);
  }

  // ------------------------------------------------------------------ data
  var data;
  try {
    data = JSON.parse($("mocap-data").textContent);
  } catch (e) {
    fail("the embedded motion data is not valid JSON");
    return;
  }
  if (data.version !== 1) { fail("unsupported data version " + data.version); return; }

  function tint(hex, amount) {
    // amount > 0 mixes with white, < 0 with black
    var n = parseInt(hex.slice(1), 16), c = [(n >> 16) & 255, (n >> 8) & 255, n & 255];
    var target = amount > 0 ? 255 : 0, a = Math.abs(amount);
    return "rgb(" + c.map(function (v) { return Math.round(v + (target - v) * a); }).join(",") + ")";
  }

  var motions = data.motions.map(function (m) {
    var J = m.names.length, T = m.frames;
    var pos = decodeFloat32(m.positions);
    if (pos.length !== T * J * 3) throw new Error("positions of " + m.label + " have the wrong size");
    var hidden = new Uint8Array(J);
    m.hidden.forEach(function (j) { hidden[j] = 1; });
    var colors = { c: m.color, l: tint(m.color, 0.45), r: tint(m.color, -0.25) };
    var contact = m.contacts.map(function (c) {
      var mask = new Uint8Array(T), plants = [];
      c.runs.forEach(function (run) {
        var sx = 0, sz = 0;
        for (var f = run[0]; f < run[1]; f++) {
          mask[f] = 1;
          sx += pos[(f * J + c.joint) * 3];
          sz += pos[(f * J + c.joint) * 3 + 2];
        }
        var n = run[1] - run[0];
        plants.push({ start: run[0], end: run[1], x: sx / n, z: sz / n });
      });
      return { joint: c.joint, name: m.names[c.joint], runs: c.runs, mask: mask, plants: plants };
    });
    // Bounds over the clip and the floor (a low percentile of each frame's lowest joint).
    var lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    var lowest = new Float32Array(T);
    for (var f = 0; f < T; f++) {
      var low = Infinity;
      for (var j = 0; j < J; j++) {
        var k = (f * J + j) * 3;
        for (var a = 0; a < 3; a++) {
          var v = pos[k + a];
          if (v < lo[a]) lo[a] = v;
          if (v > hi[a]) hi[a] = v;
        }
        if (pos[k + 1] < low) low = pos[k + 1];
      }
      lowest[f] = low;
    }
    var sorted = Array.prototype.slice.call(lowest).sort(function (x, y) { return x - y; });
    var height = 0;
    for (var f2 = 0; f2 < T; f2 += Math.max(1, T >> 6)) {
      var top = -Infinity;
      for (var j2 = 0; j2 < J; j2++) top = Math.max(top, pos[(f2 * J + j2) * 3 + 1]);
      height = Math.max(height, top - lowest[f2]);
    }
    return {
      label: m.label, color: m.color, colors: colors, ft: m.frameTime, T: T, J: J,
      names: m.names, parents: m.parents, sides: m.sides, ends: m.endSites, units: m.units,
      pos: pos, contacts: contact, lo: lo, hi: hi, centre: m.centre, hidden: hidden,
      facing: m.facing,
      floor: sorted[Math.floor(0.01 * (T - 1))], height: Math.max(height, 0.2),
      meta: T + " frames, " + +(1 / m.frameTime).toPrecision(4) + " fps, " + m.units,
    };
  });
  if (!motions.length) { fail("no motions in the file"); return; }

  var ftMin = Math.min.apply(null, motions.map(function (m) { return m.ft; }));
  var duration = Math.max.apply(null, motions.map(function (m) { return (m.T - 1) * m.ft; }));
  var steps = Math.round(duration / ftMin) + 1;
  var floorY = Math.min.apply(null, motions.map(function (m) { return m.floor; }));
  var bodyHeight = Math.max.apply(null, motions.map(function (m) { return m.height; }));
  var hasContacts = motions.some(function (m) { return m.contacts.length > 0; });

  // Camera presets: the table of mocapcli/viz/cameras.py, by name and by key.
  var presets = {}, presetKeys = {};
  data.cameras.forEach(function (c) { presets[c.name] = c; presetKeys[c.key] = c.name; });
  if (data.camera && !presets[data.camera]) { fail("unknown camera " + data.camera); return; }

  // ------------------------------------------------------------------ state
  var state = {
    step: 0, time: 0, playing: false, speed: 1, loop: true, follow: true, trails: true,
    contacts: hasContacts && data.showContacts, layout: data.layout, help: false,
    preset: null,
  };
  var camera = { yaw: 0, pitch: 0, dist: 4, pan: [0, 0, 0], fixed: [0, 0, 0] };
  var hover = null, drawn = [], draws = 0;

  function resetCamera() {
    // Look from the side of the first clip's travel (the classic gait view), a little
    // from above, at a distance that frames the body with room to move.
    var m = motions[0], a0 = rootAt(m, 0), a1 = rootAt(m, m.T - 1);
    var dx = a1[0] - a0[0], dz = a1[2] - a0[2];
    var travel = Math.hypot(dx, dz);
    camera.yaw = travel > 0.3 ? Math.atan2(dx, dz) - Math.PI / 2 : Math.PI / 5;
    camera.pitch = 14 * Math.PI / 180;
    camera.dist = Math.max(3, 2.4 * bodyHeight);
    camera.pan = [0, 0, 0];
    var lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    motions.forEach(function (mm) {
      for (var a = 0; a < 3; a++) { lo[a] = Math.min(lo[a], mm.lo[a]); hi[a] = Math.max(hi[a], mm.hi[a]); }
    });
    camera.fixed = [(lo[0] + hi[0]) / 2, floorY + 0.5 * bodyHeight, (lo[2] + hi[2]) / 2];
    if (!state.follow) {
      var span = Math.max(hi[0] - lo[0], hi[2] - lo[2]);
      camera.dist = Math.max(camera.dist, 1.3 * span / (2 * Math.tan(FOV / 2)));
    }
  }

  // The heading of clip m about frame f (radians, atan2 of the horizontal forward's x
  // and z; 0 faces +Z): the perpendicular of its right-to-left hip line averaged over a
  // second, else its direction of travel, else +Z. See mocapcli/viz/cameras.py.
  function facingAt(m, f) {
    if (m.facing) {
      var J = m.J, l = m.facing[0], r = m.facing[1], half = Math.max(1, Math.round(0.5 / m.ft));
      var sx = 0, sz = 0;
      for (var g = Math.max(0, f - half); g <= Math.min(m.T - 1, f + half); g++) {
        sx += m.pos[(g * J + l) * 3] - m.pos[(g * J + r) * 3];
        sz += m.pos[(g * J + l) * 3 + 2] - m.pos[(g * J + r) * 3 + 2];
      }
      // forward = (left - right) x up = (-dz, 0, dx)
      if (Math.hypot(sx, sz) > 1e-6) return Math.atan2(-sz, sx);
    }
    var a0 = rootAt(m, 0), a1 = rootAt(m, m.T - 1), dx = a1[0] - a0[0], dz = a1[2] - a0[2];
    return Math.hypot(dx, dz) > 0.3 ? Math.atan2(dx, dz) : 0;
  }

  // Put the camera where preset `name` says, for the frame shown now.
  function applyPreset(name) {
    var c = presets[name], m = motions[0], f = frameOf(m, state.time);
    camera.yaw = facingAt(m, f) + c.yaw * Math.PI / 180;
    camera.pitch = clampPitch(c.pitch * Math.PI / 180);
    camera.dist = Math.max(0.3, c.distance * bodyHeight);
    var y = floorY + c.height * bodyHeight;
    if (state.follow) {
      camera.pan = [0, y - (floorY + 0.5 * bodyHeight), 0];  // targetFor follows the root
    } else {
      var root = rootAt(m, f);
      camera.pan = [root[0] - camera.fixed[0], y - camera.fixed[1], root[2] - camera.fixed[2]];
    }
    state.preset = name;
  }

  // The camera the page opens with (and R returns to): the given preset or the default.
  function startCamera() {
    resetCamera();
    state.preset = null;
    if (data.camera) applyPreset(data.camera);
  }

  function frameOf(m, time) {
    // Frame shown at a time: the last frame that has started (1e-6 absorbs rounding of
    // k * ftMin / ft when rates are equal).
    return Math.max(0, Math.min(m.T - 1, Math.floor(time / m.ft + 1e-6)));
  }

  function rootAt(m, f) {
    var k = (f * m.J + m.centre) * 3;
    return [m.pos[k], m.pos[k + 1], m.pos[k + 2]];
  }

  function targetFor(list) {
    var t;
    if (state.follow) {
      var sx = 0, sz = 0;
      list.forEach(function (m) { var r = rootAt(m, frameOf(m, state.time)); sx += r[0]; sz += r[2]; });
      t = [sx / list.length, floorY + 0.5 * bodyHeight, sz / list.length];
    } else {
      t = camera.fixed.slice();
    }
    return [t[0] + camera.pan[0], t[1] + camera.pan[1], t[2] + camera.pan[2]];
  }

  // ------------------------------------------------------------------ camera
  // turn: radians added to the camera's yaw (a side-by-side viewport under a preset).
  function makeView(target, x0, y0, w, h, turn) {
    var cp = Math.cos(camera.pitch), sp = Math.sin(camera.pitch);
    var cy = Math.cos(camera.yaw + (turn || 0)), sy = Math.sin(camera.yaw + (turn || 0));
    var eye = [target[0] + camera.dist * cp * sy, target[1] + camera.dist * sp,
               target[2] + camera.dist * cp * cy];
    var f = [-cp * sy, -sp, -cp * cy];                 // forward, unit
    var r = [cy, 0, -sy];                              // right = forward x up, unit
    var u = [r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2], r[0] * f[1] - r[1] * f[0]];
    return { eye: eye, f: f, r: r, u: u, x0: x0, y0: y0, w: w, h: h,
             focal: 0.5 * h / Math.tan(FOV / 2), cx: x0 + w / 2, cy: y0 + h / 2 };
  }

  function toCamera(v, x, y, z) {
    var dx = x - v.eye[0], dy = y - v.eye[1], dz = z - v.eye[2];
    return [dx * v.r[0] + dy * v.r[1] + dz * v.r[2],
            dx * v.u[0] + dy * v.u[1] + dz * v.u[2],
            dx * v.f[0] + dy * v.f[1] + dz * v.f[2]];
  }

  function toScreen(v, c) {
    return [v.cx + v.focal * c[0] / c[2], v.cy - v.focal * c[1] / c[2], c[2]];
  }

  // A segment in camera space clipped to the near plane; null when wholly behind.
  function clipSegment(a, b) {
    if (a[2] < NEAR && b[2] < NEAR) return null;
    if (a[2] < NEAR || b[2] < NEAR) {
      var s = (NEAR - a[2]) / (b[2] - a[2]);
      var p = [a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1]), NEAR];
      if (a[2] < NEAR) a = p; else b = p;
    }
    return [a, b];
  }

  function line(v, ax, ay, az, bx, by, bz) {
    var seg = clipSegment(toCamera(v, ax, ay, az), toCamera(v, bx, by, bz));
    if (!seg) return;
    var p = toScreen(v, seg[0]), q = toScreen(v, seg[1]);
    ctx.moveTo(p[0], p[1]);
    ctx.lineTo(q[0], q[1]);
  }

  // ------------------------------------------------------------------ drawing
  function drawGrid(v, target) {
    var cx = Math.round(target[0]), cz = Math.round(target[2]);
    for (var pass = 0; pass < 2; pass++) {
      ctx.beginPath();
      for (var i = -GRID_HALF; i <= GRID_HALF; i++) {
        var major = (i + cx) % 5 === 0, majorZ = (i + cz) % 5 === 0;
        if ((pass === 1) === major) line(v, cx + i, floorY, cz - GRID_HALF, cx + i, floorY, cz + GRID_HALF);
        if ((pass === 1) === majorZ) line(v, cx - GRID_HALF, floorY, cz + i, cx + GRID_HALF, floorY, cz + i);
      }
      ctx.strokeStyle = pass ? "rgba(90,90,90,0.45)" : "rgba(120,120,120,0.22)";
      ctx.lineWidth = 1;
      ctx.stroke();
    }
  }

  function drawTrail(v, m) {
    ctx.beginPath();
    var J = m.J, step = Math.max(1, Math.floor(m.T / 4000)), started = false, prev = null;
    for (var f = 0; f < m.T; f += step) {
      var k = (f * J + m.centre) * 3, c = toCamera(v, m.pos[k], floorY, m.pos[k + 2]);
      if (prev) {
        var seg = clipSegment(prev, c);
        if (seg) {
          var p = toScreen(v, seg[0]), q = toScreen(v, seg[1]);
          if (!started || seg[0] !== prev) ctx.moveTo(p[0], p[1]);
          ctx.lineTo(q[0], q[1]);
          started = true;
        }
      }
      prev = c;
    }
    ctx.strokeStyle = m.color;
    ctx.globalAlpha = 0.35;
    ctx.lineWidth = 1.5;
    ctx.stroke();
    ctx.globalAlpha = 1;
  }

  function disc(v, x, z, radius, fill, alpha) {
    // A circle on the floor, as a polygon through projected points.
    ctx.beginPath();
    var n = 20, first = true;
    for (var i = 0; i <= n; i++) {
      var a = 2 * Math.PI * i / n;
      var c = toCamera(v, x + radius * Math.cos(a), floorY, z + radius * Math.sin(a));
      if (c[2] < NEAR) return;
      var p = toScreen(v, c);
      if (first) { ctx.moveTo(p[0], p[1]); first = false; } else ctx.lineTo(p[0], p[1]);
    }
    ctx.globalAlpha = alpha;
    ctx.fillStyle = fill;
    ctx.fill();
    ctx.globalAlpha = 1;
  }

  function drawContacts(v, m, f) {
    m.contacts.forEach(function (c) {
      c.plants.forEach(function (p) {
        disc(v, p.x, p.z, 0.05, CONTACT_COLOR, f >= p.start && f < p.end ? 0.55 : 0.12);
      });
    });
  }

  function drawShadow(v, m, f) {
    var J = m.J, base = f * J * 3;
    ctx.beginPath();
    for (var j = 1; j < J; j++) {
      if (m.hidden[m.parents[j]]) continue;
      var p = m.parents[j], a = base + 3 * p, b = base + 3 * j;
      line(v, m.pos[a], floorY, m.pos[a + 2], m.pos[b], floorY, m.pos[b + 2]);
    }
    ctx.strokeStyle = "rgba(0,0,0,0.13)";
    ctx.lineWidth = 3;
    ctx.lineCap = "round";
    ctx.stroke();
  }

  function collectBones(v, m, mi, f, items, joints) {
    var J = m.J, base = f * J * 3, cam = new Array(J);
    for (var j = 0; j < J; j++) {
      var k = base + 3 * j;
      cam[j] = toCamera(v, m.pos[k], m.pos[k + 1], m.pos[k + 2]);
    }
    for (j = 1; j < J; j++) {
      if (m.hidden[m.parents[j]]) continue;
      var seg = clipSegment(cam[m.parents[j]], cam[j]);
      if (!seg) continue;
      items.push({ kind: 0, depth: (seg[0][2] + seg[1][2]) / 2, a: toScreen(v, seg[0]),
                   b: toScreen(v, seg[1]), color: m.colors[m.sides[j]] || m.color });
    }
    var inContact = {};
    if (state.contacts) m.contacts.forEach(function (c) { if (c.mask[f]) inContact[c.joint] = 1; });
    for (j = 0; j < J; j++) {
      if (cam[j][2] < NEAR || m.hidden[j]) continue;
      var s = toScreen(v, cam[j]);
      var item = { kind: 1, depth: cam[j][2], a: s, motion: mi, joint: j,
                   color: inContact[j] ? CONTACT_COLOR : (m.colors[m.sides[j]] || m.color),
                   big: !!inContact[j], end: m.ends[j] === "1" };
      items.push(item);
      joints.push({ motion: mi, joint: j, name: m.names[j], label: m.label, x: s[0], y: s[1],
                    depth: cam[j][2] });
    }
  }

  function drawItems(v, items) {
    items.sort(function (p, q) { return q.depth - p.depth; });
    ctx.lineCap = "round";
    items.forEach(function (it) {
      if (it.kind === 0) {
        var w = Math.max(1.5, 2 * BONE_RADIUS * v.focal * 2 / (it.a[2] + it.b[2]));
        ctx.strokeStyle = it.color;
        ctx.lineWidth = w;
        ctx.beginPath();
        ctx.moveTo(it.a[0], it.a[1]);
        ctx.lineTo(it.b[0], it.b[1]);
        ctx.stroke();
      } else {
        var r = Math.max(1.5, JOINT_RADIUS * v.focal / it.depth) * (it.big ? 1.7 : it.end ? 0.7 : 1);
        ctx.fillStyle = it.color;
        ctx.beginPath();
        ctx.arc(it.a[0], it.a[1], r, 0, 2 * Math.PI);
        ctx.fill();
        if (hover && hover.motion === it.motion && hover.joint === it.joint) {
          ctx.strokeStyle = "#111";
          ctx.lineWidth = 2;
          ctx.beginPath();
          ctx.arc(it.a[0], it.a[1], r + 4, 0, 2 * Math.PI);
          ctx.stroke();
        }
      }
    });
  }

  function viewports(w, h) {
    var n = motions.length;
    if (state.layout !== "side" || n === 1) return [{ x: 0, y: 0, w: w, h: h, list: motions }];
    var cols = n <= 3 ? n : Math.ceil(Math.sqrt(n)), rows = Math.ceil(n / cols);
    var vw = w / cols, vh = h / rows;
    return motions.map(function (m, i) {
      return { x: (i % cols) * vw, y: Math.floor(i / cols) * vh, w: vw, h: vh, list: [m] };
    });
  }

  // Under a camera preset, each side-by-side viewport turns with its own clip's facing,
  // so every clip is seen from the same side of the body; overlaid clips share the
  // first clip's.
  function viewportTurn(vp) {
    if (state.preset === null || vp.list.length !== 1 || vp.list[0] === motions[0]) return 0;
    var m = vp.list[0], m0 = motions[0];
    return facingAt(m, frameOf(m, state.time)) - facingAt(m0, frameOf(m0, state.time));
  }

  function draw() {
    var dpr = window.devicePixelRatio || 1;
    var w = canvas.clientWidth, h = canvas.clientHeight;
    if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
      canvas.width = Math.round(w * dpr);
      canvas.height = Math.round(h * dpr);
    }
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.fillStyle = "#f3f3f0";
    ctx.fillRect(0, 0, w, h);
    drawn = [];
    viewports(w, h).forEach(function (vp, vi) {
      ctx.save();
      ctx.beginPath();
      ctx.rect(vp.x, vp.y, vp.w, vp.h);
      ctx.clip();
      var v = makeView(targetFor(vp.list), vp.x, vp.y, vp.w, vp.h, viewportTurn(vp));
      drawGrid(v, targetFor(vp.list));
      if (state.trails) vp.list.forEach(function (m) { drawTrail(v, m); });
      var items = [];
      vp.list.forEach(function (m) {
        var f = frameOf(m, state.time), mi = motions.indexOf(m);
        if (state.contacts) drawContacts(v, m, f);
        drawShadow(v, m, f);
        collectBones(v, m, mi, f, items, drawn);
      });
      drawItems(v, items);
      if (vp.list.length === 1 && motions.length > 1) {
        // Side by side: each viewport names its clip (the legend is hidden).
        var m1 = vp.list[0];
        ctx.font = "bold 13px system-ui, sans-serif";
        ctx.fillStyle = m1.color;
        ctx.fillText(m1.label, vp.x + 12, vp.y + vp.h - 12);
        var lw = ctx.measureText(m1.label).width;
        ctx.font = "11px system-ui, sans-serif";
        ctx.fillStyle = "#555";
        ctx.fillText("#" + (frameOf(m1, state.time) + 1) + "  " + m1.meta,
                     vp.x + 20 + lw, vp.y + vp.h - 12);
      }
      if (vi > 0) {
        ctx.strokeStyle = "#c8c8c2";
        ctx.lineWidth = 1;
        ctx.strokeRect(vp.x + 0.5, vp.y + 0.5, vp.w - 1, vp.h - 1);
      }
      ctx.restore();
    });
    legend.style.display = state.layout === "side" && motions.length > 1 ? "none" : "block";
    draws++;
    updateReadouts();
  }

  // ------------------------------------------------------------------ timeline strip
  var STRIP_ROW = 5;
  function stripRows() {
    var rows = [];
    if (!state.contacts) return rows;
    motions.forEach(function (m) { m.contacts.forEach(function (c) { rows.push({ m: m, c: c }); }); });
    return rows;
  }

  function drawStrip() {
    var rows = stripRows(), dpr = window.devicePixelRatio || 1;
    var h = rows.length * STRIP_ROW;
    strip.style.height = h + "px";
    if (!h) return;
    var w = strip.clientWidth;
    strip.width = Math.round(w * dpr);
    strip.height = Math.round(h * dpr);
    sctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    sctx.clearRect(0, 0, w, h);
    var span = Math.max(duration, ftMin);
    rows.forEach(function (row, i) {
      sctx.fillStyle = "rgba(0,0,0,0.06)";
      sctx.fillRect(0, i * STRIP_ROW, w, STRIP_ROW - 1);
      sctx.fillStyle = row.m.color;
      row.c.runs.forEach(function (run) {
        var x0 = w * run[0] * row.m.ft / (span + ftMin), x1 = w * run[1] * row.m.ft / (span + ftMin);
        sctx.fillRect(x0, i * STRIP_ROW, Math.max(1, x1 - x0), STRIP_ROW - 1);
      });
    });
    var x = w * state.time / (span + ftMin);
    sctx.fillStyle = "#111";
    sctx.fillRect(Math.round(x), 0, 1, h);
  }

  // ------------------------------------------------------------------ readouts
  var legend = $("legend");
  var legendFrames = motions.map(function (m) {
    var item = document.createElement("div");
    item.className = "item";
    var sw = document.createElement("span");
    sw.className = "swatch";
    sw.style.background = m.color;
    var name = document.createElement("span");
    name.textContent = m.label;
    var meta = document.createElement("span");
    meta.className = "meta";
    meta.textContent = m.meta;
    var fr = document.createElement("span");
    fr.className = "frame";
    item.appendChild(sw); item.appendChild(name); item.appendChild(fr); item.appendChild(meta);
    legend.appendChild(item);
    return fr;
  });

  function updateReadouts() {
    var m0 = motions[0], f0 = frameOf(m0, state.time);
    clock.textContent = "frame " + (f0 + 1) + " / " + m0.T + " \u00b7 " + state.time.toFixed(3) + " s";
    motions.forEach(function (m, i) {
      legendFrames[i].textContent = "#" + (frameOf(m, state.time) + 1);
    });
    if (String(slider.value) !== String(state.step)) slider.value = state.step;
    $("play").textContent = state.playing ? "\u275a\u275a" : "\u25b6";
    drawStrip();
  }

  // ------------------------------------------------------------------ playback
  var lastTick = null, pending = false;

  function request() {
    if (!pending) { pending = true; requestAnimationFrame(tick); }
  }

  function setStep(k) {
    state.step = Math.max(0, Math.min(steps - 1, Math.round(k)));
    state.time = state.step * ftMin;
    request();
  }

  function tick(now) {
    pending = false;
    if (state.playing) {
      if (lastTick !== null) {
        var t = state.time + state.speed * (now - lastTick) / 1000;
        var period = duration + ftMin;
        if (t >= period) {
          if (state.loop) t = t % period;
          else { t = duration; state.playing = false; }
        }
        state.time = t;
        state.step = Math.min(steps - 1, Math.floor(t / ftMin + 1e-6));
      }
      lastTick = now;
    } else {
      lastTick = null;
    }
    draw();
    if (state.playing) request();
  }

  function setPlaying(on) {
    if (on && !state.loop && state.step >= steps - 1) setStep(0);
    state.playing = on;
    lastTick = null;
    request();
  }

  // ------------------------------------------------------------------ controls
  slider.max = String(steps - 1);
  slider.addEventListener("input", function () { state.playing = false; setStep(+slider.value); });
  $("play").addEventListener("click", function () { setPlaying(!state.playing); });

  var speedSel = $("speed");
  speedSel.addEventListener("change", function () { state.speed = +speedSel.value; });
  function bindCheck(id, key, after) {
    var box = $(id);
    box.checked = state[key];
    box.addEventListener("change", function () { state[key] = box.checked; if (after) after(); request(); });
    return box;
  }
  var loopBox = bindCheck("loop", "loop");
  var followBox = bindCheck("follow", "follow", function () { camera.pan = [0, 0, 0]; });
  var trailBox = bindCheck("trails", "trails");
  var contactBox = bindCheck("contacts", "contacts");
  if (!hasContacts) $("contacts-label").style.display = "none";
  var layoutSel = $("layout");
  layoutSel.value = state.layout;
  layoutSel.addEventListener("change", function () { state.layout = layoutSel.value; request(); });
  if (motions.length < 2) $("layout-label").style.display = "none";
  function toggleHelp() {
    state.help = !state.help;
    $("help").style.display = state.help ? "block" : "none";
  }
  $("help-button").addEventListener("click", toggleHelp);
  // One help row per camera preset, from the same table as the keys.
  data.cameras.forEach(function (c) {
    var row = document.createElement("tr"), key = document.createElement("td"), what = document.createElement("td");
    key.textContent = c.key;
    what.textContent = c.name + " camera: " + c.help;
    row.appendChild(key); row.appendChild(what);
    $("help-cameras").appendChild(row);
  });

  function toggle(box, key) { state[key] = !state[key]; box.checked = state[key]; request(); }

  document.addEventListener("keydown", function (e) {
    if (e.ctrlKey || e.metaKey || e.altKey) return;
    if (e.target && e.target.tagName === "SELECT") return;  // let menus use their keys
    var orbit = 5 * Math.PI / 180, handled = true;
    if (presetKeys.hasOwnProperty(e.key)) {
      applyPreset(presetKeys[e.key]);
      e.preventDefault();
      request();
      return;
    }
    switch (e.key) {
      case " ": setPlaying(!state.playing); break;
      case "ArrowLeft": state.playing = false; setStep(state.step - (e.shiftKey ? 10 : 1)); break;
      case "ArrowRight": state.playing = false; setStep(state.step + (e.shiftKey ? 10 : 1)); break;
      case "Home": state.playing = false; setStep(0); break;
      case "End": state.playing = false; setStep(steps - 1); break;
      case "a": case "A": camera.yaw -= orbit; break;
      case "d": case "D": camera.yaw += orbit; break;
      case "w": case "W": camera.pitch = clampPitch(camera.pitch + orbit); break;
      case "s": case "S": camera.pitch = clampPitch(camera.pitch - orbit); break;
      case "+": case "=": zoom(1 / 1.15); break;
      case "-": case "_": zoom(1.15); break;
      case "[": changeSpeed(-1); break;
      case "]": changeSpeed(1); break;
      case "l": case "L": toggle(loopBox, "loop"); break;
      case "f": case "F": toggle(followBox, "follow"); camera.pan = [0, 0, 0]; break;
      case "t": case "T": toggle(trailBox, "trails"); break;
      case "c": case "C": if (hasContacts) toggle(contactBox, "contacts"); break;
      case "v": case "V":
        if (motions.length > 1) {
          state.layout = state.layout === "side" ? "overlay" : "side";
          layoutSel.value = state.layout;
        }
        break;
      case "r": case "R": startCamera(); break;
      case "?": toggleHelp(); break;
      default: handled = false;
    }
    if (handled) { e.preventDefault(); request(); }
  });

  function changeSpeed(d) {
    var i = SPEEDS.indexOf(state.speed);
    if (i < 0) i = 3;
    state.speed = SPEEDS[Math.max(0, Math.min(SPEEDS.length - 1, i + d))];
    speedSel.value = String(state.speed);
  }
  function clampPitch(p) { return Math.max(-1.5, Math.min(1.5, p)); }
  function zoom(k) { camera.dist = Math.max(0.3, Math.min(500, camera.dist * k)); }

  // Mouse and touch: drag orbits, shift/right drag pans, the wheel zooms.
  var drag = null;
  canvas.addEventListener("contextmenu", function (e) { e.preventDefault(); });
  canvas.addEventListener("pointerdown", function (e) {
    canvas.focus();
    drag = { x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 2 };
    canvas.setPointerCapture(e.pointerId);
    canvas.classList.add("dragging");
  });
  canvas.addEventListener("pointermove", function (e) {
    if (drag) {
      var dx = e.clientX - drag.x, dy = e.clientY - drag.y;
      drag.x = e.clientX; drag.y = e.clientY;
      if (drag.pan) {
        var v = makeView([0, 0, 0], 0, 0, canvas.clientWidth, canvas.clientHeight);
        var s = camera.dist / v.focal;
        for (var a = 0; a < 3; a++) camera.pan[a] += s * (-dx * v.r[a] + dy * v.u[a]);
      } else {
        camera.yaw -= dx * 0.008;
        camera.pitch = clampPitch(camera.pitch + dy * 0.008);
      }
      request();
      return;
    }
    updateHover(e);
  });
  function endDrag(e) {
    if (!drag) return;
    drag = null;
    canvas.classList.remove("dragging");
    if (canvas.hasPointerCapture(e.pointerId)) canvas.releasePointerCapture(e.pointerId);
  }
  canvas.addEventListener("pointerup", endDrag);
  canvas.addEventListener("pointercancel", endDrag);
  canvas.addEventListener("pointerleave", function () { if (!drag) setHover(null); });
  canvas.addEventListener("wheel", function (e) {
    e.preventDefault();
    zoom(Math.exp(0.0015 * e.deltaY));
    request();
  }, { passive: false });

  function updateHover(e) {
    var rect = canvas.getBoundingClientRect(), x = e.clientX - rect.left, y = e.clientY - rect.top;
    var best = null, bestD = HOVER_PX * HOVER_PX;
    drawn.forEach(function (j) {
      var d = (j.x - x) * (j.x - x) + (j.y - y) * (j.y - y);
      // Nearest on screen; among equals the one nearer the camera.
      if (d < bestD || (best && d === bestD && j.depth < best.depth)) { best = j; bestD = d; }
    });
    setHover(best, x, y);
  }
  function setHover(j, x, y) {
    var same = (hover && j && hover.motion === j.motion && hover.joint === j.joint) || (!hover && !j);
    hover = j;
    if (j) {
      tip.textContent = (motions.length > 1 ? j.label + ": " : "") + j.name;
      tip.style.display = "block";
      tip.style.left = (x + 14) + "px";
      tip.style.top = (y + 10) + "px";
    } else {
      tip.style.display = "none";
    }
    if (!same) request();
  }

  // Clicking or dragging on the contact timeline seeks, like the slider.
  function seekStrip(e) {
    var r = strip.getBoundingClientRect();
    var frac = Math.max(0, Math.min(1, (e.clientX - r.left) / Math.max(1, r.width)));
    state.playing = false;
    setStep(frac * (duration + ftMin) / ftMin);
  }
  strip.addEventListener("pointerdown", function (e) {
    strip.setPointerCapture(e.pointerId);
    seekStrip(e);
  });
  strip.addEventListener("pointermove", function (e) {
    if (strip.hasPointerCapture(e.pointerId)) seekStrip(e);
  });

  window.addEventListener("resize", request);

  // URL fragment: #frame=N (1-based, of the first clip's rate), &play, &layout=side,
  // &camera=NAME (a preset), &yaw=deg, &pitch=deg, &dist=m, &follow=0, &trails=0,
  // &contacts=1. For links and screenshots of a chosen moment.
  function applyHash() {
    var q = {};
    location.hash.replace(/^#/, "").split("&").forEach(function (kv) {
      if (!kv) return;
      var i = kv.indexOf("=");
      q[decodeURIComponent(i < 0 ? kv : kv.slice(0, i))] = i < 0 ? "1" : decodeURIComponent(kv.slice(i + 1));
    });
    if (q.layout === "side" || q.layout === "overlay") { state.layout = q.layout; layoutSel.value = q.layout; }
    ["follow", "trails", "loop"].forEach(function (k) {
      if (k in q) { state[k] = q[k] !== "0"; $(k).checked = state[k]; }
    });
    if ("contacts" in q && hasContacts) { state.contacts = q.contacts !== "0"; contactBox.checked = state.contacts; }
    // The frame first: a preset is placed from the character at the frame shown.
    // The first step at which the first clip shows frame N (rounding to the nearest step
    // could land a hair before that frame starts when the clips' rates differ).
    if ("frame" in q && isFinite(+q.frame)) setStep(Math.ceil((+q.frame - 1) * motions[0].ft / ftMin - 1e-6));
    startCamera();
    if ("camera" in q && presets.hasOwnProperty(q.camera)) applyPreset(q.camera);
    if ("yaw" in q && isFinite(+q.yaw)) camera.yaw = +q.yaw * Math.PI / 180;
    if ("pitch" in q && isFinite(+q.pitch)) camera.pitch = clampPitch(+q.pitch * Math.PI / 180);
    if ("dist" in q && +q.dist > 0) camera.dist = +q.dist;
    if ("play" in q && q.play !== "0") state.playing = true;
  }
  window.addEventListener("hashchange", function () { applyHash(); request(); });

  applyHash();
  draw();  // the first frame synchronously, so --screenshot and --dump-dom see it
  if (state.playing) request();

  // A small read-only handle for scripts and tests.
  window.mocapView = {
    loadMs: performance.now(),       // page start to first frame drawn
    initMs: performance.now() - t0,  // decoding and first draw
    steps: steps,
    duration: duration,
    state: function () {
      return { step: state.step, time: state.time, playing: state.playing, layout: state.layout,
               speed: state.speed, loop: state.loop, follow: state.follow,
               contacts: state.contacts, draws: draws, preset: state.preset,
               frames: motions.map(function (m) { return frameOf(m, state.time); }),
               camera: { yaw: camera.yaw, pitch: camera.pitch, dist: camera.dist } };
    },
    joints: function () { return drawn.map(function (j) { return Object.assign({}, j); }); },
    hover: function () { return hover ? { motion: hover.motion, joint: hover.joint, name: hover.name } : null; },
  };
  document.documentElement.setAttribute("data-ready", "1");
})();
