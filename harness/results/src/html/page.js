// report.html's own script: draws the page's model (the JSON in #model,
// written by harness/results/src/html/mod.rs) with uPlot. When every plot is
// drawn, <body data-status> reads "drawn" (and data-plots their number); an
// error anywhere sets it to "error: ..." and shows it at the top of the page.
"use strict";
(function () {
  const body = document.body;
  function fail(msg) {
    body.dataset.status = "error: " + msg;
    const e = document.createElement("div");
    e.className = "callout bad";
    e.textContent = "This page failed to draw: " + msg;
    document.getElementById("page").prepend(e);
  }
  window.addEventListener("error", (ev) => fail(ev.message || String(ev)));

  // Units that take an SI prefix on the ticks and in the values.
  const PREFIXED = new Set(["m", "s", "V", "A", "W", "J", "N", "Hz", "F", "C", "Ohm", "m/s", "m/s2", "N.m", "rad", "rad/s", "Wh"]);
  const PREFIX = { "-15": "f", "-12": "p", "-9": "n", "-6": "µ", "-3": "m", "0": "", "3": "k", "6": "M", "9": "G" };
  const show = (u) => (u === "Ohm" ? "Ω" : u);

  function exp3(m) {
    return Math.max(-15, Math.min(9, Math.floor(Math.log10(m) / 3 + 1e-9) * 3));
  }
  function trim(t) {
    return t.indexOf(".") >= 0 && t.indexOf("e") < 0 ? t.replace(/0+$/, "").replace(/\.$/, "") : t;
  }
  // One value with its unit: 4 significant digits, an SI prefix where the
  // unit takes one (75.78 µJ), else plain or with an exponent.
  function value(v, unit) {
    if (v == null || !isFinite(v)) return "–";
    unit = unit || "";
    if (v === 0) return "0" + (unit ? " " + show(unit) : "");
    if (PREFIXED.has(unit)) {
      const e = exp3(Math.abs(v));
      return trim((v / Math.pow(10, e)).toPrecision(4)) + " " + PREFIX[e] + show(unit);
    }
    return number(v) + (unit ? " " + show(unit) : "");
  }
  // A number without a unit: as the harness prints them (4 to 5 digits).
  function number(v) {
    if (v == null || !isFinite(v)) return "–";
    const a = Math.abs(v);
    if (v === 0) return "0";
    if (a >= 1e-3 && a < 1e5) return trim(v.toPrecision(5));
    const [m, e] = v.toExponential(3).split("e");
    return trim(m) + "e" + e.replace("+", "");
  }
  // Ticks of a logarithmic axis: the decades (and 2, 5 between them over
  // less than three decades), with an SI prefix.
  function logTicks(splits, unit, u, key) {
    const sc = u.scales[key];
    const decades = Math.log10(sc.max / sc.min);
    return splits.map((v) => {
      if (v == null || !(v > 0)) return "";
      const m = Math.round(v / Math.pow(10, Math.floor(Math.log10(v) + 1e-9)));
      if (!(m === 1 || (decades < 3 && (m === 2 || m === 5)))) return "";
      const e = exp3(v);
      const p = trim((v / Math.pow(10, e)).toPrecision(3));
      const pre = PREFIXED.has(unit) || !unit ? PREFIX[e] : e ? "e" + e : "";
      return p + (pre || unit ? " " : "") + pre + show(unit || "");
    });
  }
  // Ticks of a linear axis: one prefix for the axis, decimals from the step.
  function ticks(splits, unit) {
    const fin = splits.filter((v) => v != null && isFinite(v));
    const m = Math.max(...fin.map(Math.abs));
    if (!(m > 0)) return splits.map((v) => (v == null ? "" : "0"));
    const step = fin.length > 1 ? Math.abs(fin[1] - fin[0]) : m;
    let scale = 1, suffix = unit ? " " + show(unit) : "";
    if (PREFIXED.has(unit)) {
      const e = exp3(m);
      scale = Math.pow(10, e);
      suffix = " " + PREFIX[e] + show(unit);
    } else if (m >= 1e5 || m < 1e-3) {
      const e = exp3(m);
      scale = Math.pow(10, e);
      suffix = "e" + e + suffix;
    }
    // As many decimals as the step needs (2.5 V: one).
    let dec = 0;
    const st = step / scale;
    while (dec < 9 && Math.abs(st * Math.pow(10, dec) - Math.round(st * Math.pow(10, dec))) > 1e-6 * Math.max(1, st * Math.pow(10, dec))) dec++;
    return splits.map((v) => {
      if (v == null) return "";
      if (Math.abs(v) < step * 1e-6) v = 0;
      return (v / scale).toFixed(dec) + suffix;
    });
  }

  const model = JSON.parse(document.getElementById("model").textContent);
  const page = document.getElementById("page");
  page.textContent = "";
  const el = (tag, cls, text) => {
    const e = document.createElement(tag);
    if (cls) e.className = cls;
    if (text != null) e.textContent = text;
    return e;
  };

  // Header: title, subtitle, facts, the sections' contents.
  const head = el("header");
  head.append(el("h1", null, model.title));
  if (model.subtitle) head.append(el("p", "subtitle", model.subtitle));
  if (model.facts.length) {
    const dl = el("dl", "facts");
    for (const [k, v] of model.facts) {
      const d = el("div");
      d.append(el("dt", null, k), el("dd", null, v));
      dl.append(d);
    }
    head.append(dl);
  }
  const nav = el("nav");
  model.sections.forEach((s, i) => {
    const a = el("a", null, s.title);
    a.href = "#section-" + i;
    nav.append(a);
  });
  head.append(nav);
  page.append(head);

  function cellText(c, col) {
    if (c === null || c === undefined) return ["–", ""];
    if (typeof c === "number") return [number(c), String(c)];
    if (typeof c === "string") return [c, ""];
    return [c.text, ""];
  }
  function sortKey(c) {
    if (typeof c === "number") return c;
    if (c === null || c === undefined) return null;
    return typeof c === "string" ? c : c.text;
  }

  function table(t) {
    const wrap = el("div", "table-wrap");
    if (t.caption) wrap.append(el("p", "caption", t.caption));
    const tab = el("table");
    const thead = el("thead");
    const tr = el("tr");
    const numeric = t.columns.map((_, j) => t.rows.some((r) => typeof r[j] === "number"));
    t.columns.forEach((c, j) => {
      const th = el("th", numeric[j] ? "num" : null, c.name + (c.unit ? " [" + c.unit + "]" : ""));
      if (t.sortable) {
        th.classList.add("sortable");
        th.title = "sort by " + c.name;
        th.addEventListener("click", () => sortBy(j, th));
      }
      tr.append(th);
    });
    thead.append(tr);
    tab.append(thead);
    const tbody = el("tbody");
    const marked = new Set(t.marked);
    const rows = t.rows.map((r, i) => {
      const row = el("tr", marked.has(i) ? "marked" : null);
      r.forEach((c, j) => {
        const [text, full] = cellText(c);
        const td = el("td", numeric[j] ? "num" : null, text);
        if (full) td.title = full;
        if (c && typeof c === "object") td.classList.add("tone-" + c.tone);
        row.append(td);
      });
      row._cells = r;
      return row;
    });
    rows.forEach((r) => tbody.append(r));
    tab.append(tbody);
    let last = -1, dir = 1;
    function sortBy(j, th) {
      dir = last === j ? -dir : 1;
      last = j;
      tab.querySelectorAll("th").forEach((h) => h.classList.remove("up", "down"));
      th.classList.add(dir > 0 ? "up" : "down");
      const sorted = rows.slice().sort((a, b) => {
        const x = sortKey(a._cells[j]), y = sortKey(b._cells[j]);
        if (x === null) return 1;
        if (y === null) return -1;
        return (typeof x === "number" && typeof y === "number" ? x - y : String(x).localeCompare(String(y))) * dir;
      });
      sorted.forEach((r) => tbody.append(r));
    }
    const scroll = el("div", "scroll");
    scroll.append(tab);
    wrap.append(scroll);
    if (t.marked.length && t.marked_label) {
      const k = el("p", "caption");
      k.append(el("span", "swatch marked"), document.createTextNode(" " + t.marked_label));
      wrap.append(k);
    }
    return wrap;
  }

  // Plots, and the groups whose x zooms together.
  const plots = [];
  const groups = {};
  let syncing = false;

  function axisTitle(a) {
    return a.label + (a.unit ? " [" + show(a.unit) + "]" : "");
  }

  function plot(p, holder) {
    const box = el("figure", "plot");
    if (p.title) box.append(el("figcaption", null, p.title));
    const area = el("div", "plot-area");
    box.append(area);
    if (p.note) box.append(el("p", "note", p.note));
    holder.append(box);
    const log = p.y.log;
    const positive = (v) => (v != null && v > 0 ? v : null);
    const data = [p.xs].concat(p.series.map((s) => (log || (s.right && p.y2 && p.y2.log) ? s.values.map(positive) : s.values)));
    const axis = (a, side, scale) => ({
      scale: scale,
      side: side,
      label: axisTitle(a),
      labelSize: 20,
      size: side === 2 ? 46 : 84,
      stroke: "#333",
      grid: { stroke: "#e6e6e6", width: 1 },
      ticks: { stroke: "#ccc" },
      values: a.log ? (u, splits) => logTicks(splits, a.unit, u, scale) : (u, splits) => ticks(splits, a.unit),
    });
    const axes = [axis(p.x, 2, "x"), axis(p.y, 3, "y")];
    const scales = { x: { time: false, distr: p.x.log ? 3 : 1 }, y: { distr: log ? 3 : 1 } };
    // A scatter's points stand clear of the plot's edges.
    if (p.series.some((s) => s.points)) {
      scales.x.range = (u, lo, hi) => {
        if (lo == null || !(hi >= lo)) return [lo, hi];
        if (p.x.log && lo > 0) {
          // Out to whole decades, where a logarithmic axis's ticks are.
          const f = Math.pow(hi / lo || 10, 0.05);
          return [Math.pow(10, Math.floor(Math.log10(lo / f))), Math.pow(10, Math.ceil(Math.log10(hi * f)))];
        }
        const d = hi > lo ? 0.05 * (hi - lo) : Math.abs(lo) * 0.1 || 1;
        return [lo - d, hi + d];
      };
    }
    if (p.y2) {
      const a = axis(p.y2, 1, "y2");
      a.grid = { show: false };
      axes.push(a);
      scales.y2 = { distr: p.y2.log ? 3 : 1 };
    }
    const series = [{ label: axisTitle(p.x), value: (u, v) => value(v, p.x.unit) }].concat(
      p.series.map((s) => ({
        label: s.name,
        stroke: s.colour,
        width: s.width,
        scale: s.right ? "y2" : "y",
        spanGaps: true,
        paths: s.points ? () => null : undefined,
        // A line of few points (a Pareto front) shows them too.
        points:
          s.points || s.values.filter((v) => v != null).length <= 60
            ? { show: true, size: s.points ? 9 : 8, stroke: s.colour, fill: s.colour }
            : { show: false },
        value: (u, v) => value(v, s.unit),
      }))
    );
    const hooks = {
      draw: [
        (u) => {
          if (!p.mark) return;
          const x = u.valToPos(p.mark[0], "x", true);
          const ctx = u.ctx;
          ctx.save();
          ctx.strokeStyle = "#555";
          ctx.setLineDash([6, 4]);
          ctx.lineWidth = 1.5 * devicePixelRatio;
          ctx.beginPath();
          ctx.moveTo(x, u.bbox.top);
          ctx.lineTo(x, u.bbox.top + u.bbox.height);
          ctx.stroke();
          ctx.fillStyle = "#333";
          ctx.textAlign = "left";
          ctx.textBaseline = "alphabetic";
          ctx.font = 12 * devicePixelRatio + "px sans-serif";
          ctx.fillText(p.mark[1], x + 4 * devicePixelRatio, u.bbox.top + 14 * devicePixelRatio);
          ctx.restore();
        },
      ],
      setScale: [
        (u, key) => {
          if (key !== "x" || syncing || !p.group) return;
          syncing = true;
          for (const o of groups[p.group]) {
            if (o !== u) o.setScale("x", { min: u.scales.x.min, max: u.scales.x.max });
          }
          syncing = false;
        },
      ],
    };
    const opts = {
      width: Math.max(300, area.clientWidth || 800),
      height: p.height,
      scales: scales,
      axes: axes,
      series: series,
      hooks: hooks,
      cursor: p.group ? { sync: { key: p.group }, drag: { x: true, y: false } } : { drag: { x: true, y: true } },
      legend: { live: true },
    };
    const u = new uPlot(opts, data, area);
    plots.push([u, area]);
    if (p.group) (groups[p.group] = groups[p.group] || []).push(u);
  }

  model.sections.forEach((s, i) => {
    const sec = el("section");
    sec.id = "section-" + i;
    sec.append(el("h2", null, s.title));
    page.append(sec);
    for (const b of s.blocks) {
      if (b.kind === "text") sec.append(el("p", null, b.text));
      else if (b.kind === "callout") sec.append(el("div", "callout " + b.tone, b.text));
      else if (b.kind === "table") sec.append(table(b));
      else if (b.kind === "plot") plot(b, sec);
      else if (b.kind === "grid") {
        const g = el("div", "grid");
        sec.append(g);
        b.plots.forEach((p) => plot(p, g));
      } else throw new Error("unknown block kind " + b.kind);
    }
  });

  let resizing = null;
  window.addEventListener("resize", () => {
    clearTimeout(resizing);
    resizing = setTimeout(() => {
      for (const [u, area] of plots) u.setSize({ width: Math.max(300, area.clientWidth), height: u.height });
    }, 100);
  });
  // The plots, for a look from the browser's console (and the tests).
  window.harnessReport = { plots: plots.map((p) => p[0]) };
  // uPlot draws in a microtask queued by its constructor: this one runs after.
  Promise.resolve().then(() => {
    if (body.dataset.status.startsWith("error")) return;
    body.dataset.plots = String(plots.length);
    body.dataset.status = "drawn";
  });
})();
