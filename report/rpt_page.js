/* rpt_page.js - the interactive parts of report.html: animated mode shapes
 * on the spider, the stabilisation diagram to pick poles from (with the
 * `ema identify` command that reproduces the edited selection) and the FRF
 * viewer.  Plain DOM, SVG and canvas; no library, no network.  Its data is
 * the JSON block #ema-data that rpt_live.c writes.
 */
(function () {
  'use strict';
  var D = JSON.parse(document.getElementById('ema-data').textContent);
  var NS = 'http://www.w3.org/2000/svg';
  var GROUP_COLOUR = ['#1f77b4', '#ff7f0e', '#2ca02c', '#d62728', '#9467bd', '#8c564b',
                      '#e377c2', '#bcbd22', '#7a5c2e', '#a07f4f', '#555555'];

  function svg(tag, attrs, parent) {
    var e = document.createElementNS(NS, tag);
    for (var k in attrs) e.setAttribute(k, attrs[k]);
    if (parent) parent.appendChild(e);
    return e;
  }
  function html(tag, attrs, parent, text) {
    var e = document.createElement(tag);
    for (var k in attrs) e.setAttribute(k, attrs[k]);
    if (text !== undefined) e.textContent = text;
    if (parent) parent.appendChild(e);
    return e;
  }
  function fix(v, d) { return v === null || v === undefined || !isFinite(v) ? '\u2013' : v.toFixed(d); }

  /* ---- skeleton: legs from the body to the claw, the two body parts ---- */

  function dist2(a, b) { var dx = a.x - b.x, dy = a.y - b.y; return dx * dx + dy * dy; }

  function hull(idx) {               /* convex hull (monotone chain) of geo points */
    var p = idx.slice().sort(function (a, b) {
      return D.geo[a].x - D.geo[b].x || D.geo[a].y - D.geo[b].y; });
    if (p.length < 3) return p;
    function cross(o, a, b) {
      var O = D.geo[o], A = D.geo[a], B = D.geo[b];
      return (A.x - O.x) * (B.y - O.y) - (A.y - O.y) * (B.x - O.x);
    }
    var lo = [], up = [], i;
    for (i = 0; i < p.length; i++) {
      while (lo.length >= 2 && cross(lo[lo.length - 2], lo[lo.length - 1], p[i]) <= 0) lo.pop();
      lo.push(p[i]);
    }
    for (i = p.length - 1; i >= 0; i--) {
      while (up.length >= 2 && cross(up[up.length - 2], up[up.length - 1], p[i]) <= 0) up.pop();
      up.push(p[i]);
    }
    return lo.slice(0, -1).concat(up.slice(0, -1));
  }

  function nearest(list, q) {
    var best = -1;
    list.forEach(function (j) { if (best < 0 || dist2(D.geo[j], q) < dist2(D.geo[best], q)) best = j; });
    return best;
  }

  var SK = (function () {
    var groups = [], g, i;
    for (g = 0; g < 11; g++) groups.push([]);
    D.geo.forEach(function (p, k) { groups[p.g].push(k); });
    var body = groups[8].length ? groups[8] : groups[9];
    var centre = {x: 0, y: 0};
    (body.length ? body : D.geo.map(function (p, k) { return k; })).forEach(function (k) {
      centre.x += D.geo[k].x; centre.y += D.geo[k].y; });
    var nb = body.length || D.geo.length || 1;
    centre.x /= nb; centre.y /= nb;
    var lines = [];
    for (g = 0; g < 8; g++) {
      if (!groups[g].length) continue;
      var leg = groups[g].slice().sort(function (a, b) {
        return dist2(D.geo[a], centre) - dist2(D.geo[b], centre); });
      var root = groups[8].length ? nearest(groups[8], D.geo[leg[0]]) : -1;
      lines.push({g: g, pts: root >= 0 ? [root].concat(leg) : leg});
    }
    if (groups[8].length && groups[9].length) {   /* the pedicel */
      var a = nearest(groups[9], centre), k = nearest(groups[8], D.geo[a]);
      lines.push({g: 9, pts: [k, a]});
    }
    /* a point without a record moves with the nearest measured point of its group */
    var src = D.geo.map(function (p, k) {
      if (p.i >= 0) return p.i;
      var cand = groups[p.g].filter(function (j) { return D.geo[j].i >= 0; });
      var j = nearest(cand, p);
      return j >= 0 ? D.geo[j].i : -1;
    });
    var span = 1;
    D.geo.forEach(function (p) { span = Math.max(span, Math.abs(p.x), Math.abs(p.y)); });
    return {lines: lines, hulls: [hull(groups[8]), hull(groups[9])], src: src, span: span};
  })();

  /* ---- shapes: identified, and the models' aligned onto it ---- */

  function aligned(model, ident) {     /* alpha = (m^H id) / (m^H m), least squares */
    var nr = 0, ni = 0, dd = 0, out = [], k;
    for (k = 0; k < model.length; k += 2) {
      var mr = model[k], mi = model[k + 1], ir = ident[k], ii = ident[k + 1];
      nr += mr * ir + mi * ii; ni += mr * ii - mi * ir; dd += mr * mr + mi * mi;
    }
    if (!(dd > 0)) return model;
    var ar = nr / dd, ai = ni / dd;
    for (k = 0; k < model.length; k += 2)
      out.push(ar * model[k] - ai * model[k + 1], ar * model[k + 1] + ai * model[k]);
    return out;
  }

  function mac(a, b) {
    var nr = 0, ni = 0, aa = 0, bb = 0;
    for (var k = 0; k < a.length; k += 2) {
      nr += a[k] * b[k] + a[k + 1] * b[k + 1]; ni += a[k] * b[k + 1] - a[k + 1] * b[k];
      aa += a[k] * a[k] + a[k + 1] * a[k + 1]; bb += b[k] * b[k] + b[k + 1] * b[k + 1];
    }
    return aa > 0 && bb > 0 ? (nr * nr + ni * ni) / (aa * bb) : 0;
  }

  /* ---- projection ---- */

  function projector(view, W, H, span) {
    var az = -0.5, el = 0.42, cd = 5 * span;
    var f = function (x, y, z) {
      if (view === 'side') return [y, z, 1];
      if (view === 'front') return [x, z, 1];
      var xr = x * Math.cos(az) - y * Math.sin(az), yr = x * Math.sin(az) + y * Math.cos(az);
      var depth = yr * Math.cos(el) + z * Math.sin(el);
      var v = z * Math.cos(el) - yr * Math.sin(el);
      var s = cd / (cd + depth);
      return [xr * s, v * s, s];
    };
    var lo = [Infinity, Infinity], hi = [-Infinity, -Infinity];
    D.geo.forEach(function (p) {
      [-0.5 * span, 0.5 * span].forEach(function (dz) {
        var q = f(p.x, p.y, p.z + dz);
        lo[0] = Math.min(lo[0], q[0]); hi[0] = Math.max(hi[0], q[0]);
        lo[1] = Math.min(lo[1], q[1]); hi[1] = Math.max(hi[1], q[1]);
      });
    });
    var sc = Math.min((W - 20) / Math.max(hi[0] - lo[0], 1e-9), (H - 20) / Math.max(hi[1] - lo[1], 1e-9));
    var cx = (lo[0] + hi[0]) / 2, cy = (lo[1] + hi[1]) / 2;
    return function (x, y, z) {
      var q = f(x, y, z);
      return [W / 2 + sc * (q[0] - cx), H / 2 - sc * (q[1] - cy), q[2]];
    };
  }

  /* ---- animation ---- */

  var anim = {mode: 0, phase: 0, speed: 0.5, amp: 0.4, view: 'persp', playing: true,
              frames: 0, panels: []};
  window.emaAnim = anim;

  function drawPanel(pn) {
    var ctx = pn.ctx, W = pn.canvas.width, H = pn.canvas.height;
    ctx.fillStyle = '#ffffff';
    ctx.fillRect(0, 0, W, H);
    var sh = pn.shape;
    if (!sh) {
      ctx.fillStyle = '#888'; ctx.font = '13px sans-serif';
      ctx.fillText('no paired mode', W / 2 - 45, H / 2);
      return;
    }
    var c = Math.cos(anim.phase), s = Math.sin(anim.phase), scale = anim.amp * 0.5 * SK.span;
    var P = D.geo.map(function (p, k) {
      var i = SK.src[k], d = 0;
      if (i >= 0) d = scale * (sh[2 * i] * c - sh[2 * i + 1] * s);
      return pn.proj(p.x, p.y, p.z + d);
    });
    var R = D.geo.map(function (p) { return pn.proj(p.x, p.y, p.z); });
    if (pn.plate) {                  /* the shaker plate under the spider, for depth */
      ctx.beginPath();
      pn.plate.forEach(function (q, j) { if (j) ctx.lineTo(q[0], q[1]); else ctx.moveTo(q[0], q[1]); });
      ctx.closePath();
      ctx.fillStyle = '#f3f3ef'; ctx.fill(); ctx.strokeStyle = '#d8d8d0'; ctx.stroke();
    }
    ctx.lineWidth = 1; ctx.strokeStyle = '#dddddd';
    SK.lines.forEach(function (l) {
      ctx.beginPath();
      l.pts.forEach(function (k, j) { if (j) ctx.lineTo(R[k][0], R[k][1]); else ctx.moveTo(R[k][0], R[k][1]); });
      ctx.stroke();
    });
    SK.hulls.forEach(function (hl, b) {
      if (hl.length < 3) return;
      ctx.beginPath();
      hl.forEach(function (k, j) { if (j) ctx.lineTo(P[k][0], P[k][1]); else ctx.moveTo(P[k][0], P[k][1]); });
      ctx.closePath();
      ctx.fillStyle = b ? 'rgba(160,127,79,0.45)' : 'rgba(122,92,46,0.45)';
      ctx.fill(); ctx.strokeStyle = '#5a4420'; ctx.stroke();
    });
    ctx.lineWidth = 2.2;
    SK.lines.forEach(function (l) {
      ctx.strokeStyle = GROUP_COLOUR[l.g];
      ctx.beginPath();
      l.pts.forEach(function (k, j) { if (j) ctx.lineTo(P[k][0], P[k][1]); else ctx.moveTo(P[k][0], P[k][1]); });
      ctx.stroke();
    });
    D.geo.forEach(function (p, k) {
      ctx.fillStyle = p.i >= 0 ? GROUP_COLOUR[p.g] : '#999999';
      ctx.beginPath(); ctx.arc(P[k][0], P[k][1], p.i >= 0 ? 2.6 : 1.8, 0, 2 * Math.PI); ctx.fill();
    });
  }

  function frame(t) {
    if (anim.last === undefined) anim.last = t;
    var dt = Math.min(0.1, Math.max(0, (t - anim.last) / 1000));
    anim.last = t;
    if (anim.playing) anim.phase = (anim.phase + 2 * Math.PI * anim.speed * dt) % (2 * Math.PI);
    anim.panels.forEach(drawPanel);
    anim.frames++;
    window.requestAnimationFrame(frame);
  }

  function buildPanels() {
    var box = document.getElementById('shape-panels');
    box.textContent = '';
    anim.panels = [];
    var m = D.modes[anim.mode];
    if (!m) return;
    D.models.forEach(function (mod, k) {
      var mm = k === 0 ? m : mod.modes[anim.mode];
      var div = html('div', {'class': 'panel'}, box);
      var sh = k === 0 ? m.sh : mm ? aligned(mm.sh, m.sh) : null;
      var title = (k === 0 ? 'identified' : mod.label) + ': ';
      title += mm ? fix(mm.f, 2) + ' Hz, \u03b6 ' + fix(mm.z, 3) : 'not paired';
      if (k > 0 && mm) title += ', MAC ' + fix(mac(mm.sh, m.sh), 2);
      if (k === 0) title += ', MPC ' + fix(m.mpc, 2);
      html('div', {}, div, title);
      var cv = html('canvas', {width: 430, height: 330, id: 'shape-canvas-' + k}, div);
      var proj = projector(anim.view, 430, 330, SK.span), e = 0.85 * SK.span;
      anim.panels.push({canvas: cv, ctx: cv.getContext('2d'), shape: sh, proj: proj,
                        plate: anim.view === 'persp' ? [[-e, -e], [e, -e], [e, e], [-e, e]].map(
                          function (q) { return proj(q[0], q[1], 0); }) : null});
    });
  }

  function setupShapes() {
    var sel = document.getElementById('mode-sel');
    if (!D.modes.length) {
      document.getElementById('shape-note').textContent = 'No identified modes to animate.';
      return;
    }
    D.modes.forEach(function (m, k) {
      html('option', {value: k}, sel, 'mode ' + (k + 1) + ' \u2014 ' + fix(m.f, 2) + ' Hz');
    });
    sel.addEventListener('change', function () { anim.mode = +sel.value; buildPanels(); });
    document.getElementById('view-sel').addEventListener('change', function (e) {
      anim.view = e.target.value; buildPanels(); });
    document.getElementById('speed').addEventListener('input', function (e) { anim.speed = +e.target.value; });
    document.getElementById('amp').addEventListener('input', function (e) { anim.amp = +e.target.value; });
    var play = document.getElementById('play');
    play.addEventListener('click', function () {
      anim.playing = !anim.playing; play.textContent = anim.playing ? 'pause' : 'play'; });
    buildPanels();
    window.requestAnimationFrame(frame);
  }

  /* ---- plots: axes and ticks ---- */

  function ticks(lo, hi, n) {
    var step = Math.pow(10, Math.floor(Math.log10((hi - lo) / n)));
    [1, 2, 5, 10].some(function (m) { if ((hi - lo) / (step * m) <= n) { step *= m; return true; } return false; });
    var out = [];
    for (var v = Math.ceil(lo / step) * step; v <= hi + 1e-9 * step; v += step) out.push(+v.toFixed(10));
    return out;
  }

  function axes(g, box, xr, yr, xlabel, ylabel) {
    var X = function (v) { return box.x + (v - xr[0]) / (xr[1] - xr[0]) * box.w; };
    var Y = function (v) { return box.y + box.h - (v - yr[0]) / (yr[1] - yr[0]) * box.h; };
    svg('rect', {x: box.x, y: box.y, width: box.w, height: box.h, fill: 'none', stroke: '#999'}, g);
    ticks(xr[0], xr[1], 10).forEach(function (v) {
      svg('line', {x1: X(v), x2: X(v), y1: box.y, y2: box.y + box.h, stroke: '#eee'}, g);
      svg('text', {x: X(v), y: box.y + box.h + 14, 'font-size': 11, 'text-anchor': 'middle'}, g).textContent = v;
    });
    ticks(yr[0], yr[1], 8).forEach(function (v) {
      svg('line', {x1: box.x, x2: box.x + box.w, y1: Y(v), y2: Y(v), stroke: '#eee'}, g);
      svg('text', {x: box.x - 4, y: Y(v) + 4, 'font-size': 11, 'text-anchor': 'end'}, g).textContent = v;
    });
    if (xlabel) svg('text', {x: box.x + box.w / 2, y: box.y + box.h + 30, 'font-size': 12, 'text-anchor': 'middle'}, g).textContent = xlabel;
    svg('text', {x: 14, y: box.y + box.h / 2, 'font-size': 12, 'text-anchor': 'middle',
                 transform: 'rotate(-90 14 ' + (box.y + box.h / 2) + ')'}, g).textContent = ylabel;
    return {X: X, Y: Y};
  }

  function polyline(g, f, y, ax, attrs, lo, hi) {
    var d = '', pen = false;
    for (var k = 0; k < f.length; k++) {
      var v = y[k];
      if (v === null || v === undefined || !isFinite(v) || f[k] < lo || f[k] > hi) { pen = false; continue; }
      d += (pen ? 'L' : 'M') + ax.X(f[k]).toFixed(1) + ',' + ax.Y(v).toFixed(1);
      pen = true;
    }
    if (d) { attrs.d = d; attrs.fill = 'none'; svg('path', attrs, g); }
  }

  /* ---- stabilisation diagram ---- */

  var CLASS_NAME = {s: 'stable (f, \u03b6, shape)', v: 'stable f + shape', d: 'stable f + damping',
                    f: 'stable f', o: 'new / unstable', m: 'refined mode (maximum likelihood)',
                    b: 'background pole (broad dynamics, not a mode)'};
  var stab = {sel: [], orig: [], marks: []};

  function shq(s) { return /^[A-Za-z0-9_\/.,:=+@-]+$/.test(s) ? s : "'" + s.replace(/'/g, "'\\''") + "'"; }

  function identifyCommand() {
    var P = D.poles, I = D.ident, tol = I.tol, picks = [], drops = [], notes = [];
    for (var i = 0; i < P.f.length; i++) {
      if (stab.orig[i] && !stab.sel[i]) drops.push(P.f[i]);
      if (!stab.orig[i] && stab.sel[i]) picks.push(P.f[i]);
      if (stab.orig[i] && stab.sel[i] && P.mode[i] > 0 && D.modes[P.mode[i] - 1] &&
          D.modes[P.mode[i] - 1].forced) picks.push(D.modes[P.mode[i] - 1].f);
    }
    var kept = [];
    for (i = 0; i < P.f.length; i++) if (stab.sel[i]) kept.push(P.f[i]);
    picks.forEach(function (p) {
      kept.forEach(function (k) {
        if (k !== p && Math.abs(k - p) <= tol * p)
          notes.push('--pick ' + p.toFixed(2) + ': a selected pole at ' + k.toFixed(2) +
                     ' Hz is within ' + (100 * tol) + ' %, so ema identify keeps that mode rather than adding one');
      });
      drops.forEach(function (d) {
        if (Math.abs(d - p) <= tol * d)
          notes.push('--pick ' + p.toFixed(2) + ' is within ' + (100 * tol) + ' % of --drop ' + d.toFixed(2) + ': the drop wins');
      });
    });
    drops.forEach(function (d) {
      kept.forEach(function (k) {
        if (Math.abs(k - d) <= tol * d)
          notes.push('--drop ' + d.toFixed(2) + ' also drops the pole at ' + k.toFixed(2) +
                     ' Hz (within ' + (100 * tol) + ' %)');
      });
    });
    if (picks.length > 32 || drops.length > 32) notes.push('ema identify takes at most 32 --pick and 32 --drop values');
    var cmd = 'ema identify ' + shq(I.out);
    if (I.band[0] !== I.default_band[0] || I.band[1] !== I.default_band[1]) cmd += ' --band ' + I.band[0] + ',' + I.band[1];
    if (I.max_order !== I.default_max_order) cmd += ' --max-order ' + I.max_order;
    var two = function (v) { return v.toFixed(2); };
    if (picks.length) cmd += ' --pick ' + picks.map(two).join(',');
    if (drops.length) cmd += ' --drop ' + drops.map(two).join(',');
    document.getElementById('identify-cmd').textContent = cmd;
    var ul = document.getElementById('cmd-notes');
    ul.textContent = '';
    notes.forEach(function (n) { html('li', {}, ul, n); });
    if (!picks.length && !drops.length) html('li', {}, ul, 'The automatic selection: no --pick or --drop needed.');
  }

  function paintPole(i) {
    var m = stab.marks[i], on = stab.sel[i];
    m.setAttribute('stroke', on ? '#d73027' : m.getAttribute('data-stroke'));
    m.setAttribute('stroke-width', on ? 2.2 : 1);
    m.setAttribute('r', on ? 5 : m.getAttribute('data-r'));
    if (stab.orig[i] && !on) { m.setAttribute('stroke', '#000'); m.setAttribute('stroke-dasharray', '2,1'); }
    else m.removeAttribute('stroke-dasharray');
  }

  function setupStab() {
    var P = D.poles, host = document.getElementById('stab-plot'), tip = document.getElementById('stab-tip');
    if (!P.f.length) { host.textContent = 'No stabilisation.csv: identification has not run.'; return; }
    var W = 1220, H = 440, box = {x: 56, y: 12, w: 1000, h: H - 56};
    var root = svg('svg', {width: W, height: H, viewBox: '0 0 ' + W + ' ' + H}, host);
    var lo = D.ident.band[0], hi = D.ident.band[1], omax = 0;
    P.o.forEach(function (o) { omax = Math.max(omax, o); });
    var ax = axes(root, box, [lo, hi], [0, omax + 2], 'frequency (Hz)', 'model order');
    /* mean |T| over the points as the backdrop, on its own scale */
    var F = D.frf.f, mean = F.map(function (f, k) {
      var s = 0, n = 0;
      D.frf.meas.forEach(function (row) { if (row[k] !== null) { s += row[k]; n++; } });
      return n ? s / n : null;
    });
    var mlo = Infinity, mhi = -Infinity;
    mean.forEach(function (v, k) { if (v !== null && F[k] >= lo && F[k] <= hi) { mlo = Math.min(mlo, v); mhi = Math.max(mhi, v); } });
    var ax2 = {X: ax.X, Y: function (v) { return box.y + box.h - (v - mlo) / Math.max(mhi - mlo, 1e-9) * box.h; }};
    polyline(root, F, mean, ax2, {stroke: '#bbbbbb', 'stroke-width': 1.2}, lo, hi);
    D.modes.forEach(function (m, k) {
      var x = ax.X(m.f);
      if (m.sef > 0) {
        var w = Math.max(1, ax.X(m.f + 1.96 * m.sef) - x);
        svg('rect', {x: x - w, y: box.y, width: 2 * w, height: box.h, fill: 'rgba(215,48,39,0.12)'}, root);
      }
      svg('line', {x1: x, x2: x, y1: box.y, y2: box.y + box.h, stroke: '#d73027', 'stroke-dasharray': '4,3'}, root);
      svg('text', {x: x + 3, y: box.y + 12 + 13 * (k % 2), 'font-size': 11, fill: '#d73027'}, root).textContent = 'mode ' + (k + 1);
    });
    var style = {s: ['#1b7837', '#1b7837', 3], v: ['none', '#5aae61', 3], d: ['none', '#762a83', 3],
                 f: ['none', '#9970ab', 2.5], o: ['#cccccc', '#bbbbbb', 1.6],
                 m: ['#d73027', '#67001f', 4.5], b: ['#777777', '#333333', 3.5]};
    var lx = box.x + box.w + 8;               /* legend of the marks, right of the plot */
    'svdfomb'.split('').forEach(function (k, n) {
      if (P.c.indexOf(k) < 0) return;
      var st = style[k], y = box.y + 10 + 34 * n;
      svg('circle', {cx: lx + 4, cy: y, r: st[2], fill: st[0], stroke: st[1]}, root);
      var t = svg('text', {x: lx + 12, y: y + 4, 'font-size': 10}, root);
      t.textContent = CLASS_NAME[k].split(' (')[0];
    });
    for (var i = 0; i < P.f.length; i++) {
      stab.orig[i] = stab.sel[i] = !!P.s[i];
      if (P.f[i] < lo || P.f[i] > hi) { stab.marks.push(null); continue; }
      var st = style[P.c[i]] || style.o;
      var c = svg('circle', {cx: ax.X(P.f[i]).toFixed(1), cy: ax.Y(P.o[i]).toFixed(1), r: st[2],
                             fill: st[0], stroke: st[1], 'data-stroke': st[1], 'data-r': st[2],
                             'class': 'pole', 'data-i': i}, root);
      stab.marks.push(c);
      paintPole(i);
    }
    function describe(i) {
      var t = 'order ' + P.o[i] + ' \u00b7 f ' + fix(P.f[i], 2) + ' Hz \u00b7 \u03b6 ' + fix(P.z[i], 4) +
              ' \u00b7 MPC ' + fix(P.m[i], 2) + ' \u00b7 ' + (CLASS_NAME[P.c[i]] || P.c[i]);
      var md = P.mode[i] > 0 ? D.modes[P.mode[i] - 1] : null;
      if (P.c[i] === 'm' && md) {
        t += ' \u00b7 mode ' + P.mode[i];
        if (md.sef > 0) t += ' \u00b7 se f ' + fix(md.sef, 3) + ' Hz, \u03b6 ' + fix(md.sez, 4);
        if (md.bf > 0) t += ' \u00b7 bootstrap f ' + fix(md.bf, 3) + ' Hz, \u03b6 ' + fix(md.bz, 4);
        return t;
      }
      if (P.c[i] === 'b') return t;
      if (P.mode[i] > 0) t += ' \u00b7 in the cluster of mode ' + P.mode[i];
      if (stab.sel[i]) t += ' \u00b7 selected';
      return t;
    }
    root.addEventListener('mouseover', function (e) {
      var i = e.target.getAttribute && e.target.getAttribute('data-i');
      if (i === null || i === undefined) return;
      tip.textContent = describe(+i);
      tip.hidden = false;
      tip.style.left = (e.pageX + 12) + 'px';
      tip.style.top = (e.pageY + 12) + 'px';
    });
    root.addEventListener('mouseout', function () { tip.hidden = true; });
    root.addEventListener('click', function (e) {
      var i = e.target.getAttribute && e.target.getAttribute('data-i');
      if (i === null || i === undefined) return;
      i = +i;
      if (P.c[i] === 'm' || P.c[i] === 'b') return; /* results of the refinement, not choices */
      stab.sel[i] = !stab.sel[i];
      paintPole(i);
      tip.textContent = describe(i);
      identifyCommand();
    });
    document.getElementById('stab-reset').addEventListener('click', function () {
      for (var k = 0; k < P.f.length; k++) { stab.sel[k] = stab.orig[k]; if (stab.marks[k]) paintPole(k); }
      identifyCommand();
    });
    identifyCommand();
  }

  /* ---- FRF viewer ---- */

  var frfSel = {point: 0, dots: []};

  function drawFrf() {
    var host = document.getElementById('frf-plot'), R = D.frf, p = frfSel.point;
    host.textContent = '';
    var W = 820, H = 470, top = {x: 56, y: 26, w: W - 76, h: 290}, bot = {x: 56, y: 352, w: W - 76, h: 80};
    var root = svg('svg', {width: W, height: H, viewBox: '0 0 ' + W + ' ' + H, id: 'frf-svg'}, host);
    var F = R.f, lo = F[0], hi = F[F.length - 1], ylo = Infinity, yhi = -Infinity;
    var series = [R.meas[p]].concat(R.reps[p] || []);
    ['lsfd', 'base', 'ext'].forEach(function (k) { if (R[k]) series.push(R[k][p]); });
    series.forEach(function (y) { (y || []).forEach(function (v) {
      if (v !== null && isFinite(v)) { ylo = Math.min(ylo, v); yhi = Math.max(yhi, v); } }); });
    if (!isFinite(ylo)) { ylo = -40; yhi = 20; }
    var pad = 0.05 * (yhi - ylo + 1);
    var ax = axes(root, top, [lo, hi], [Math.floor(ylo - pad), Math.ceil(yhi + pad)], '', '|T| (dB)');
    (R.reps[p] || []).forEach(function (y) { polyline(root, F, y, ax, {stroke: '#c8c8c8', 'stroke-width': 1}, lo, hi); });
    var curves = [['meas', '#222222', 'measured (H1 over the repeats)', ''],
                  ['lsfd', '#2166ac', 'LSFD synthesis of the identified modes', '5,3'],
                  ['base', '#d6604d', R.labels.base || 'calibrated model', ''],
                  ['ext', '#1a9850', R.labels.ext || 'extended model', '']];
    var legend = 0;
    curves.forEach(function (cv) {
      var y = cv[0] === 'meas' ? R.meas[p] : R[cv[0]] ? R[cv[0]][p] : null;
      if (!y) return;
      polyline(root, F, y, ax, {stroke: cv[1], 'stroke-width': cv[0] === 'meas' ? 1.6 : 1.4,
                                 'stroke-dasharray': cv[3]}, lo, hi);
      var ly = top.y + 14 + 15 * legend++;
      svg('line', {x1: top.x + top.w - 250, x2: top.x + top.w - 228, y1: ly - 4, y2: ly - 4,
                   stroke: cv[1], 'stroke-width': 2, 'stroke-dasharray': cv[3]}, root);
      svg('text', {x: top.x + top.w - 222, y: ly, 'font-size': 11}, root).textContent = cv[2];
    });
    if ((R.reps[p] || []).length) {
      var ly = top.y + 14 + 15 * legend;
      svg('line', {x1: top.x + top.w - 250, x2: top.x + top.w - 228, y1: ly - 4, y2: ly - 4, stroke: '#c8c8c8', 'stroke-width': 2}, root);
      svg('text', {x: top.x + top.w - 222, y: ly, 'font-size': 11}, root).textContent = R.reps[p].length + ' accepted repeats';
    }
    var g = D.geo.filter(function (q) { return q.i === p; })[0];
    svg('text', {x: top.x, y: 16, 'font-size': 13, 'font-weight': 'bold', id: 'frf-title'}, root).textContent =
      'point ' + D.pts[p] + (g ? ' (' + g.p + ')' : '');
    var ax2 = axes(root, bot, [lo, hi], [0, 1], 'frequency (Hz)', 'coherence');
    if (R.coh[p] && R.coh[p].length) polyline(root, F, R.coh[p], ax2, {stroke: '#555', 'stroke-width': 1.2}, lo, hi);
    frfSel.dots.forEach(function (d) {
      var on = +d.getAttribute('data-p') === p;
      d.setAttribute('r', on ? 6 : 4);
      d.setAttribute('stroke', on ? '#000' : '#fff');
    });
  }

  function setupFrf() {
    var host = document.getElementById('frf-skel'), W = 320, H = 420;
    if (!D.pts.length) return;
    var root = svg('svg', {width: W, height: H, viewBox: '0 0 ' + W + ' ' + H}, host);
    var lo = [Infinity, Infinity], hi = [-Infinity, -Infinity];
    D.geo.forEach(function (q) { lo[0] = Math.min(lo[0], q.x); hi[0] = Math.max(hi[0], q.x);
                                lo[1] = Math.min(lo[1], q.y); hi[1] = Math.max(hi[1], q.y); });
    var sc = Math.min((W - 30) / Math.max(hi[0] - lo[0], 1), (H - 30) / Math.max(hi[1] - lo[1], 1));
    var X = function (x) { return W / 2 + sc * (x - (lo[0] + hi[0]) / 2); };
    var Y = function (y) { return H / 2 - sc * (y - (lo[1] + hi[1]) / 2); };
    SK.hulls.forEach(function (hl, b) {
      if (hl.length < 3) return;
      svg('polygon', {points: hl.map(function (k) { return X(D.geo[k].x) + ',' + Y(D.geo[k].y); }).join(' '),
                      fill: b ? 'rgba(160,127,79,0.4)' : 'rgba(122,92,46,0.4)', stroke: '#5a4420'}, root);
    });
    SK.lines.forEach(function (l) {
      svg('polyline', {points: l.pts.map(function (k) { return X(D.geo[k].x) + ',' + Y(D.geo[k].y); }).join(' '),
                       fill: 'none', stroke: GROUP_COLOUR[l.g], 'stroke-width': 2}, root);
    });
    D.geo.forEach(function (q) {
      if (q.i < 0) return;
      var d = svg('circle', {cx: X(q.x), cy: Y(q.y), r: 4, fill: GROUP_COLOUR[q.g], stroke: '#fff',
                             'class': 'pt', 'data-p': q.i, style: 'cursor:pointer'}, root);
      svg('title', {}, d).textContent = q.n;
      frfSel.dots.push(d);
    });
    /* the same choice from a list, for points without coordinates */
    var pick = html('select', {id: 'frf-sel'}, host);
    D.pts.forEach(function (n, k) { html('option', {value: k}, pick, n); });
    pick.addEventListener('change', function () { frfSel.point = +pick.value; drawFrf(); });
    root.addEventListener('click', function (e) {
      var p = e.target.getAttribute && e.target.getAttribute('data-p');
      if (p === null || p === undefined) return;
      frfSel.point = +p;
      pick.value = p;
      drawFrf();
    });
    var first = D.pts.indexOf('K0');
    frfSel.point = first >= 0 ? first : 0;
    pick.value = frfSel.point;
    drawFrf();
  }

  setupShapes();
  setupStab();
  setupFrf();
})();
