/* hscara report, the study page: a results database embedded in #hs-data (written by
 * src/report/study_page.c). Provenance and the study text, the counts by status, the
 * results table (sortable by a click on a column's header, paginated) and the figures:
 * each kept metric against each varied key (uPlot). Test hook: index.html#hs-test walks
 * every page of the table, sorts by the first metric and writes what the page shows into
 * #hs-test-result (tests/test_report.c reads it through --dump-dom); &page=N sets the
 * number of rows a page (default 50). */
(function () {
  'use strict';
  const { PALETTE, el, fmt, ticks, inked, licence, facts, result, ordinal } = window.hsPage;
  const D = window.hsPage.data();
  const P = D.provenance, C = D.counts;
  const N = D.id.length;
  const app = document.getElementById('app');
  const withUnit = (c) => c.name + ' (' + c.unit + ')';
  /* a metric's value as a number: "inf" (does not occur in the run) is Infinity */
  const num = (v) => (typeof v === 'number' ? v : v === 'inf' ? Infinity : v === '-inf' ? -Infinity : null);
  const show = (v) => (v === 'inf' ? '\u221e' : v === '-inf' ? '\u2212\u221e' : fmt(v, 6));

  /* ------------------------------------------------------------ header, counts */
  app.appendChild(el('header', {}, [el('h1', { text: 'hscara report: ' + D.title }),
    el('p', { class: 'sub', text: [P.study_kind + ' study', P.version ? 'written by hscara ' + P.version : null,
      P.created_utc ? 'started ' + P.created_utc : null, P.database].filter(Boolean).join(' \u00b7 ') })]));
  const badge = (n, label, cls) => el('span', { class: 'count ' + cls }, [el('b', { text: String(n) }), ' ' + label]);
  const counts = el('section', { class: 'counts', id: 'hs-counts' }, [el('h2', { text: 'Cases' }),
    el('div', { class: 'badges' }, [badge(C.ok, 'ok', 'ok'), badge(C.failed, 'failed', 'failed'),
      badge(C.input, C.input === 1 ? 'input error' : 'input errors', 'input'),
      el('span', { class: 'of', text: C.stored + ' stored' + (P.ncases !== null ? ' of the study\u2019s ' + P.ncases : '') })])]);
  if (P.ncases !== null && C.stored < P.ncases)
    counts.appendChild(el('p', { class: 'note', text: (P.ncases - C.stored) + ' cases are not stored yet (the sweep is running or was stopped); the same hscara sweep command runs only those.' }));
  counts.appendChild(el('p', { class: 'note', text: 'ok: the run reached its end, its metrics are valid; failed: the simulation failed or timed out; input error: the case\u2019s parameters were refused. The table gives each failed case\u2019s message.' }));
  app.appendChild(counts);

  /* ------------------------------------------------------------ summary */
  /* each metric's distribution over the ok cases and its worst case (the largest value:
   * every error metric's worst), and for a Monte Carlo study which key dominates it:
   * the keys in order of the correlation ratio eta^2 (the share of the metric's variance
   * the key explains alone), with Spearman's rho and the SRC (src/study/sensitivity.c) */
  const S = D.summary;
  if (S && S.metrics.length && N) {
    const sum = el('section', { class: 'table', id: 'hs-summary' }, [el('h2', { text: 'Summary' }),
      el('p', { class: 'note', text: 'Per kept metric over the ok cases: percentiles (5th, 50th, 95th, interpolated between order statistics), the largest value and the case that gave it, with that case\u2019s keys; where the study gives a goal (goals:), how many of the cases meet it.' + (S.sensitivity ? ' Dominant key: the largest correlation ratio eta\u00b2 (the share of the metric\u2019s variance that key explains alone, bias-corrected; it also sees an error that grows with a deviation of either sign). Spearman\u2019s rho: the monotone part; SRC: the linear part (R\u00b2 of the linear fit).' : '') })]);
    const goals = S.metrics.some((s) => s.within !== null && s.within !== undefined);
    const head = ['metric', 'unit', 'n', 'p5', 'median', 'p95', 'max', 'worst case'];
    if (goals) head.push('within the goal');
    if (S.sensitivity) head.push('dominant key (eta\u00b2, rho, SRC)', 'R\u00b2');
    const t = el('table', { class: 'results', id: 'hs-summary-table' });
    t.appendChild(el('thead', {}, [el('tr', {}, head.map((h) => el('th', { text: h })))]));
    const body = el('tbody');
    const rowOf = new Map(D.id.map((id, i) => [id, i]));
    S.metrics.forEach((s, j) => {
      const M = D.metrics[j];
      const w = s.worst_id === null ? null : rowOf.get(s.worst_id);
      const worst = s.worst_id === null ? '' : 'case ' + s.worst_id + (w === undefined ? '' : ': ' + D.keys.map((K, k) => K.name + ' = ' + keyTextOf(k, w)).join(', '));
      const cells = [M.name, M.unit, String(s.n), show(s.p5), show(s.p50), show(s.p95), show(s.max), worst];
      if (goals) {
        const bound = [s.goal_min !== null ? '>= ' + fmt(s.goal_min, 6) : null, s.goal_max !== null ? '<= ' + fmt(s.goal_max, 6) : null].filter(Boolean).join(' and ');
        cells.push(s.within === null || s.within === undefined ? '' : s.within + ' of ' + s.n + ' ' + bound + ' ' + M.unit);
      }
      if (S.sensitivity) {
        const dom = s.order.filter((k) => s.eta2[k] !== null).slice(0, 3).map((k) => D.keys[k].name + ' (' + fmt(s.eta2[k], 2) + ', ' + fmt(s.rho[k], 2) + ', ' + fmt(s.src[k], 2) + ')');
        cells.push(dom.join('; '), s.r2 === null ? '' : fmt(s.r2, 3));
      }
      body.appendChild(el('tr', { 'data-metric': M.name }, cells.map((c, q) => el('td', { class: q >= 2 && q <= 6 ? 'num' : q >= 7 ? 'msg' : '', text: c }))));
    });
    t.appendChild(body);
    sum.appendChild(el('div', { class: 'scroll' }, [t]));
    app.appendChild(sum);
  }
  function keyTextOf(k, i) { const K = D.keys[k], v = D.x[k][i]; return K.numeric ? fmt(v, 4) + ' ' + K.unit : String(v); }

  /* ------------------------------------------------------------ results table */
  const cols = [{ label: 'id', v: (i) => D.id[i], n: (i) => D.id[i] },
    { label: 'status', v: (i) => D.status[i] }];
  D.keys.forEach((K, k) => cols.push({ label: withUnit(K), title: K.description, v: (i) => D.x[k][i],
    n: K.numeric ? (i) => D.x[k][i] : null }));
  if (D.optimize) {
    cols.push({ label: 'objective (-)', title: P.objective || '', v: (i) => D.objective[i], n: (i) => num(D.objective[i]) });
    cols.push({ label: 'feasible', v: (i) => (D.feasible[i] === null ? null : D.feasible[i] ? 'yes' : 'no') });
  }
  D.metrics.forEach((M, j) => cols.push({ label: withUnit(M), title: M.description, metric: j,
    v: (i) => D.m[j][i], n: (i) => num(D.m[j][i]) }));
  cols.push({ label: 'message', v: (i) => D.message[i], wide: true });

  const hashPage = /[#&]page=(\d+)/.exec(location.hash);
  const pageSize = hashPage ? Math.max(1, Number(hashPage[1])) : 50;
  let order = [...Array(N).keys()], sortCol = -1, sortDir = 1, page = 0;
  const pages = () => Math.max(1, Math.ceil(N / pageSize));
  const table = el('table', { class: 'results', id: 'hs-results' });
  const thead = el('thead'), tbody = el('tbody');
  const headRow = el('tr');
  cols.forEach((c, ci) => {
    const th = el('th', { 'data-label': c.label, 'data-col': String(ci), title: (c.title ? c.title + '. ' : '') + 'Click to sort.' });
    th.appendChild(el('span', { text: c.label }));
    th.appendChild(el('span', { class: 'arrow' }));
    th.addEventListener('click', () => sortBy(ci));
    headRow.appendChild(th);
  });
  thead.appendChild(headRow);
  table.appendChild(thead);
  table.appendChild(tbody);
  const first = el('button', { type: 'button', id: 'hs-first', text: '\u00ab' });
  const prev = el('button', { type: 'button', id: 'hs-prev', text: '\u2039 previous' });
  const next = el('button', { type: 'button', id: 'hs-next', text: 'next \u203a' });
  const last = el('button', { type: 'button', id: 'hs-last', text: '\u00bb' });
  const where = el('span', { id: 'hs-where', class: 'mono' });
  first.addEventListener('click', () => goTo(0));
  prev.addEventListener('click', () => goTo(page - 1));
  next.addEventListener('click', () => goTo(page + 1));
  last.addEventListener('click', () => goTo(pages() - 1));

  function sortBy(ci) {
    sortDir = ci === sortCol ? -sortDir : 1;
    sortCol = ci;
    const c = cols[ci];
    const key = (i) => { const v = c.n ? c.n(i) : c.v(i); return v === null || v === undefined ? null : v; };
    order.sort((a, b) => {
      const va = key(a), vb = key(b);
      if (va === null || vb === null) return va === vb ? a - b : va === null ? 1 : -1; /* missing last */
      if (va < vb) return -sortDir;
      if (va > vb) return sortDir;
      return a - b;
    });
    [...headRow.children].forEach((th, k) => { th.lastChild.textContent = k === sortCol ? (sortDir > 0 ? ' \u25b2' : ' \u25bc') : ''; });
    goTo(0);
  }
  function goTo(p) {
    page = Math.max(0, Math.min(pages() - 1, p));
    tbody.textContent = '';
    const a = page * pageSize, b = Math.min(N, a + pageSize);
    for (let r = a; r < b; ++r) {
      const i = order[r];
      const tr = el('tr', { class: 'st-' + D.status[i], 'data-id': String(D.id[i]) });
      cols.forEach((c) => {
        const v = c.v(i);
        const numeric = typeof v === 'number' || v === 'inf' || v === '-inf';
        tr.appendChild(el('td', { class: numeric ? 'num' : c.wide ? 'msg' : '', 'data-v': v === null || v === undefined ? '' : String(v),
          text: numeric ? show(v) : v === null || v === undefined ? '' : String(v) }));
      });
      tbody.appendChild(tr);
    }
    where.textContent = N ? 'cases ' + (a + 1) + '\u2013' + b + ' of ' + N + (sortCol >= 0 ? ', sorted by ' + cols[sortCol].label + (sortDir > 0 ? ' (ascending)' : ' (descending)') : '') : 'no cases stored';
    first.disabled = prev.disabled = page === 0;
    next.disabled = last.disabled = page >= pages() - 1;
  }
  const results = el('section', { class: 'table' }, [el('h2', { text: 'Results' }),
    el('p', { class: 'note', text: 'One row per case stored: the varied keys\u2019 values and the kept metrics, in SI units (the unit after each name; - for a ratio or a count). A failed case has no metrics; its message says why. \u221e: does not occur in the run (a tolerance never reached). Click a column\u2019s header to sort by it, again to reverse.' })]);
  if (D.stride > 1)
    results.appendChild(el('p', { class: 'note warn', text: 'A large study: this page keeps every ' + ordinal(D.stride) + ' of the ' + D.cases_total + ' cases (' + N + ' rows; hscara report --max-rows sets the limit). The counts above are over every case; hscara results ' + P.database + ' prints them all.' }));
  results.appendChild(el('div', { class: 'pager' }, [first, prev, where, next, last]));
  results.appendChild(el('div', { class: 'scroll' }, [table]));
  app.appendChild(results);
  goTo(0);

  /* ------------------------------------------------------------ figures */
  const figs = el('section', { class: 'plots' }, [el('h2', { text: 'Figures' }),
    el('p', { class: 'note', text: 'Each kept metric against each varied key (on a logarithmic axis when its values span two decades or more). In a grid, one line for each combination of the other keys\u2019 values; otherwise one point per case. Failed cases and values that do not occur (\u221e) are not drawn. Drag to zoom, double-click to zoom out; the legend shows the values under the cursor and hides a series when clicked.' })]);
  app.appendChild(figs);
  const grid = el('div', { class: 'figs' });
  figs.appendChild(grid);
  const charts = [];
  const keyNum = (k, i) => { const K = D.keys[k], v = D.x[k][i]; if (K.numeric) return typeof v === 'number' ? v : null; const j = K.levels.indexOf(v); return j >= 0 ? j : null; };
  const keyText = (k, i) => (D.keys[k].numeric ? fmt(D.x[k][i], 6) + ' ' + D.keys[k].unit : String(D.x[k][i]));
  const metricNum = (j, i) => { const v = D.m[j][i]; return D.status[i] === 'ok' && typeof v === 'number' ? v : null; };

  /* the figure's data: lines when the cases form a grid over key k for at most 8
   * combinations of the other keys, else one point per case in order of k */
  function figureData(j, k) {
    const others = D.keys.map((_, q) => q).filter((q) => q !== k);
    const groups = new Map();
    let dup = false;
    for (let i = 0; i < N; ++i) {
      const x = keyNum(k, i);
      if (x === null) continue;
      const sig = others.map((q) => String(D.x[q][i])).join('\u0001');
      if (!groups.has(sig)) groups.set(sig, { first: i, pts: new Map() });
      const g = groups.get(sig);
      if (g.pts.has(x)) dup = true;
      g.pts.set(x, metricNum(j, i));
    }
    const gl = [...groups.values()];
    if (!dup && gl.length <= 8 && gl.every((g) => g.pts.size >= 2)) {
      const xs = [...new Set(gl.flatMap((g) => [...g.pts.keys()]))].sort((a, b) => a - b);
      return { lines: true, x: xs, series: gl.map((g) => ({
        label: others.length ? others.map((q) => D.keys[q].name + ' = ' + keyText(q, g.first)).join(', ') : D.metrics[j].name,
        y: xs.map((x) => (g.pts.has(x) ? g.pts.get(x) : null)) })) };
    }
    const idx = [...Array(N).keys()].filter((i) => keyNum(k, i) !== null).sort((a, b) => keyNum(k, a) - keyNum(k, b));
    return { lines: false, x: idx.map((i) => keyNum(k, i)), series: [{ label: D.metrics[j].name + ' (every case)', y: idx.map((i) => metricNum(j, i)) }] };
  }

  /* two figures a row (each box adds its padding, border and the gap) */
  const chartWidth = (box) => Math.max(320, Math.floor(((box.clientWidth || 1200) - 50) / 2));
  function plot(container, title, xAxis, yAxis, fd, xopts) {
    const box = el('div', { class: 'chart' });
    container.appendChild(box);
    const series = [{ label: xAxis, value: xopts.value || ((u, v) => fmt(v, 6)) }].concat(fd.series.map((s, q) => ({
      label: s.label, stroke: PALETTE[q % PALETTE.length], width: 1.5,
      paths: s.line === false || !fd.lines ? () => null : undefined,
      points: { show: true, size: fd.lines ? 6 : 5, fill: PALETTE[q % PALETTE.length] },
      value: (u, v) => fmt(v, 6) })));
    const opts = { title: title, width: chartWidth(container), height: 260,
      scales: { x: Object.assign({ time: false }, xopts.scale || {}) },
      cursor: { drag: { x: true, y: false } }, series: series,
      axes: [Object.assign({ label: xAxis, values: ticks }, xopts.axis || {}), { label: yAxis, size: 70, values: ticks }] };
    const u = new uPlot(opts, [fd.x].concat(fd.series.map((s) => s.y)), box);
    /* the last series with data is drawn on top: its colour shows on the canvas */
    let drawn = 0;
    fd.series.forEach((s, q) => { if (s.y.some((v) => v !== null)) drawn = q; });
    const chart = { u: u, title: title, stroke: PALETTE[drawn % PALETTE.length],
      nonnull: fd.series.reduce((n, s) => n + s.y.filter((v) => v !== null).length, 0) };
    charts.push(chart);
    return chart;
  }
  function metricChart(container, j, k) {
    const K = D.keys[k], M = D.metrics[j];
    const xopts = {};
    if (!K.numeric) {
      xopts.scale = { range: [-0.5, K.levels.length - 0.5] };
      xopts.axis = { splits: () => K.levels.map((_, q) => q), values: (u, vals) => vals.map((v) => K.levels[v] || '') };
      xopts.value = (u, v) => (v === null ? '\u2014' : K.levels[v] || '');
    } else {
      /* a logarithmic axis for a key the study scales so, or whose values span two
       * decades or more */
      const xs = D.x[k].filter((v) => typeof v === 'number');
      if (xs.length && xs.every((v) => v > 0) && (K.log_scale || Math.max(...xs) >= 100 * Math.min(...xs)))
        xopts.scale = { distr: 3 };
    }
    return plot(container, M.name + ' against ' + K.name, withUnit(K), withUnit(M), figureData(j, k), xopts);
  }

  /* an optimisation: the objective of every evaluation and the best feasible so far */
  if (D.optimize) {
    let best = null;
    const bestSoFar = D.objective.map((o, i) => { const v = num(o); if (D.feasible[i] && v !== null && isFinite(v) && (best === null || v < best)) best = v; return best; });
    plot(grid, 'Objective against evaluation' + (P.objective ? ': ' + P.objective : ''), 'evaluation (case id)', 'objective (-)',
      { lines: true, x: D.id.slice(), series: [{ label: 'every evaluation', y: D.objective.map((o) => { const v = num(o); return v !== null && isFinite(v) ? v : null; }), line: false },
        { label: 'best feasible so far', y: bestSoFar }] }, {});
  }
  /* the metrics that vary over the ok cases, against every key with two values or more */
  const constant = [];
  const varying = D.metrics.map((M, j) => j).filter((j) => {
    const v = [...Array(N).keys()].map((i) => metricNum(j, i)).filter((y) => y !== null && isFinite(y));
    if (v.length && Math.min(...v) < Math.max(...v)) return true;
    constant.push(D.metrics[j].name + (v.length ? ' = ' + fmt(v[0], 6) + ' ' + D.metrics[j].unit : ': no value'));
    return false;
  });
  const keys = D.keys.map((K, k) => k).filter((k) => new Set(D.x[k].filter((v) => v !== null)).size >= 2);
  const MAX_CHARTS = 48;
  let made = 0;
  varying.forEach((j) => keys.forEach((k) => { if (made++ < MAX_CHARTS) metricChart(grid, j, k); }));
  if (made > MAX_CHARTS)
    figs.appendChild(el('p', { class: 'note warn', text: 'The first ' + MAX_CHARTS + ' of ' + made + ' figures are drawn; choose others below.' }));
  if (constant.length)
    figs.appendChild(el('p', { class: 'note', text: 'Not drawn, the same in every ok case: ' + constant.join('; ') + '.' }));
  if (!varying.length || !keys.length)
    figs.appendChild(el('p', { class: 'note', text: 'No figure: no metric varies over the ok cases, or no key takes two values.' }));

  const custom = el('div', { class: 'figs' });
  const pickM = el('select', { id: 'hs-metric' }), pickK = el('select', { id: 'hs-key' });
  D.metrics.forEach((M, j) => pickM.appendChild(el('option', { value: j, text: withUnit(M) + (M.description ? ': ' + M.description : '') })));
  D.keys.forEach((K, k) => pickK.appendChild(el('option', { value: k, text: withUnit(K) })));
  const add = el('button', { type: 'button', id: 'hs-add', text: 'Plot' });
  add.addEventListener('click', () => metricChart(custom, Number(pickM.value), Number(pickK.value)));
  figs.appendChild(el('div', { class: 'choose' }, [el('h3', { text: 'Your figure' }),
    el('p', { class: 'note', text: 'Any kept metric against any varied key.' }), pickM, ' against ', pickK, ' ', add]));
  figs.appendChild(custom);

  /* ------------------------------------------------------------ provenance */
  const prov = el('section', { class: 'prov' }, [el('h2', { text: 'Provenance' })]);
  prov.appendChild(facts([['database', P.database], ['study', P.study_name], ['kind', P.study_kind],
    ['cases in the study', P.ncases === null ? 'as the optimiser asks' : P.ncases], ['objective', P.objective],
    ['written by', P.version ? 'hscara ' + P.version : null], ['started (UTC)', P.created_utc],
    ['report written by', P.report_generator + ', ' + P.report_date_utc]].filter((r) => r[0] !== 'objective' || D.optimize)));
  prov.appendChild(el('details', { id: 'hs-study' }, [el('summary', { text: 'Study file (YAML, as hscara sweep read it)' }),
    el('pre', { text: D.study_text || 'The database carries no study text.' })]));
  prov.appendChild(licence(D));
  app.appendChild(prov);

  /* ------------------------------------------------------------ test hook */
  if (/^#hs-test/.test(location.hash)) {
    const out = [['counts', C.ok, C.failed, C.input, C.stored].join(' ')];
    const st = document.getElementById('hs-summary-table');
    if (st) [...st.tBodies[0].rows].forEach((tr) => out.push(['summary'].concat([...tr.cells].map((td) => td.textContent.replace(/[\t\n\r]/g, ' '))).join('\t')));
    out.push(['header'].concat([...headRow.children].map((th) => th.dataset.label)).join('\t'));
    const cells = () => [...tbody.children].map((tr) => ['row'].concat([...tr.children].map((td) => td.dataset.v.replace(/[\t\n\r]/g, ' '))).join('\t'));
    first.click();
    out.push('pages ' + pages());
    for (let p = 0; p < pages(); ++p) {
      if (p) next.click();
      out.push('page ' + page + ' ' + tbody.children.length);
      cells().forEach((r) => out.push(r));
    }
    const firstMetric = cols.findIndex((c) => c.metric === 0);
    if (firstMetric >= 0) {
      const th = headRow.children[firstMetric];
      th.click();
      out.push('sorted asc ' + tbody.children[0].children[firstMetric].dataset.v);
      th.click();
      out.push('sorted desc ' + tbody.children[0].children[firstMetric].dataset.v);
    }
    setTimeout(() => { /* the plots are drawn by now (uPlot draws after the script that made them) */
      out.push('plots ' + charts.length);
      charts.forEach((c, k) => out.push(['plot', k, c.u.data[0].length, c.u.series.length - 1, c.nonnull,
        inked(c.u, c.stroke)].join(' ')));
      result(out);
    }, 500);
  }
})();
