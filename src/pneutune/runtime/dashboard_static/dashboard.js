// pneutune dashboard: the rows of a run (live or replayed) in uPlot charts.  MIT, part of pneutune.
// Every row the server sends is kept (up to MAX_ROWS); the charts show a time window of them,
// redrawn at most every REDRAW_MS; pausing freezes the view, never the loop.
"use strict";
(function () {
  const MAX_ROWS = 600000;
  const PERIOD_FLOOR_S = 1e-6;  // below: a simulated clock's rounding, not a period (dashboard.PERIOD_FLOOR_S)
  const REDRAW_MS = 200;
  const COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#17becf", "#7f7f7f"];
  const $ = (id) => document.getElementById(id);

  const S = {
    hello: null, cols: [], idx: {}, data: [], n: 0, first: 0, charts: [], paused: false, frozen: {},
    viewEnd: null, dirty: false, droppedPage: 0, ended: null, trip: null, lastDraw: 0,
    latencies: [], received: 0, drawMs: 0, stopSent: false, ws: null, hist: null, histAt: -Infinity, errors: [],
  };

  // 5 significant figures; trailing zeros dropped only after a decimal point (31590 stays 31590, not 3159)
  function fmt(v, unit) {
    if (v === null || v === undefined || !isFinite(v)) return "–";
    const a = Math.abs(v);
    let s = a !== 0 && (a < 1e-3 || a >= 1e6) ? v.toExponential(3) : v.toPrecision(5);
    if (s.indexOf(".") >= 0 && s.indexOf("e") < 0) s = s.replace(/0+$/, "").replace(/\.$/, "");
    return unit && unit !== "1" ? s + " " + unit : s;
  }
  // y ticks every 1, 2, 2.5 or 5 x 10^k: with 1-2-5 alone a span of ±444 kPa gets one tick ("0") at 500
  const INCRS = [];
  for (let e = -12; e <= 12; e++) for (const m of [1, 2, 2.5, 5]) INCRS.push(+(m * Math.pow(10, e)).toPrecision(3));
  // p50 / p99 / max of finite values (nearest rank on the sorted copy: p99 <= max by construction)
  function stats(values) {
    const v = values.filter((x) => x !== null && x !== undefined && isFinite(x)).sort((a, b) => a - b);
    if (!v.length) return null;
    const rank = (q) => v[Math.min(v.length - 1, Math.max(0, Math.ceil(q * v.length) - 1))];
    return { n: v.length, p50: rank(0.5), p99: rank(0.99), max: v[v.length - 1], min: v[0], sorted: v };
  }
  function hasPeriods() {
    const c = col("period_error_s");
    if (!c) return false;
    for (let i = c.length - 1; i >= 0; i--) if (c[i] !== null && Math.abs(c[i]) >= PERIOD_FLOOR_S) return true;
    return false;
  }
  function col(name) { const i = S.idx[name]; return i === undefined ? null : S.data[i]; }
  function lastOf(name) { const c = col(name); return c && c.length ? c[c.length - 1] : null; }

  // ------------------------------------------------------------------ schema -> charts
  function setup(hello) {
    S.hello = hello;
    S.cols = hello.columns;
    S.idx = {};
    S.cols.forEach((c, i) => (S.idx[c] = i));
    S.data = S.cols.map(() => []);
    S.n = 0;
    const kind = hello.kind;
    $("title").textContent = kind === "twin" ? "pneutune rig-server: the twin's truth"
      : kind === "replay" ? "pneutune replay: " + (hello.log || "") : "pneutune run (live)";
    $("stop").hidden = kind !== "run";
    $("ctl").hidden = !hello.control;
    $("sliderbox").style.visibility = kind === "replay" ? "visible" : "hidden";
    // a replay opens on the whole run (its transient included); a live run follows the last WINDOW seconds
    $("window").value = kind === "replay" ? "" : ($("window").value || "10");
    $("window").placeholder = "all";
    S.viewEnd = null;
    S.moved = false;
    if (kind === "replay") setBadge("replay", "replay");
    $("config").textContent = JSON.stringify(hello.meta || {}, null, 1);
    const be = (hello.meta || {}).backend;
    $("device").textContent = kind === "twin" ? "the twin served as a T7 (" + ((hello.meta || {}).modbus || "") + ")"
      : be === "sim" ? "sim: the twin in-process (no device to check)" : "-";
    const host = $("panels");
    host.innerHTML = "";
    S.charts.forEach((c) => c.u.destroy());
    S.charts = [];
    for (const p of hello.panels) {
      const div = document.createElement("section");
      div.className = "panel";
      div.id = "panel-" + p.id;
      div.innerHTML = "<h2></h2><div class='chart'></div><div class='last'></div>";
      div.querySelector("h2").textContent = p.title + " (" + p.unit + ")";
      host.appendChild(div);
      const series = [{ label: "time (s)", value: (u, v) => fmt(v) }];
      p.series.forEach((s, i) => series.push({ label: s[1], stroke: COLORS[i % COLORS.length], width: 1.25, spanGaps: false,
        value: (u, v) => fmt(v) }));
      (p.consts || []).forEach((c) => series.push({ label: c.label, stroke: "#999", dash: [6, 4], width: 1, value: (u, v) => fmt(v) }));
      const id = p.id;
      const opts = {
        width: Math.max(480, div.clientWidth - 16), height: 200,
        scales: { x: { time: false }, y: { range: (u, lo, hi) => yRange(id, lo, hi) } },
        axes: [{ label: "time (s)", space: 50 }, { label: p.unit === "1" ? "(dimensionless)" : p.unit, size: 64, space: 16, incrs: INCRS }],
        series, legend: { live: true },
      };
      const u = new uPlot(opts, [[], ...series.slice(1).map(() => [])], div.querySelector(".chart"));
      const last = div.querySelector(".last");
      last.innerHTML = p.series.map((s) => "<span>" + s[1] + " <b data-col='" + s[0] + "'>–</b></span>").join("");
      S.charts.push({ p, u, last, scale: p.scale || 1 });
    }
    setupHist();
    S.dirty = true;
  }

  // autoscale, never narrower than the panel's floor (its sensor's noise: dashboard.span_floors)
  function yRange(id, lo, hi) {
    if (!$("autoscale").checked && S.frozen[id]) return S.frozen[id];
    if (lo === null || hi === null || !isFinite(lo) || !isFinite(hi)) return [0, 1];
    const ch = S.charts.find((c) => c.p.id === id);
    const floor = ch && ch.p.min_span ? ch.p.min_span : 0;
    const pad = (hi - lo) * 0.05;
    let a = lo - pad, b = hi + pad;
    if (b - a < floor) { const mid = (lo + hi) / 2; a = mid - floor / 2; b = mid + floor / 2; }
    if (a === b) { const d = Math.abs(a) * 0.05 || 1; a -= d; b += d; }
    return [a, b];
  }

  function setupHist() {
    const host = $("hist");
    host.innerHTML = "";
    const show = S.idx.period_error_s !== undefined;
    $("histpanel").hidden = true;  // shown by draw() once the column holds a real clock's periods
    if (!show) { S.hist = null; return; }
    S.hist = new uPlot({
      width: 680, height: 180, scales: { x: { time: false } },
      axes: [{ label: "period error (µs)" }, { label: "samples", size: 60, space: 16, incrs: INCRS }],
      series: [{ label: "bin (µs)" }, { label: "samples", stroke: "#1f77b4", fill: "#1f77b455",
        paths: uPlot.paths.bars({ size: [0.9, 40] }) }],
    }, [[], []], host);
  }

  // ------------------------------------------------------------------ rows in
  function addRows(rows) {
    const d = S.data, nc = S.cols.length;
    for (const r of rows) for (let i = 0; i < nc; i++) d[i].push(r[i]);
    S.n += rows.length;
    S.received += rows.length;
    if (d.length && d[0].length > MAX_ROWS) {
      const cut = d[0].length - MAX_ROWS;
      d.forEach((c) => c.splice(0, cut));
      S.first += cut;
    }
    const sent = S.idx.sent_unix_s;
    if (sent !== undefined && rows.length && S.hello.kind !== "replay") {
      const ts = rows[rows.length - 1][sent];
      if (ts !== null) {
        S.latencies.push(Date.now() / 1000 - ts);
        if (S.latencies.length > 500) S.latencies.shift();
      }
    }
    S.dirty = true;
  }

  function setBadge(text, cls) { const b = $("state"); b.textContent = text; b.className = "badge " + cls; }

  function onMessage(ev) {
    const m = JSON.parse(ev.data);
    if (m.t === "hello") setup(m);
    else if (m.t === "rows") { addRows(m.rows); S.droppedPage = m.dropped_page || 0; }
    else if (m.t === "device") $("device").textContent = JSON.stringify(m.device, null, 1);
    else if (m.t === "trip") { S.trip = m; $("trip").textContent = "trip at " + fmt(m.time_s) + " s: " + m.reason; S.dirty = true; }
    else if (m.t === "end") {
      S.ended = m;
      S.histAt = -Infinity;  // the distribution of the whole run, at the next draw (a replay ends within 1 s)
      $("outcome").textContent = JSON.stringify(m, null, 1);
      if (S.hello && S.hello.kind !== "replay") { setBadge("ended", "ended"); $("stop").disabled = true; }
      if (S.hello && S.hello.kind === "replay") $("sliderbox").style.visibility = "visible";
      S.dirty = true;
    } else if (m.t === "ack") $("ack").textContent = (m.ok ? "✓ " : "✗ ") + m.why;
  }

  // ------------------------------------------------------------------ drawing
  function lowerBound(arr, x) {
    let lo = 0, hi = arr.length;
    while (lo < hi) { const mid = (lo + hi) >> 1; if (arr[mid] < x) lo = mid + 1; else hi = mid; }
    return lo;
  }

  function draw() {
    if (!S.hello || !S.dirty) return;
    const t = col("time_s");
    if (!t || !t.length) return;
    const tEnd = t[t.length - 1];
    const slider = $("slider");
    slider.min = t[0]; slider.max = tEnd;
    // live: follow the last sample unless paused; a replay follows its rows in until the slider is moved
    const follow = !S.paused && (S.hello.kind !== "replay" || !S.moved);
    if (follow || S.viewEnd === null) { S.viewEnd = tEnd; slider.value = tEnd; }
    const end = Math.min(S.viewEnd, tEnd);
    $("slidertime").textContent = end.toFixed(3);
    const w = parseFloat($("window").value);
    const start = isFinite(w) && w > 0 ? end - w : -Infinity;
    const i0 = lowerBound(t, start), i1 = lowerBound(t, end + 1e-9);
    for (const ch of S.charts) {
      const cols = ch.p.series.map((s) => col(s[0]) || []);
      const buckets = Math.max(200, Math.floor(ch.u.bbox.width / devicePixelRatio) || 500);
      const [x, ys] = decimate(t, cols, i0, i1, buckets);
      const data = [x];
      for (const part of ys) data.push(ch.scale === 1 ? part : part.map((v) => (v === null ? null : v * ch.scale)));
      for (const k of ch.p.consts || []) data.push(x.map(() => k.value));
      ch.u.setData(data, true);
      for (const b of ch.last.querySelectorAll("b")) {
        const c = col(b.dataset.col) || [];
        const v = i1 > 0 ? c[i1 - 1] : null;
        b.textContent = fmt(v === null || v === undefined ? v : v * ch.scale, ch.p.unit);
      }
    }
    drawStats(i1);
    const periods = hasPeriods();  // the timing distribution only where there are periods (a real clock's)
    if (S.hist && $("histpanel").hidden === periods) $("histpanel").hidden = !periods;
    S.dirty = false;
  }

  // Min and max of each series per pixel column (spikes stay visible), the last sample exact:
  // a 10 s window at 1 kHz is 10 000 points per series, a chart ~500 pixels.
  function decimate(t, cols, i0, i1, buckets) {
    const n = i1 - i0;
    if (n <= 2 * buckets) return [t.slice(i0, i1), cols.map((c) => c.slice(i0, i1))];
    const x = [], ys = cols.map(() => []);
    const end = i1 - 1, step = (end - i0) / buckets;
    for (let b = 0; b < buckets; b++) {
      const a = i0 + Math.floor(b * step), e = Math.min(end, i0 + Math.floor((b + 1) * step));
      if (e <= a) continue;
      x.push(t[a], t[e - 1]);
      cols.forEach((c, k) => {
        let lo = null, hi = null, ilo = a, ihi = a;
        for (let i = a; i < e; i++) {
          const v = c[i];
          if (v === null || v === undefined) continue;
          if (lo === null || v < lo) { lo = v; ilo = i; }
          if (hi === null || v > hi) { hi = v; ihi = i; }
        }
        if (ilo <= ihi) ys[k].push(lo, hi); else ys[k].push(hi, lo);
      });
    }
    x.push(t[end]);
    cols.forEach((c, k) => ys[k].push(c[end] === undefined ? null : c[end]));
    return [x, ys];
  }

  function percentile(sorted, q) { return sorted.length ? sorted[Math.min(sorted.length - 1, Math.floor(q * sorted.length))] : null; }

  function drawStats(i1) {
    const states = S.hello.states || [];
    const st = lastOf("state");
    if (S.hello.kind !== "replay" && !S.ended && st !== null) setBadge(states[st] || "?", states[st] || "");
    if (S.hello.kind === "replay" && i1 > 0 && col("state")) {
      const s = col("state")[i1 - 1];
      setBadge("replay · " + (states[s] || "?"), "replay");
    }
    const items = [["rows", S.n]];
    const pick = (name) => { const c = col(name); return c && i1 > 0 ? c[i1 - 1] : null; };
    if (S.idx.overruns !== undefined) items.push(["overruns", pick("overruns")]);
    if (S.idx.io_misses !== undefined) items.push(["I/O misses", pick("io_misses")]);
    if (S.idx.io_misses === undefined && col("state")) items.push(["io-miss rows", col("state").slice(0, i1).filter((v) => v === 1).length]);
    if (S.idx.view_dropped !== undefined) items.push(["view rows dropped by the loop", lastOf("view_dropped")]);
    if (S.hello.kind !== "replay") items.push(["dropped for this page", S.droppedPage]);
    if (S.latencies.length) {
      const l = S.latencies.slice().sort((a, b) => a - b);
      items.push(["view latency median", fmt(percentile(l, 0.5) * 1e3, "ms")]);
    }
    if (S.hello.kind === "twin") {
      items.push(["DAC writes", lastOf("dac_writes")], ["late ticks", lastOf("late_ticks")], ["supply", fmt(lastOf("supply_kpa"), "kPa")]);
    }
    $("stats").innerHTML = items.map((it) => "<span>" + it[0] + " <b>" + (typeof it[1] === "string" ? it[1] : fmt(it[1])) + "</b></span>").join("");
    const now = performance.now();
    if (S.hist && now - S.histAt > 1000) { S.histAt = now; drawHist(i1); }
  }

  function drawHist(i1) {
    const c = col("period_error_s");
    if (!c || !hasPeriods()) return;
    const lo = Math.max(0, i1 - 50000);
    const st = stats(c.slice(lo, i1).map((x) => (x === null ? null : x * 1e6)));
    if (!st) return;
    const v = st.sorted;
    $("histtext").textContent = "last " + st.n + " samples: p50 " + fmt(st.p50, "µs") + ", p99 " + fmt(st.p99, "µs") + ", max " + fmt(st.max, "µs");
    const a = percentile(v, 0.001), b = Math.max(percentile(v, 0.999), a + 1);
    const nb = 40, wbin = (b - a) / nb, xs = [], ys = new Array(nb).fill(0);
    for (let i = 0; i < nb; i++) xs.push(a + (i + 0.5) * wbin);
    for (const x of v) { const k = Math.floor((x - a) / wbin); if (k >= 0 && k < nb) ys[k]++; else if (k >= nb) ys[nb - 1]++; else ys[0]++; }
    S.hist.setData([xs, ys]);
  }

  // Redraw at most every REDRAW_MS, and never more than a tenth of the time: on a machine the
  // loop shares with this browser, the page's drawing must stay small beside the loop.
  // A timer, not requestAnimationFrame: a frame loop at the display's rate keeps the browser
  // compositing 60 frames a second (a third of a core, measured) for a view that changes at 10 Hz.
  function loop() {
    const now = performance.now();
    S.lastDraw = now;
    try { draw(); } catch (e) { S.errors.push(String(e)); }
    const took = performance.now() - now;
    S.drawMs = 0.8 * S.drawMs + 0.2 * took;
    setTimeout(loop, Math.max(REDRAW_MS, 10 * S.drawMs));
  }

  // ------------------------------------------------------------------ operator
  function send(obj) {
    if (S.ws && S.ws.readyState === 1) { S.ws.send(JSON.stringify(obj)); return true; }
    return false;
  }
  function stop() {
    if (!S.hello || S.hello.kind !== "run" || S.ended) return;
    S.stopSent = true;
    $("ack").textContent = "stop requested…";
    if (!send({ cmd: "stop" })) fetch("api/stop", { method: "POST" }).then((r) => r.json()).then((j) => ($("ack").textContent = j.why));
  }
  $("stop").addEventListener("click", stop);
  document.addEventListener("keydown", (e) => { if (e.key === "Escape") { e.preventDefault(); stop(); } });
  $("pause").addEventListener("click", () => {
    S.paused = !S.paused;
    $("pause").textContent = S.paused ? "Resume view" : "Pause view";
    $("sliderbox").style.visibility = S.paused || (S.hello && S.hello.kind === "replay") ? "visible" : "hidden";
    S.dirty = true;
  });
  $("autoscale").addEventListener("change", () => {
    S.frozen = {};
    if (!$("autoscale").checked) for (const ch of S.charts) S.frozen[ch.p.id] = [ch.u.scales.y.min, ch.u.scales.y.max];
    S.dirty = true;
  });
  $("window").addEventListener("input", () => (S.dirty = true));
  $("slider").addEventListener("input", () => { S.viewEnd = parseFloat($("slider").value); S.moved = true; S.dirty = true; });
  $("setref").addEventListener("click", () => send({ cmd: "reference", mm: parseFloat($("refmm").value), token: $("token").value }));
  window.addEventListener("resize", () => {
    for (const ch of S.charts) ch.u.setSize({ width: Math.max(480, ch.u.root.parentNode.clientWidth - 16), height: 200 });
  });

  function connect() {
    const ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws");
    S.ws = ws;
    ws.onmessage = onMessage;
    ws.onclose = () => { if (!S.ended) setBadge("disconnected", "ended"); };
  }

  // for tests and scripts: what the page holds and what it plotted
  window.__dash = {
    rows: () => S.n,
    received: () => S.received,
    ended: () => S.ended,
    trip: () => S.trip,
    last: (name) => lastOf(name),
    column: (name) => col(name),
    plotted: (id) => { const ch = S.charts.find((c) => c.p.id === id); return ch ? ch.u.data : null; },
    latencies: () => S.latencies.slice(),
    droppedPage: () => S.droppedPage,
    redraw: () => { S.dirty = true; draw(); },
    errors: () => S.errors.slice(),
    fmt: (v, unit) => fmt(v, unit),
    stats: (values) => { const s = stats(values); if (s) delete s.sorted; return s; },
    ticks: (id) => { const ch = S.charts.find((c) => c.p.id === id); return ch ? [ch.u.axes[0]._splits || [], ch.u.axes[1]._splits || []] : null; },
    yRange: (id) => { const ch = S.charts.find((c) => c.p.id === id); return ch ? [ch.u.scales.y.min, ch.u.scales.y.max] : null; },
    state: S,
  };
  connect();
  setTimeout(loop, REDRAW_MS);
})();
