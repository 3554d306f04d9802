// The atlas page's data loading: one variant's detail entry fetched from its script file
// (ensemble/explorer/details.py) or from the inline table, decoded, and handed to the
// Bokeh data sources of the detail panel. Bokeh draws; this file only moves data.
if (!window.rotorAtlas) {
  // Entries by data set (a page's folder, or an inline store: two atlases in one notebook
  // keep theirs apart) and file number.
  const cache = {};
  const waiting = {};
  // A detail script names its file number; its data set is the folder it was loaded from.
  window.rotorAtlasData = function (k, entries) {
    const src = document.currentScript ? document.currentScript.src : "";
    const key = src.substring(0, src.lastIndexOf("/") + 1) + "/" + k;
    cache[key] = entries;
    (waiting[key] || []).forEach((f) => f());
    delete waiting[key];
  };
  const pad = (k) => String(k).padStart(5, "0");
  const decode = (s, kind) => {
    if (s === null || s === undefined) return null;
    const bin = atob(s);
    const bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    return kind === "f4" ? new Float32Array(bytes.buffer) : new Float64Array(bytes.buffer);
  };
  const load = (k, ctx) => new Promise((resolve, reject) => {
    const set = ctx.store ? "store:" + ctx.store.id : new URL(ctx.base, document.baseURI).href;
    const key = set + "/" + k;
    if (cache[key]) return resolve(cache[key]);
    if (ctx.store) {
      const all = JSON.parse(ctx.store.text);
      for (const f in all) cache[set + "/" + f] = all[f];
      return cache[key] ? resolve(cache[key]) : reject(new Error("no detail entry"));
    }
    const first = !waiting[key];
    (waiting[key] = waiting[key] || []).push(() => resolve(cache[key]));
    if (!first) return;  // its script is on its way
    const tag = document.createElement("script");
    tag.src = ctx.base + "c" + pad(k) + ".js";
    tag.onerror = () => { delete waiting[key]; reject(new Error("cannot load " + tag.src)); };
    document.head.appendChild(tag);
  });
  const num = (v) => {
    if (v === null || v === undefined || Number.isNaN(v)) return "–";
    if (!Number.isFinite(v)) return v > 0 ? "∞" : "-∞";
    return String(Number(Number(v).toPrecision(6)));
  };
  const esc = (s) => String(s).replace(/[&<>"]/g, (c) => ({"&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;"}[c]));
  const value = (src, field, row) => {
    const v = src.data[field[1]][row];
    if (field[2]) return v < 0 ? "–" : field[2][v];
    return num(v);
  };
  const folder = () => {
    const path = decodeURIComponent(window.location.pathname);
    return path.substring(0, path.lastIndexOf("/")) || ".";
  };
  const info = (ctx, src, row, vid, entry) => {
    const rows = ctx.fields.map((f) =>
      `<tr><th>${esc(f[0])}</th><td>${esc(value(src, f, row))}</td></tr>`).join("");
    let hist;
    if (entry && entry.history) {
      hist = entry.history_source === "inspect"
        ? "History: re-run of this variant alone (rotor-ensemble inspect)."
        : "History: recorded in the run.";
    } else {
      hist = "This run recorded no history of this variant: the panel shows its Poincare " +
        "samples and table values. For its orbit and waveform, run<br><code>rotor-ensemble " +
        `inspect "${esc(folder())}" --variant ${vid}</code><br>(the variant alone, same ` +
        "bits as in the run) and reload this page.";
    }
    return `<div class="atlas-info"><h3>Variant ${vid}</h3><table>${rows}</table>` +
      `<p>${hist}</p></div>`;
  };
  let ticket = 0;  // the latest click: a slower load of an earlier one is dropped
  const show = (ctx, src, row) => {
    const vid = src.data.variant_id[row];
    if (vid === undefined || vid < 0) return;
    const mine = ++ticket;
    ctx.div.text = info(ctx, src, row, vid, null) + "<p>loading ...</p>";
    load(Math.floor(vid / ctx.chunk), ctx).then((entries) => {
      if (mine !== ticket) return;
      const e = entries[String(vid)];
      if (!e) throw new Error("variant " + vid + " is not in its detail file");
      window.rotorAtlas.current = {variant_id: vid, entry: e};
      ctx.div.text = info(ctx, src, row, vid, e);
      const p = e.poincare;
      const py = decode(p.y, "f4"), pz = decode(p.z, "f4"), pv = decode(p.vy, "f4");
      ctx.points.data = {y: py, z: pz};
      ctx.section.data = {y: py, vy: pv};
      const gap = ctx.gap ? ctx.gap[row] : NaN;
      ctx.stop.location = Number.isFinite(gap) ? ctx.stop_sign * gap : 0;
      ctx.stop.visible = Number.isFinite(gap);
      // the rub node's peaks in the spectrum's band; only the six largest carry their name
      const pk = e.peaks.filter((q) => q[3] === ctx.rub_y && q[0] <= ctx.max_order);
      const named = pk.map((q) => q[1]).sort((a, b) => b - a)[Math.min(5, pk.length - 1)];
      ctx.peaks.data = {order: pk.map((q) => q[0]), amp: pk.map((q) => q[1]),
                        label: pk.map((q) => (q[1] >= named ? q[2] : ""))};
      const h = e.history;
      if (h) {
        const rev = decode(h.rev, "f8");
        ctx.orbit.data = {y: decode(h.y, "f8"), z: decode(h.z, "f8"), t_s: decode(h.t_s, "f8")};
        ctx.wave.data = {rev: rev, y: decode(h.y, "f8")};
        ctx.force.data = {rev: rev, F_N: h.F_N ? decode(h.F_N, "f8") : new Float64Array(rev.length),
                          state: h.state ? decode(h.state, "f8") : new Float64Array(rev.length)};
        ctx.spectrum.data = h.spectrum
          ? {order: decode(h.spectrum.order, "f4"), amp: decode(h.spectrum.amp, "f4")}
          : {order: [], amp: []};
      } else {
        for (const s of [ctx.orbit, ctx.wave]) s.data = {y: [], z: [], rev: [], t_s: []};
        ctx.force.data = {rev: [], F_N: [], state: []};
        ctx.spectrum.data = {order: [], amp: []};
      }
      window.rotorAtlas.shown = (window.rotorAtlas.shown || 0) + 1;
    }).catch((err) => {
      if (mine === ticket) ctx.div.text = info(ctx, src, row, vid, null) + `<p>${esc(err.message)}</p>`;
    });
  };
  window.rotorAtlas = {show: show, num: num, current: null, shown: 0};
}
