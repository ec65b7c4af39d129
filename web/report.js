/* hscara report page: draws the record embedded in #hs-data (written by src/report/report.c).
 * Top view of the arm at its true pose, animated at the record's time base; time plots
 * (uPlot); summary, scenario, provenance. Test hook: index.html#hs-test=T1,T2 writes what
 * was drawn into #hs-test-result (tests/test_report.c reads it through --dump-dom);
 * index.html#t=T opens the page at time T. */
(function () {
  'use strict';
  const { PALETTE, el, fmt, ticks, inked, licence, facts, result, ordinal, shown } = window.hsPage;
  const D = window.hsPage.data();
  const index = {};
  D.columns.forEach((c, j) => { index[c.name] = j; });
  const col = (name) => (name in index ? D.data[index[name]] : null);
  const unitOf = (name) => (name in index ? D.columns[index[name]].unit : '');
  const T = col('t');
  const N = T.length;
  const app = document.getElementById('app');

  /* ------------------------------------------------------------ header */
  const P = D.provenance;
  app.appendChild(el('header', {}, [
    el('h1', { text: 'hscara report: ' + D.title }),
    el('p', { class: 'sub', text: [P.command ? P.command : 'record ' + P.record,
      P.date_utc ? 'run ' + P.date_utc : null,
      P.version ? 'hscara ' + P.version + (P.commit ? ' (' + P.commit + ')' : '') : null]
      .filter(Boolean).join(' \u00b7 ') })]));

  /* ------------------------------------------------------------ top view */
  const G = D.geometry;
  const th1 = col('theta1'), th2 = col('theta2');
  const tw = col('twist');
  const xr = col('x_ref'), yr = col('y_ref'), xe = col('x_ee'), ye = col('y_ee');
  const a1 = G.link_length[0], a2 = G.link_length[1];
  const phiAt = (i) => (tw ? tw[i] || 0 : 0);
  const rot = (phi, x, y) => [Math.cos(phi) * x - Math.sin(phi) * y, Math.sin(phi) * x + Math.cos(phi) * y];
  /* the chain of arm.h: A = R(phi) r1 (cos a, sin a), C = R(phi) (A0 + fk(theta)) */
  function pose(i) {
    const phi = phiAt(i);
    const d0 = [G.base_radius * Math.cos(G.base_angle), G.base_radius * Math.sin(G.base_angle)];
    const t1 = th1[i], t12 = th1[i] + th2[i];
    const b = [d0[0] + a1 * Math.cos(t1), d0[1] + a1 * Math.sin(t1)];
    const c = [b[0] + a2 * Math.cos(t12), b[1] + a2 * Math.sin(t12)];
    return { phi: phi, A: rot(phi, d0[0], d0[1]), B: rot(phi, b[0], b[1]), C: rot(phi, c[0], c[1]),
      link1: phi + t1, link2: phi + t12 };
  }
  const half = Math.max(G.depth || 0.1, G.flange_width || 0.1) / 2;
  let maxTwist = 0;
  if (tw) tw.forEach((v) => { if (v !== null && Math.abs(v) > maxTwist) maxTwist = Math.abs(v); });
  /* dial factor: a 1-2-5 step that shows the largest twist as 20-50 degrees */
  let factor = 1;
  if (maxTwist > 0) {
    const raw = (45 * Math.PI / 180) / maxTwist;
    const e = Math.pow(10, Math.floor(Math.log10(raw)));
    factor = [5, 2, 1].map((m) => m * e).find((f) => f <= raw) || e;
    factor = Math.max(1, factor);
  }

  const view = { state: null };
  const viewer = el('section', { class: 'viewer' });
  const canvas = el('canvas', { id: 'hs-top', width: 560, height: 560 });
  const slider = el('input', { id: 'hs-slider', type: 'range', min: 0, max: N - 1, step: 1, value: 0 });
  const play = el('button', { id: 'hs-play', type: 'button', text: 'Play' });
  const speed = el('select', { id: 'hs-speed', title: 'playback speed: record time per wall time' });
  const dur = T[N - 1] - T[0];
  const speeds = [0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1, 2];
  const defSpeed = speeds.reduce((b, s) => (Math.abs(Math.log(s * 10 / dur)) < Math.abs(Math.log(b * 10 / dur)) ? s : b), 1);
  speeds.forEach((s) => { const o = el('option', { value: s, text: s + '\u00d7' }); if (s === defSpeed) o.selected = true; speed.appendChild(o); });
  const readout = el('span', { id: 'hs-time', class: 'time' });
  viewer.appendChild(el('h2', { text: 'Top view at the true pose' }));
  viewer.appendChild(canvas);
  viewer.appendChild(el('div', { class: 'controls' }, [play, el('label', {}, ['speed ', speed]), slider, readout]));
  viewer.appendChild(el('p', { class: 'note', text: 'Every frame is a row of the record (t = ' +
    fmt(T[0], 4) + ' to ' + fmt(T[N - 1], 4) + ' s, ' + N + ' frames' +
    (D.stride > 1 ? ', every ' + ordinal(D.stride) + ' of ' + D.rows_total + ' rows' : '') +
    '). Link lengths ' + fmt(a1, 4) + ' m and ' + fmt(a2, 4) + ' m from ' + G.source +
    '. The dial shows the column twist \u00d7' + factor + '; the arm and the section are drawn unexaggerated.' }));

  /* world -> canvas transform fitted to everything the animation will show */
  const poses = [];
  for (let i = 0; i < N; ++i) poses.push(th1 && th2 ? pose(i) : null);
  let xmin = -half, xmax = half, ymin = -half, ymax = half;
  const grow = (p) => { if (p[0] === null || p[1] === null || !isFinite(p[0]) || !isFinite(p[1])) return;
    xmin = Math.min(xmin, p[0]); xmax = Math.max(xmax, p[0]); ymin = Math.min(ymin, p[1]); ymax = Math.max(ymax, p[1]); };
  poses.forEach((q) => { if (q) { grow(q.A); grow(q.B); grow(q.C); } });
  if (xr && yr) for (let i = 0; i < N; ++i) grow([xr[i], yr[i]]);
  const pad = 0.1 * Math.max(xmax - xmin, ymax - ymin) + 0.05;
  xmin -= pad; xmax += pad; ymin -= pad; ymax += pad;
  const css = 560;
  const dpr = window.devicePixelRatio || 1;
  canvas.width = css * dpr; canvas.height = css * dpr;
  canvas.style.width = css + 'px'; canvas.style.height = css + 'px';
  const scale = css / Math.max(xmax - xmin, ymax - ymin);
  const ox = css / 2 - scale * (xmin + xmax) / 2, oy = css / 2 + scale * (ymin + ymax) / 2;
  const toPx = (p) => [ox + scale * p[0], oy - scale * p[1]];
  const toWorld = (q) => [(q[0] - ox) / scale, (oy - q[1]) / scale];

  function ibeam(phi) {
    /* section in the column-top frame: web along x, flanges at x = +-h/2 */
    const h = G.depth, b = G.flange_width, w = G.web_thickness, f = G.flange_thickness;
    const pts = [[-h / 2, -b / 2], [-h / 2 + f, -b / 2], [-h / 2 + f, -w / 2], [h / 2 - f, -w / 2],
      [h / 2 - f, -b / 2], [h / 2, -b / 2], [h / 2, b / 2], [h / 2 - f, b / 2], [h / 2 - f, w / 2],
      [-h / 2 + f, w / 2], [-h / 2 + f, b / 2], [-h / 2, b / 2]];
    return pts.map((p) => rot(phi, p[0], p[1]));
  }

  function polyline(ctx, xs, ys, upto) {
    ctx.beginPath();
    let pen = false;
    for (let i = 0; i <= upto; ++i) {
      if (xs[i] === null || ys[i] === null) { pen = false; continue; }
      const q = toPx([xs[i], ys[i]]);
      if (pen) ctx.lineTo(q[0], q[1]); else ctx.moveTo(q[0], q[1]);
      pen = true;
    }
    ctx.stroke();
  }

  function draw(i) {
    const ctx = canvas.getContext('2d');
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.fillStyle = '#ffffff';
    ctx.fillRect(0, 0, css, css);
    /* grid every 0.1 m, with the axes of the fixed frame through the column axis */
    ctx.lineWidth = 1;
    for (let g = Math.ceil(xmin * 10) / 10; g <= xmax; g += 0.1) {
      const q = toPx([g, 0]);
      ctx.strokeStyle = Math.abs(g) < 1e-9 ? '#b0b0b0' : '#ececec';
      ctx.beginPath(); ctx.moveTo(q[0], 0); ctx.lineTo(q[0], css); ctx.stroke();
    }
    for (let g = Math.ceil(ymin * 10) / 10; g <= ymax; g += 0.1) {
      const q = toPx([0, g]);
      ctx.strokeStyle = Math.abs(g) < 1e-9 ? '#b0b0b0' : '#ececec';
      ctx.beginPath(); ctx.moveTo(0, q[1]); ctx.lineTo(css, q[1]); ctx.stroke();
    }
    ctx.fillStyle = '#555'; ctx.font = '11px sans-serif';
    ctx.fillText('grid 0.1 m \u00b7 x right, y up', 8, css - 8);
    if (xr && yr) { ctx.strokeStyle = PALETTE[1]; ctx.setLineDash([6, 4]); ctx.lineWidth = 1.5; polyline(ctx, xr, yr, N - 1); ctx.setLineDash([]); }
    if (xe && ye) { ctx.strokeStyle = PALETTE[0]; ctx.lineWidth = 1.5; polyline(ctx, xe, ye, i); }
    const q = poses[i];
    if (!q) return;
    const O = toPx([0, 0]), A = toPx(q.A), B = toPx(q.B), C = toPx(q.C);
    const labels = [];
    ctx.strokeStyle = '#4a525a'; ctx.lineWidth = 3;
    ctx.beginPath(); ctx.moveTo(O[0], O[1]); ctx.lineTo(A[0], A[1]); ctx.stroke();
    ctx.lineCap = 'round';
    ctx.strokeStyle = '#30343a'; ctx.lineWidth = Math.max(5, scale * 0.04);
    ctx.beginPath(); ctx.moveTo(A[0], A[1]); ctx.lineTo(B[0], B[1]); ctx.stroke();
    ctx.strokeStyle = '#5b6470'; ctx.lineWidth = Math.max(4, scale * 0.03);
    ctx.beginPath(); ctx.moveTo(B[0], B[1]); ctx.lineTo(C[0], C[1]); ctx.stroke();
    /* rotary vane actuators at the joints */
    const ra = Math.max(6, scale * Math.min(0.06, 0.12 * a1));
    [[A, q.link1, 'actuator 1'], [B, q.link2, 'actuator 2']].forEach((a) => {
      ctx.fillStyle = 'rgba(242,242,242,0.85)'; ctx.strokeStyle = '#111'; ctx.lineWidth = 2;
      ctx.beginPath(); ctx.arc(a[0][0], a[0][1], ra, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
      ctx.beginPath(); ctx.moveTo(a[0][0], a[0][1]);
      ctx.lineTo(a[0][0] + ra * Math.cos(a[1]), a[0][1] - ra * Math.sin(a[1])); ctx.stroke();
      labels.push([a[2], a[0], ra + 3, 1]);
    });
    /* the column's section at the true twist, seen through actuator 1 on its top, with the
     * column-top frame's x axis */
    ctx.fillStyle = 'rgba(120,130,140,0.55)'; ctx.strokeStyle = '#2b3036'; ctx.lineWidth = 1.2;
    if (G.section === 'ibeam' && G.depth > 0) {
      ctx.beginPath();
      ibeam(q.phi).forEach((p, k) => { const r = toPx(p); if (k) ctx.lineTo(r[0], r[1]); else ctx.moveTo(r[0], r[1]); });
      ctx.closePath(); ctx.fill(); ctx.stroke();
    } else {
      /* section given by its constants: a round bar of the same polar moment */
      const r = Math.pow(2 * (G.polar_moment || 1e-6) / Math.PI, 0.25);
      ctx.beginPath(); ctx.arc(O[0], O[1], scale * r, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
    }
    const ax = toPx(rot(q.phi, 1.6 * half, 0));
    ctx.strokeStyle = '#2b3036'; ctx.lineWidth = 1.2; ctx.setLineDash([3, 2]);
    ctx.beginPath(); ctx.moveTo(O[0], O[1]); ctx.lineTo(ax[0], ax[1]); ctx.stroke(); ctx.setLineDash([]);
    ctx.fillStyle = '#D55E00'; ctx.strokeStyle = '#111'; ctx.lineWidth = 1.5;
    ctx.beginPath(); ctx.arc(C[0], C[1], 6, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
    labels.unshift(['end effector', C, 8, 0]);
    labels.push(['column', O, Math.max(10, scale * half + 4), 4]);
    drawDial(ctx, q.phi);
    drawLegend(ctx);
    const placed = drawLabels(ctx, labels);
    const eePx = C;
    view.state = { frame: i, t: T[i], eePx: eePx, ee: toWorld(eePx), A: toWorld(A), B: toWorld(B), phi: q.phi,
      labels: placed };
  }

  /* Boxes [x0, y0, x1, y1] (canvas px) the overlays take, whatever the frame: the dial
   * (with its two lines of text below on a twisting column), the legend, the grid's
   * caption. */
  const dial = { cx: css - 70, cy: 70, r: 52, text: G.segments !== 0 && !!tw };
  const overlays = [['dial', [dial.cx - dial.r - 2, dial.cy - dial.r - 2, dial.cx + dial.r + 2,
    dial.cy + dial.r + (dial.text ? 32 : 2)]],
    ['legend', [6, 4, 150, 40]], ['caption', [4, css - 20, 170, css - 2]]];
  const overlap = (a, b) => Math.max(0, Math.min(a[2], b[2]) - Math.max(a[0], b[0])) *
    Math.max(0, Math.min(a[3], b[3]) - Math.max(a[1], b[1]));
  /* Each label [text, anchor px, clearance px, preferred place] beside its anchor: at the
   * preferred of eight places around it (0 right above, 1 right below, 4 below) or the
   * first after it that covers no overlay, no label placed before it and nothing off the
   * canvas (else at the place that covers least). Returns [text, box, anchor] of each. */
  function drawLabels(ctx, labels) {
    ctx.font = '11px sans-serif'; ctx.fillStyle = '#333';
    const taken = overlays.map((o) => o[1]), out = [];
    labels.forEach((l) => {
      const w = ctx.measureText(l[0]).width, h = 12, d = l[2], x = l[1][0], y = l[1][1];
      const at = [[x + d, y - d - h], [x + d, y + d], [x - d - w, y - d - h], [x - d - w, y + d],
        [x - w / 2, y + d], [x - w / 2, y - d - h], [x + d, y - h / 2], [x - d - w, y - h / 2]];
      let best = null, cost = Infinity;
      at.slice(l[3]).concat(at.slice(0, l[3])).forEach((p) => {
        const b = [p[0], p[1], p[0] + w, p[1] + h];
        const off = (b[0] < 0 || b[1] < 0 || b[2] > css || b[3] > css) ? w * h : 0;
        const c = taken.reduce((s, t) => s + overlap(b, t), off);
        if (c < cost) { cost = c; best = b; }
      });
      ctx.fillText(l[0], best[0], best[3] - 2);
      taken.push(best);
      out.push([l[0], best, l[1]]);
    });
    return out;
  }

  function drawDial(ctx, phi) {
    const cx = dial.cx, cy = dial.cy, r = dial.r;
    ctx.fillStyle = 'rgba(255,255,255,0.92)'; ctx.strokeStyle = '#333'; ctx.lineWidth = 1.5;
    ctx.beginPath(); ctx.arc(cx, cy, r, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
    ctx.lineWidth = 1;
    for (let k = -6; k <= 6; ++k) { /* ticks every 15 degrees of the exaggerated angle */
      const a = Math.PI / 2 + k * Math.PI / 12;
      ctx.beginPath(); ctx.moveTo(cx + (r - 6) * Math.cos(a), cy - (r - 6) * Math.sin(a));
      ctx.lineTo(cx + r * Math.cos(a), cy - r * Math.sin(a)); ctx.stroke();
    }
    ctx.fillStyle = '#333'; ctx.font = '11px sans-serif'; ctx.textAlign = 'center';
    if (!dial.text) {
      ctx.fillText('rigid support', cx, cy + 4);
    } else {
      const a = Math.PI / 2 + factor * phi;
      ctx.strokeStyle = '#D55E00'; ctx.lineWidth = 3;
      ctx.beginPath(); ctx.moveTo(cx, cy); ctx.lineTo(cx + (r - 8) * Math.cos(a), cy - (r - 8) * Math.sin(a)); ctx.stroke();
      ctx.fillText('twist \u00d7' + factor, cx, cy + r + 14);
      ctx.fillText(fmt(phi * 1e3, 3) + ' mrad', cx, cy + r + 28);
    }
    ctx.textAlign = 'start';
  }

  function drawLegend(ctx) {
    let y = 18;
    ctx.font = '11px sans-serif';
    [[PALETTE[1], [6, 4], 'desired path'], [PALETTE[0], [], 'actual path (so far)']].forEach((l) => {
      ctx.strokeStyle = l[0]; ctx.setLineDash(l[1]); ctx.lineWidth = 1.5;
      ctx.beginPath(); ctx.moveTo(10, y - 4); ctx.lineTo(34, y - 4); ctx.stroke();
      ctx.setLineDash([]); ctx.fillStyle = '#333'; ctx.fillText(l[2], 40, y); y += 16;
    });
  }

  /* ------------------------------------------------------------ animation */
  let frame = 0, playing = false, simT = T[0], lastWall = 0;
  const charts = [];
  let plotRedrawAt = 0;
  function setFrame(i, fromPlay) {
    frame = Math.max(0, Math.min(N - 1, i));
    slider.value = frame;
    draw(frame);
    readout.textContent = 't = ' + T[frame].toFixed(4) + ' s';
    const now = performance.now();
    if (!fromPlay || now - plotRedrawAt > 100) { plotRedrawAt = now; charts.forEach((c) => c.u.redraw(false, false)); }
  }
  function frameAt(t) { /* last row at or before t */
    let lo = 0, hi = N - 1;
    while (lo < hi) { const m = (lo + hi + 1) >> 1; if (T[m] <= t) lo = m; else hi = m - 1; }
    return lo;
  }
  /* Each frame is asked for twice, by requestAnimationFrame and by a timer, and the first
   * to come draws it: a page in a background tab or a headless browser whose clock runs
   * ahead of its frames (virtual time) still advances. */
  let gen = 0;
  function schedule() {
    const g = ++gen;
    requestAnimationFrame(() => { if (g === gen) tick(performance.now()); });
    setTimeout(() => { if (g === gen) tick(performance.now()); }, 40);
  }
  function tick(now) {
    if (!playing) return;
    simT += (now - lastWall) / 1000 * Number(speed.value);
    lastWall = now;
    if (simT >= T[N - 1]) { simT = T[N - 1]; setFrame(N - 1, true); stop(); return; }
    setFrame(frameAt(simT), true);
    schedule();
  }
  function start() {
    if (frame >= N - 1) setFrame(0);
    playing = true; play.textContent = 'Pause'; simT = T[frame]; lastWall = performance.now();
    schedule();
  }
  function stop() { playing = false; play.textContent = 'Play'; }
  play.addEventListener('click', () => (playing ? stop() : start()));
  slider.addEventListener('input', () => { stop(); setFrame(Number(slider.value)); });

  /* ------------------------------------------------------------ summary */
  const summary = el('section', { class: 'summary' }, [el('h2', { text: 'Summary' }),
    el('p', { class: 'note', text: D.metrics.source })]);
  const st = el('table', {}, [el('tr', {}, ['quantity', 'value', 'unit', 'meaning'].map((h) => el('th', { text: h })))]);
  D.metrics.rows.forEach((r) => {
    const v = shown(r[2]);
    st.appendChild(el('tr', {}, [el('td', { class: 'mono', text: r[0] }),
      el('td', { class: 'num', text: fmt(typeof r[1] === 'number' ? r[1] * v.k : r[1], 5) }),
      el('td', { text: v.unit }), el('td', { text: r[3] })]));
  });
  summary.appendChild(st);
  app.appendChild(el('div', { class: 'top' }, [viewer, summary]));

  /* ------------------------------------------------------------ plots */
  const plots = el('section', { class: 'plots' }, [el('h2', { text: 'Time plots' }),
    el('p', { class: 'note', text: 'Drag to zoom in time, double-click to zoom out; the legend shows the values under the cursor and hides a series when clicked. The grey line is the animation\u2019s time.' })]);
  app.appendChild(plots);
  const extra = {};
  if (xe && ye && xr && yr) {
    extra.path_error = { unit: 'm', data: xe.map((x, i) => (x === null || xr[i] === null ? null : Math.hypot(x - xr[i], ye[i] - yr[i]))) };
  }
  /* a column or derived series in the unit it is shown in (pressures in MPa) */
  const shownSeries = {};
  function series(name) {
    if (name in shownSeries) return shownSeries[name];
    const s = name in index ? { unit: unitOf(name), data: col(name) } : extra[name] || null;
    const v = s ? shown(s.unit) : null;
    return (shownSeries[name] = !s || v.k === 1 ? s
      : { unit: v.unit, data: s.data.map((x) => (x === null ? null : x * v.k)) });
  }
  function addChart(container, title, names, removable) {
    const have = names.filter((n) => series(n));
    if (!have.length) return null;
    const box = el('div', { class: 'chart' });
    container.appendChild(box);
    const units = [...new Set(have.map((n) => series(n).unit))];
    const opts = {
      title: title, width: Math.max(320, container.clientWidth - 10), height: 230,
      scales: { x: { time: false } },
      cursor: { sync: { key: 'hs' }, drag: { x: true, y: false } },
      series: [{ label: 't (s)', value: (u, v) => fmt(v, 6) }].concat(have.map((n, k) => ({
        label: n + ' (' + series(n).unit + ')', stroke: PALETTE[k % PALETTE.length], width: 1.5,
        value: (u, v) => fmt(v, 6), dash: /_ref$|_est$/.test(n) ? [6, 4] : (/_sp$/.test(n) ? [2, 3] : undefined) }))),
      axes: [{ label: 't (s)' }, { label: units.join(', '), size: 70,
        values: ticks }],
      hooks: { draw: [(u) => { /* the animation's time */
        const x = u.valToPos(T[frame], 'x', true);
        const c = u.ctx; c.save(); c.strokeStyle = '#888'; c.lineWidth = 1;
        c.beginPath(); c.moveTo(x, u.bbox.top); c.lineTo(x, u.bbox.top + u.bbox.height); c.stroke(); c.restore(); }] },
    };
    const u = new uPlot(opts, [T].concat(have.map((n) => series(n).data)), box);
    const chart = { u: u, name: title, box: box, stroke: PALETTE[0] };
    charts.push(chart);
    if (removable) {
      const rm = el('button', { type: 'button', class: 'rm', text: 'remove' });
      rm.addEventListener('click', () => { u.destroy(); box.remove(); charts.splice(charts.indexOf(chart), 1); });
      box.insertBefore(rm, box.firstChild);
    }
    return chart;
  }
  const groups = [
    ['Joint angles and set points', ['theta1', 'theta1_ref', 'theta1_sp', 'theta2', 'theta2_ref', 'theta2_sp']],
    ['Chamber pressures (gauge)', ['pa1', 'pb1', 'pa2', 'pb2']],
    ['Hydraulic torques', ['torque1', 'torque2']],
    ['Spool positions', ['spool1', 'spool2']],
    ['Column twist and its estimate', ['twist', 'twist_est']],
    ['Path error and the deflection by the twist', ['path_error', 'dx_twist', 'dy_twist']],
  ];
  const std = el('div', { class: 'charts' });
  plots.appendChild(std);
  const custom = el('div', { class: 'charts' });
  const chooser = el('select', { id: 'hs-columns', multiple: 'multiple', size: 6 });
  D.columns.forEach((c) => { if (c.name !== 't') chooser.appendChild(el('option', { value: c.name, text: c.name + ' (' + shown(c.unit).unit + ')' + (c.description ? ': ' + c.description : '') })); });
  const addBtn = el('button', { type: 'button', id: 'hs-add', text: 'Plot the chosen columns' });
  addBtn.addEventListener('click', () => {
    const names = [...chooser.selectedOptions].map((o) => o.value);
    if (names.length) { addChart(custom, names.join(', '), names, true); setFrame(frame); }
  });
  plots.appendChild(el('div', { class: 'choose' }, [el('h3', { text: 'Your plot' }),
    el('p', { class: 'note', text: 'Choose columns (Ctrl or Shift for several), then plot them against time.' }), chooser, addBtn]));
  plots.appendChild(custom);

  /* ------------------------------------------------------------ scenario, provenance */
  const prov = el('section', { class: 'prov' }, [el('h2', { text: 'Provenance' })]);
  prov.appendChild(facts([['record', P.record], ['scenario', P.scenario_name], ['hscara version', P.version], ['commit', P.commit],
    ['command', P.command], ['run date (UTC)', P.date_utc], ['record format', P.record_format || 'none (an older record)'],
    ['rows', D.rows_total + (D.stride > 1 ? ' (every ' + ordinal(D.stride) + ' in this page)' : '')],
    ['arm dimensions', G.source], ['report written by', P.report_generator + ', ' + P.report_date_utc]]));
  const sc = el('details', { id: 'hs-scenario' }, [el('summary', { text: 'Effective scenario (YAML, reads back with hscara run)' }),
    el('pre', { text: D.scenario || 'The record carries no scenario.' })]);
  prov.appendChild(sc);
  prov.appendChild(licence(D));
  app.appendChild(prov);

  groups.forEach((g) => addChart(std, g[0], g[1], false));
  const m = /[#&]t=([0-9.eE+-]+)/.exec(location.hash);
  setFrame(m ? frameAt(Number(m[1])) : 0);

  /* ------------------------------------------------------------ test hook */
  const tm = /#hs-test=([0-9.eE+,-]+)/.exec(location.hash);
  if (tm) {
    const out = overlays.map((o) => ['overlay'].concat(o[1], [o[0]]).join(' '));
    tm[1].split(',').map(Number).forEach((tq) => {
      slider.value = frameAt(tq + 1e-12);
      slider.dispatchEvent(new Event('input'));
      const s = view.state;
      out.push(['frame', tq, s.frame, s.t, s.ee[0], s.ee[1]].join(' '));
      s.labels.forEach((l) => out.push(['label', s.frame].concat(l[1].concat(l[2]).map((v) => v.toFixed(1)), [l[0]]).join(' ')));
    });
    setFrame(0);
    const t0 = view.state.t;
    play.click();
    setTimeout(() => {
      const t1 = view.state.t;
      if (playing) play.click();
      out.push('play ' + t0 + ' ' + t1 + ' ' + speed.value);
      /* plots are drawn by now (uPlot draws after the script that made them) */
      out.push('plots ' + charts.length);
      charts.forEach((c, k) => out.push(['plot', k, c.u.data[0].length, c.u.series.length - 1,
        inked(c.u, c.stroke)].join(' ')));
      /* each plot's middle point of its first series as drawn, and its axis' unit */
      charts.forEach((c, k) => { const mid = c.u.data[0].length >> 1;
        out.push(['value', k, mid, c.u.data[1][mid], c.u.axes[1].label].join(' ')); });
      result(out);
    }, 500);
  }
})();
