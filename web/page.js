/* hscara report pages: what the run page (report.js) and the study page (study.js) share.
 * Both read their data from #hs-data (src/report/) and draw into #app. */
window.hsPage = (function () {
  'use strict';
  /* Okabe-Ito: distinguishable with the common colour-vision deficiencies */
  const PALETTE = ['#0072B2', '#D55E00', '#009E73', '#CC79A7', '#E69F00', '#56B4E9', '#000000'];

  function el(tag, attrs, kids) {
    const e = document.createElement(tag);
    for (const k in attrs || {}) {
      if (k === 'text') e.textContent = attrs[k];
      else if (k === 'class') e.className = attrs[k];
      else e.setAttribute(k, attrs[k]);
    }
    (kids || []).forEach((c) => e.appendChild(typeof c === 'string' ? document.createTextNode(c) : c));
    return e;
  }
  const fmt = (v, p) => (v === null || v === undefined || Number.isNaN(v) ? '\u2014'
    : (typeof v === 'string' ? v : String(Number(v.toPrecision(p || 6)))));
  /* axis tick labels: exponent form for large magnitudes, with the fewest digits that
   * tell every tick from its neighbours */
  function ticks(u, vals) {
    const big = vals.some((v) => v !== null && Math.abs(v) >= 1e5);
    if (!big) return vals.map((v) => (v === null ? '' : String(Number(v.toPrecision(6)))));
    for (let p = 1; ; ++p) {
      const out = vals.map((v) => (v === null ? '' : v === 0 ? '0' : v.toExponential(p)));
      if (p >= 6 || new Set(out).size === out.length) return out;
    }
  }

  /* pixels of a colour ('#rrggbb') in a plot's canvas: the test hooks' proof of drawing */
  function inked(u, stroke) {
    const c = u.ctx.canvas, img = u.ctx.getImageData(0, 0, c.width, c.height).data;
    const r = parseInt(stroke.slice(1, 3), 16), g = parseInt(stroke.slice(3, 5), 16), b = parseInt(stroke.slice(5, 7), 16);
    let n = 0;
    for (let k = 0; k < img.length; k += 4)
      if (img[k + 3] > 200 && Math.abs(img[k] - r) < 40 && Math.abs(img[k + 1] - g) < 40 && Math.abs(img[k + 2] - b) < 40) ++n;
    return n;
  }

  /* 1st, 2nd, 3rd, 4th, ..., 11th, 12th, 13th, ..., 21st */
  function ordinal(n) {
    const t = n % 100, u = n % 10;
    return n + (t >= 11 && t <= 13 ? 'th' : u === 1 ? 'st' : u === 2 ? 'nd' : u === 3 ? 'rd' : 'th');
  }

  /* how a quantity in an SI unit is shown: pressures in MPa (a chamber's 2e7 Pa reads as
   * 20 MPa), everything else as it is. {unit, k}: shown value = k * SI value */
  const shown = (unit) => (unit === 'Pa' ? { unit: 'MPa', k: 1e-6 } : { unit: unit, k: 1 });

  /* the plotting library's notice, collapsed */
  const licence = (D) => el('details', {}, [el('summary', { text: 'Plots drawn with uPlot ' + D.plotlib + ' (MIT licence)' }),
    el('pre', { text: D.plotlib_license })]);

  /* a two-column table of [label, value] rows; null values say "not recorded" */
  function facts(rows) {
    const t = el('table');
    rows.forEach((r) => t.appendChild(el('tr', {}, [el('th', { text: r[0] }),
      el('td', { class: 'mono', text: r[1] === null || r[1] === undefined ? 'not recorded' : String(r[1]) })])));
    return t;
  }

  /* the test hooks' report, read by tests/test_report.c through --dump-dom */
  function result(lines) {
    lines.push('errors ' + window.hsErrors.length);
    window.hsErrors.forEach((e) => lines.push('error ' + e));
    lines.push('done');
    document.body.appendChild(el('pre', { id: 'hs-test-result', text: lines.join('\n') }));
  }

  return { PALETTE: PALETTE, el: el, fmt: fmt, ticks: ticks, inked: inked, licence: licence,
    facts: facts, result: result, ordinal: ordinal, shown: shown, data: () => JSON.parse(document.getElementById('hs-data').textContent) };
})();
