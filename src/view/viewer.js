// filament plan viewer: WebGL 1, no libraries, no network. The page's
// JSON (#plan-data) holds the structure, the sequence, the robot's links
// (kinematic tree and hull triangles) and every joint waypoint (16-bit).
(function () {
  'use strict';
  var root = document.documentElement;
  var statusEl = document.getElementById('status');
  var errors = [];
  function fail(msg) {
    errors.push(String(msg));
    root.dataset.errors = errors.join(' | ');
    statusEl.textContent = 'error: ' + errors.join(' | ');
    statusEl.className = 'error';
  }
  window.addEventListener('error', function (e) { fail(e.message || e); });

  // ---- small linear algebra (column-major 4x4) ----
  function ident() { var m = new Float32Array(16); m[0] = m[5] = m[10] = m[15] = 1; return m; }
  function mul(a, b) {
    var o = new Float32Array(16);
    for (var c = 0; c < 4; c++) {
      for (var r = 0; r < 4; r++) {
        o[c * 4 + r] = a[r] * b[c * 4] + a[4 + r] * b[c * 4 + 1] + a[8 + r] * b[c * 4 + 2] + a[12 + r] * b[c * 4 + 3];
      }
    }
    return o;
  }
  function fromQT(x, y, z, w, tx, ty, tz) {
    var m = new Float32Array(16);
    m[0] = 1 - 2 * (y * y + z * z); m[1] = 2 * (x * y + z * w); m[2] = 2 * (x * z - y * w);
    m[4] = 2 * (x * y - z * w); m[5] = 1 - 2 * (x * x + z * z); m[6] = 2 * (y * z + x * w);
    m[8] = 2 * (x * z + y * w); m[9] = 2 * (y * z - x * w); m[10] = 1 - 2 * (x * x + y * y);
    m[12] = tx; m[13] = ty; m[14] = tz; m[15] = 1;
    return m;
  }
  function axisAngle(a, angle) {
    var s = Math.sin(angle / 2), c = Math.cos(angle / 2);
    var n = Math.hypot(a[0], a[1], a[2]) || 1;
    return fromQT(a[0] / n * s, a[1] / n * s, a[2] / n * s, c, 0, 0, 0);
  }
  function perspective(fovy, aspect, near, far) {
    var f = 1 / Math.tan(fovy / 2), m = new Float32Array(16);
    m[0] = f / aspect; m[5] = f; m[10] = (far + near) / (near - far); m[11] = -1;
    m[14] = 2 * far * near / (near - far);
    return m;
  }
  function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
  function cross(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }
  function norm(a) { var n = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / n, a[1] / n, a[2] / n]; }
  function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
  function lookAt(eye, target, up) {
    var f = norm(sub(target, eye)), s = norm(cross(f, up)), u = cross(s, f), m = ident();
    m[0] = s[0]; m[4] = s[1]; m[8] = s[2];
    m[1] = u[0]; m[5] = u[1]; m[9] = u[2];
    m[2] = -f[0]; m[6] = -f[1]; m[10] = -f[2];
    m[12] = -dot(s, eye); m[13] = -dot(u, eye); m[14] = dot(f, eye);
    return m;
  }
  function b64(s) {
    var bin = atob(s), u = new Uint8Array(bin.length);
    for (var i = 0; i < bin.length; i++) u[i] = bin.charCodeAt(i);
    return u;
  }
  // viridis, the same anchors as `filament render`.
  var VIRIDIS = [[68, 1, 84], [71, 44, 122], [59, 81, 139], [44, 113, 142], [33, 144, 141], [39, 173, 129], [92, 200, 99], [170, 220, 50], [253, 231, 37]];
  function viridis(t) {
    t = Math.min(1, Math.max(0, t || 0));
    var x = t * 8, i = Math.min(7, Math.floor(x)), f = x - i, a = VIRIDIS[i], b = VIRIDIS[i + 1];
    return [(a[0] + (b[0] - a[0]) * f) / 255, (a[1] + (b[1] - a[1]) * f) / 255, (a[2] + (b[2] - a[2]) * f) / 255];
  }
  function clock(s) {
    var h = Math.floor(s / 3600), m = Math.floor((s - 3600 * h) / 60), r = Math.floor(s - 3600 * h - 60 * m);
    return (h > 0 ? h + ':' + (m < 10 ? '0' : '') : '') + m + ':' + (r < 10 ? '0' : '') + r;
  }

  function main() {
    var D = JSON.parse(document.getElementById('plan-data').textContent);
    document.getElementById('name').textContent = D.name + ' — ' + (D.elements.length / 2) + ' bars' + (D.complete ? '' : ' (partial plan)');
    document.getElementById('sub').textContent = D.subtitle;

    // ---- robot: kinematic tree and forward kinematics ----
    var links = D.robot.links, L = links.length, tcp = D.robot.tcp;
    var origins = links.map(function (l) { var o = l.origin; return fromQT(o[3], o[4], o[5], o[6], o[0], o[1], o[2]); });
    function fk(q) {
      var out = new Array(L);
      for (var i = 0; i < L; i++) {
        var l = links[i];
        if (l.parent < 0) { out[i] = ident(); continue; }
        var m = mul(out[l.parent], origins[i]);
        if (l.joint >= 0) m = mul(m, axisAngle(l.axis, q[l.joint]));
        out[i] = m;
      }
      return out;
    }
    function tcpOf(q) { var p = fk(q)[tcp]; return [p[12], p[13], p[14]]; }

    // ---- joint waypoints and the timeline ----
    var raw = b64(D.path), dv = new DataView(raw.buffer), W = raw.length / 12;
    var Q = new Float64Array(W * 6);
    for (var i = 0; i < W * 6; i++) {
      var k = i % 6;
      Q[i] = D.q_lo[k] + (dv.getInt16(2 * i, true) + 32768) / 65535 * (D.q_hi[k] - D.q_lo[k]);
    }
    function qAt(w) { return [Q[6 * w], Q[6 * w + 1], Q[6 * w + 2], Q[6 * w + 3], Q[6 * w + 4], Q[6 * w + 5]]; }
    var kinds = D.motions.kind, melem = D.motions.element, counts = D.motions.waypoints, M = kinds.length;
    var KIND = ['transit', 'approach', 'extrusion', 'retreat'];
    var KIND_COLOUR = ['#e67e22', '#2e86c1', '#c0392b', '#2e86c1'];
    // Playback speeds: joints at most 1 rad/s; the TCP at 10 mm/s while
    // extruding, 20 mm/s on approach and retreat, 250 mm/s in transit.
    var LINEAR = [0.25, 0.02, 0.01, 0.02];
    var TCP = new Float32Array(W * 3);
    for (var w = 0; w < W; w++) { var p = tcpOf(qAt(w)); TCP[3 * w] = p[0]; TCP[3 * w + 1] = p[1]; TCP[3 * w + 2] = p[2]; }
    var mFirst = new Int32Array(M + 1), wTime = new Float64Array(W), mStart = new Float64Array(M), mEnd = new Float64Array(M);
    var t = 0, idx = 0, extrusionEnds = [], barOrder = [], barFrom = [];
    var seq = D.sequence, fromOf = {};
    for (var s = 0; s < seq.length; s += 3) fromOf[seq[s]] = seq[s + 1];
    for (var m = 0; m < M; m++) {
      mFirst[m] = idx; mStart[m] = t;
      for (var j = 0; j < counts[m]; j++, idx++) {
        if (j > 0) {
          var dq = 0;
          for (var k2 = 0; k2 < 6; k2++) dq = Math.max(dq, Math.abs(Q[6 * idx + k2] - Q[6 * (idx - 1) + k2]));
          var dx = Math.hypot(TCP[3 * idx] - TCP[3 * idx - 3], TCP[3 * idx + 1] - TCP[3 * idx - 2], TCP[3 * idx + 2] - TCP[3 * idx - 1]);
          t += Math.max(dq / 1.0, dx / LINEAR[kinds[m]], 0.002);
        }
        wTime[idx] = t;
      }
      mEnd[m] = t;
      if (kinds[m] === 2) { extrusionEnds.push(t); barOrder.push(melem[m]); barFrom.push(fromOf[melem[m]]); }
    }
    mFirst[M] = idx;
    // Real print times (default speeds) replace the playback model when the
    // page carries them.
    var real = !!D.time_steps_ms;
    if (real) {
      var steps = b64(D.time_steps_ms), sv = new DataView(steps.buffer), acc = 0;
      for (var w3 = 0; w3 < W; w3++) { acc += sv.getUint16(2 * w3, true) / 1000; wTime[w3] = acc; }
      extrusionEnds = [];
      for (var m3 = 0; m3 < M; m3++) {
        mStart[m3] = wTime[mFirst[m3]];
        mEnd[m3] = wTime[Math.max(mFirst[m3], mFirst[m3 + 1] - 1)];
        if (kinds[m3] === 2) extrusionEnds.push(mEnd[m3]);
      }
      t = M > 0 ? mEnd[M - 1] : 0;
    }
    var T = t, nBars = D.elements.length / 2;

    // ---- GL ----
    var canvas = document.getElementById('view');
    var gl = canvas.getContext('webgl', { antialias: true, preserveDrawingBuffer: true });
    if (!gl) throw new Error('WebGL is not available in this browser');
    function shader(type, src) {
      var sh = gl.createShader(type); gl.shaderSource(sh, src); gl.compileShader(sh);
      if (!gl.getShaderParameter(sh, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(sh));
      return sh;
    }
    function program(vs, fs) {
      var p = gl.createProgram();
      gl.attachShader(p, shader(gl.VERTEX_SHADER, vs)); gl.attachShader(p, shader(gl.FRAGMENT_SHADER, fs));
      gl.linkProgram(p);
      if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(p));
      return p;
    }
    var lineProg = program(
      'attribute vec3 p; attribute vec3 c; uniform mat4 mvp; varying vec3 vc; void main(){ gl_Position = mvp * vec4(p, 1.0); vc = c; }',
      'precision mediump float; varying vec3 vc; void main(){ gl_FragColor = vec4(vc, 1.0); }');
    var meshProg = program(
      'attribute vec3 p; attribute vec3 n; uniform mat4 vp; uniform mat4 model; varying vec3 vn; void main(){ vn = mat3(model) * n; gl_Position = vp * model * vec4(p, 1.0); }',
      'precision mediump float; uniform vec3 col; uniform vec3 light; varying vec3 vn; void main(){ float d = abs(dot(normalize(vn), light)); gl_FragColor = vec4(col * (0.4 + 0.6 * d), 1.0); }');
    var LP = gl.getAttribLocation(lineProg, 'p'), LC = gl.getAttribLocation(lineProg, 'c'), LMVP = gl.getUniformLocation(lineProg, 'mvp');
    var MP = gl.getAttribLocation(meshProg, 'p'), MN = gl.getAttribLocation(meshProg, 'n');
    var MVP_ = gl.getUniformLocation(meshProg, 'vp'), MMODEL = gl.getUniformLocation(meshProg, 'model');
    var MCOL = gl.getUniformLocation(meshProg, 'col'), MLIGHT = gl.getUniformLocation(meshProg, 'light');
    function buffer(data) { var b = gl.createBuffer(); gl.bindBuffer(gl.ARRAY_BUFFER, b); gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW); return b; }

    // Bars: printed ones in print order (coloured), and every bar as a grey
    // ghost in the same order followed by those the plan never prints.
    var N = D.nodes;
    function node(n) { return [N[3 * n], N[3 * n + 1], N[3 * n + 2]]; }
    var inOrder = {}, ghostOrder = barOrder.slice();
    barOrder.forEach(function (e) { inOrder[e] = true; });
    for (var e = 0; e < nBars; e++) if (!inOrder[e]) ghostOrder.push(e);
    var barPos = new Float32Array(ghostOrder.length * 6), barCol = new Float32Array(barOrder.length * 6);
    ghostOrder.forEach(function (e, i) {
      var a = node(D.elements[2 * e]), b = node(D.elements[2 * e + 1]);
      barPos.set(a, 6 * i); barPos.set(b, 6 * i + 3);
      if (i < barOrder.length) { var c = viridis(i / Math.max(1, barOrder.length - 1)); barCol.set(c, 6 * i); barCol.set(c, 6 * i + 3); }
    });
    var barPosBuf = buffer(barPos), barColBuf = buffer(barCol.length ? barCol : new Float32Array(6));

    // Ground nodes as small crosses; the floor as a grid around the structure.
    var lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    function grow(p) { for (var k = 0; k < 3; k++) { lo[k] = Math.min(lo[k], p[k]); hi[k] = Math.max(hi[k], p[k]); } }
    for (var n = 0; n < N.length / 3; n++) grow(node(n));
    var structLo = lo.slice(), structHi = hi.slice();
    var initialPoses = fk(W > 0 ? qAt(0) : [0, 0, 0, 0, 0, 0]);
    initialPoses.forEach(function (m) { grow([m[12], m[13], m[14]]); });
    var size = Math.max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], 0.2);
    var grid = [], step = Math.pow(10, Math.floor(Math.log10(size / 4)));
    var gx0 = Math.floor((lo[0] - 0.1 * size) / step) * step, gx1 = Math.ceil((hi[0] + 0.1 * size) / step) * step;
    var gy0 = Math.floor((lo[1] - 0.1 * size) / step) * step, gy1 = Math.ceil((hi[1] + 0.1 * size) / step) * step;
    for (var gx = gx0; gx <= gx1 + 1e-9; gx += step) grid.push(gx, gy0, 0, gx, gy1, 0);
    for (var gy = gy0; gy <= gy1 + 1e-9; gy += step) grid.push(gx0, gy, 0, gx1, gy, 0);
    var r = 0.006 * size;
    D.grounded.forEach(function (g) { var p = node(g); grid.push(p[0] - r, p[1], p[2], p[0] + r, p[1], p[2], p[0], p[1] - r, p[2], p[0], p[1] + r, p[2]); });
    var gridBuf = buffer(new Float32Array(grid)), gridCount = grid.length / 3, groundFrom = (grid.length - D.grounded.length * 12) / 3;

    // Transits as the tool path: the TCP along each joint-space segment, 8 samples a segment.
    var pathPts = [], pathRange = new Int32Array(2 * M);
    for (var m2 = 0; m2 < M; m2++) {
      pathRange[2 * m2] = pathPts.length / 3;
      if (kinds[m2] === 0) {
        for (var w2 = mFirst[m2]; w2 + 1 < mFirst[m2 + 1]; w2++) {
          var qa = qAt(w2), qb = qAt(w2 + 1), prev = tcpOf(qa);
          for (var sI = 1; sI <= 8; sI++) {
            var f = sI / 8, qs = qa.map(function (v, k) { return v + (qb[k] - v) * f; }), cur = tcpOf(qs);
            pathPts.push(prev[0], prev[1], prev[2], cur[0], cur[1], cur[2]); prev = cur;
          }
        }
      }
      pathRange[2 * m2 + 1] = pathPts.length / 3;
    }
    var pathBuf = buffer(new Float32Array(pathPts.length ? pathPts : [0, 0, 0]));
    var liveBuf = gl.createBuffer();

    // Robot links: hull triangles with flat normals.
    var afterFlange = links.map(function () { return false; });
    var meshes = links.map(function (l, i) {
      afterFlange[i] = l.joint === 5 || (l.parent >= 0 && afterFlange[l.parent]);
      var bytes = b64(l.mesh);
      if (bytes.length === 0) return null;
      var pos = new Float32Array(bytes.buffer), nrm = new Float32Array(pos.length);
      for (var t3 = 0; t3 < pos.length; t3 += 9) {
        var a = [pos[t3], pos[t3 + 1], pos[t3 + 2]], b = [pos[t3 + 3], pos[t3 + 4], pos[t3 + 5]], c = [pos[t3 + 6], pos[t3 + 7], pos[t3 + 8]];
        var nn = norm(cross(sub(b, a), sub(c, a)));
        for (var v = 0; v < 3; v++) nrm.set(nn, t3 + 3 * v);
      }
      var colour = /base/.test(l.name) && l.parent <= 0 ? [0.35, 0.35, 0.38] : afterFlange[i] ? [0.62, 0.66, 0.72] : [0.96, 0.55, 0.16];
      return { pos: buffer(pos), nrm: buffer(nrm), count: pos.length / 3, colour: colour };
    });

    // ---- camera ----
    // Aim near the structure (what a user looks at) with the robot in view:
    // the target 30 % of the way to the scene's centre, far enough for both.
    var structSize = Math.max(structHi[0] - structLo[0], structHi[1] - structLo[1], structHi[2] - structLo[2], 0.05);
    var centre = [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2];
    var sc = [(structLo[0] + structHi[0]) / 2, (structLo[1] + structHi[1]) / 2, (structLo[2] + structHi[2]) / 2];
    var cam = { target: sc.map(function (v, k) { return v + 0.3 * (centre[k] - v); }), dist: Math.max(2.5 * structSize, 1.5 * size), yaw: -1.0, pitch: 0.42 };
    function eye() {
      return [cam.target[0] + cam.dist * Math.cos(cam.pitch) * Math.cos(cam.yaw), cam.target[1] + cam.dist * Math.cos(cam.pitch) * Math.sin(cam.yaw), cam.target[2] + cam.dist * Math.sin(cam.pitch)];
    }

    // ---- state and controls ----
    var simT = 0, playing = true, speed = 20, dirty = true, last = null, dragging = false;
    var playBtn = document.getElementById('play'), scrub = document.getElementById('scrub');
    var speedSel = document.getElementById('speed'), clockEl = document.getElementById('clock'), nowEl = document.getElementById('now');
    function setPlaying(p) { playing = p; playBtn.textContent = p ? 'pause' : 'play'; dirty = true; }
    playBtn.addEventListener('click', function () { if (!playing && simT >= T) simT = 0; setPlaying(!playing); });
    speedSel.addEventListener('change', function () { speed = Number(speedSel.value); });
    scrub.addEventListener('input', function () { simT = Number(scrub.value) / 100000 * T; setPlaying(false); });
    function timeAfterBar(k) { return k <= 0 || extrusionEnds.length === 0 ? 0 : extrusionEnds[Math.min(k, extrusionEnds.length) - 1]; }
    function printedAt(time) { var a = 0, b = extrusionEnds.length; while (a < b) { var c = (a + b) >> 1; if (extrusionEnds[c] <= time) a = c + 1; else b = c; } return a; }
    function fromHash() {
      var mm = /step=(\d+)/.exec(location.hash);
      if (mm) { simT = timeAfterBar(Number(mm[1])); setPlaying(false); }
    }
    window.addEventListener('hashchange', fromHash);
    fromHash();
    document.addEventListener('keydown', function (ev) {
      if (ev.key === ' ') { ev.preventDefault(); playBtn.click(); }
      if (ev.key === 'ArrowRight' || ev.key === 'ArrowLeft') {
        var k = printedAt(simT) + (ev.key === 'ArrowRight' ? 1 : -1);
        simT = timeAfterBar(Math.max(0, k)); setPlaying(false);
      }
    });
    canvas.addEventListener('pointerdown', function (ev) { dragging = { x: ev.clientX, y: ev.clientY, pan: ev.shiftKey || ev.button !== 0 }; canvas.setPointerCapture(ev.pointerId); });
    canvas.addEventListener('pointerup', function () { dragging = false; });
    canvas.addEventListener('contextmenu', function (ev) { ev.preventDefault(); });
    canvas.addEventListener('pointermove', function (ev) {
      if (!dragging) return;
      var dx = ev.clientX - dragging.x, dy = ev.clientY - dragging.y;
      dragging.x = ev.clientX; dragging.y = ev.clientY;
      if (dragging.pan) {
        var f = norm(sub(cam.target, eye())), sv = norm(cross(f, [0, 0, 1])), uv = cross(sv, f), k = cam.dist * 0.0015;
        for (var a = 0; a < 3; a++) cam.target[a] += (-dx * sv[a] + dy * uv[a]) * k;
      } else {
        cam.yaw -= dx * 0.008; cam.pitch = Math.max(-1.5, Math.min(1.5, cam.pitch + dy * 0.008));
      }
      dirty = true;
    });
    canvas.addEventListener('wheel', function (ev) { ev.preventDefault(); cam.dist *= Math.exp(ev.deltaY * 0.001); dirty = true; }, { passive: false });

    // Where the plan is at `time`: motion, interpolated configuration.
    function stateAt(time) {
      var a = 0, b = M - 1;
      while (a < b) { var c = (a + b + 1) >> 1; if (mStart[c] <= time) a = c; else b = c - 1; }
      var m = a, w0 = mFirst[m], w1 = mFirst[m + 1] - 1;
      var x = w0, y = w1;
      while (x < y) { var z = (x + y + 1) >> 1; if (wTime[z] <= time) x = z; else y = z - 1; }
      var q = qAt(x);
      if (x < w1 && wTime[x + 1] > wTime[x]) {
        var f = Math.min(1, Math.max(0, (time - wTime[x]) / (wTime[x + 1] - wTime[x]))), q2 = qAt(x + 1);
        q = q.map(function (v, k) { return v + (q2[k] - v) * f; });
      }
      return { motion: m, q: q };
    }

    function lines(buf, colBuf, first, count, colour, mvp) {
      if (count <= 0) return;
      gl.useProgram(lineProg); gl.uniformMatrix4fv(LMVP, false, mvp);
      gl.bindBuffer(gl.ARRAY_BUFFER, buf); gl.enableVertexAttribArray(LP); gl.vertexAttribPointer(LP, 3, gl.FLOAT, false, 0, 0);
      if (colBuf) { gl.bindBuffer(gl.ARRAY_BUFFER, colBuf); gl.enableVertexAttribArray(LC); gl.vertexAttribPointer(LC, 3, gl.FLOAT, false, 0, 0); }
      else { gl.disableVertexAttribArray(LC); gl.vertexAttrib3f(LC, colour[0], colour[1], colour[2]); }
      gl.drawArrays(gl.LINES, first, count);
    }

    function draw() {
      var dpr = window.devicePixelRatio || 1, cw = Math.max(1, Math.round(canvas.clientWidth * dpr)), ch = Math.max(1, Math.round(canvas.clientHeight * dpr));
      if (canvas.width !== cw || canvas.height !== ch) { canvas.width = cw; canvas.height = ch; }
      gl.viewport(0, 0, cw, ch);
      gl.clearColor(0.957, 0.957, 0.949, 1); gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
      gl.enable(gl.DEPTH_TEST); gl.depthFunc(gl.LEQUAL);
      var e = eye(), view = lookAt(e, cam.target, [0, 0, 1]);
      var vp = mul(perspective(0.7, cw / ch, cam.dist / 200, cam.dist * 50), view);
      var st = M > 0 ? stateAt(simT) : { motion: -1, q: [0, 0, 0, 0, 0, 0] };
      var k = printedAt(simT);
      lines(gridBuf, null, 0, groundFrom, [0.82, 0.82, 0.8], vp);
      lines(gridBuf, null, groundFrom, gridCount - groundFrom, [0.1, 0.1, 0.1], vp);
      lines(barPosBuf, null, 2 * k, 2 * (ghostOrder.length - k), [0.8, 0.8, 0.8], vp);
      lines(barPosBuf, barColBuf, 0, 2 * k, null, vp);
      var poses = fk(st.q), tip = [poses[tcp][12], poses[tcp][13], poses[tcp][14]];
      var m = st.motion, kind = m >= 0 ? kinds[m] : 0;
      if (m >= 0 && kind === 2 && k < barOrder.length && barOrder[k] === melem[m]) {
        gl.bindBuffer(gl.ARRAY_BUFFER, liveBuf);
        gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(node(barFrom[k]).concat(tip)), gl.DYNAMIC_DRAW);
        lines(liveBuf, null, 0, 2, [0.85, 0.1, 0.1], vp);
      }
      if (m >= 0 && kind === 0) lines(pathBuf, null, pathRange[2 * m], pathRange[2 * m + 1] - pathRange[2 * m], [0.9, 0.45, 0.05], vp);
      gl.useProgram(meshProg); gl.uniformMatrix4fv(MVP_, false, vp);
      var light = norm(sub(e, cam.target)); light = norm([light[0] + 0.3, light[1] - 0.2, light[2] + 0.5]);
      gl.uniform3f(MLIGHT, light[0], light[1], light[2]);
      meshes.forEach(function (mesh, i) {
        if (!mesh) return;
        gl.uniformMatrix4fv(MMODEL, false, poses[i]); gl.uniform3fv(MCOL, mesh.colour);
        gl.bindBuffer(gl.ARRAY_BUFFER, mesh.pos); gl.enableVertexAttribArray(MP); gl.vertexAttribPointer(MP, 3, gl.FLOAT, false, 0, 0);
        gl.bindBuffer(gl.ARRAY_BUFFER, mesh.nrm); gl.enableVertexAttribArray(MN); gl.vertexAttribPointer(MN, 3, gl.FLOAT, false, 0, 0);
        gl.drawArrays(gl.TRIANGLES, 0, mesh.count);
      });
      gl.disableVertexAttribArray(MN);
      // HUD
      var label = m < 0 ? 'no motions' : KIND[kind] + (melem[m] >= 0 ? ' · bar ' + melem[m] : kind === 0 && m + 1 < M && melem[m + 1] >= 0 ? ' → bar ' + melem[m + 1] : '');
      nowEl.innerHTML = '';
      var badge = document.createElement('span'); badge.className = 'kind'; badge.style.background = m < 0 ? '#777' : KIND_COLOUR[kind]; badge.textContent = m < 0 ? '—' : KIND[kind];
      nowEl.appendChild(badge);
      var what = m < 0 ? '' : label.slice(KIND[kind].length).replace(/^ · /, '');
      nowEl.appendChild(document.createTextNode((what ? what + ' · ' : '') + 'printed ' + k + ' / ' + nBars + ' bars · motion ' + (m + 1) + ' / ' + M));
      clockEl.textContent = (real ? 'print time ' : 'playback ') + clock(simT) + ' / ' + clock(T);
      scrub.value = String(T > 0 ? Math.round(simT / T * 100000) : 0);
      root.dataset.step = String(k); root.dataset.motion = String(m); root.dataset.kind = m < 0 ? '' : KIND[kind];
      dirty = false;
    }

    function frame(now) {
      if (last !== null && playing) {
        simT += (now - last) / 1000 * speed;
        if (simT >= T) { simT = T; setPlaying(false); }
        dirty = true;
      }
      last = now;
      if (dirty) draw();
      requestAnimationFrame(frame);
    }

    draw();
    // What a test (or a curious user) can read off the page.
    var px = new Uint8Array(canvas.width * canvas.height * 4), drawn = 0;
    gl.readPixels(0, 0, canvas.width, canvas.height, gl.RGBA, gl.UNSIGNED_BYTE, px);
    for (var q = 0; q < px.length; q += 16) {
      if (Math.abs(px[q] - 244) + Math.abs(px[q + 1] - 244) + Math.abs(px[q + 2] - 242) > 24) drawn++;
    }
    root.dataset.drawnPixels = String(drawn * 4);
    // Milliseconds since navigation started, to the first frame drawn.
    root.dataset.loadMs = String(Math.round(performance.now()));
    root.dataset.bars = String(nBars); root.dataset.motions = String(M);
    root.dataset.ready = '1';
    statusEl.textContent = 'ready in ' + root.dataset.loadMs + ' ms · ' + M + ' motions';
    requestAnimationFrame(frame);
  }
  try { main(); } catch (e) { fail(e && e.message ? e.message : e); }
})();
