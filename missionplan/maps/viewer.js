// The interactive map of uuv-missionplan: draws the scene inlined in #scene-data as SVG.
// No network, no libraries.  Chart coordinates are nautical miles, x east, y north (see
// missionplan/maps/chart.py); the world group maps them to screen pixels, strokes keep
// their pixel width at any zoom (non-scaling-stroke), and everything drawn in pixels
// (graticule, markers, scale bar) is redrawn in the overlay after each pan or zoom.
"use strict";
(function () {
  const S = JSON.parse(document.getElementById("scene-data").textContent);
  const t0 = performance.now();
  const SVGNS = "http://www.w3.org/2000/svg";
  const STEPS_MIN = [0.01, 0.02, 0.05, 0.1, 0.2, 0.25, 0.5, 1, 2, 5, 10, 15, 20, 30, 60, 120, 300, 600, 900,
    1200, 1800, 2700];
  const SCALE_NMI = [0.01, 0.02, 0.05, 0.1, 0.2, 0.25, 0.5, 1, 2, 2.5, 5, 10, 20, 25, 50, 100, 200, 250, 500, 1000];
  const HOVER_PX = 10;

  function svgEl(tag, attrs, parent) {
    const e = document.createElementNS(SVGNS, tag);
    for (const k in attrs) e.setAttribute(k, attrs[k]);
    if (parent) parent.appendChild(e);
    return e;
  }
  function htmlEl(tag, attrs, parent, text) {
    const e = document.createElement(tag);
    for (const k in attrs || {}) e.setAttribute(k, attrs[k]);
    if (text !== undefined) e.textContent = text;
    if (parent) parent.appendChild(e);
    return e;
  }

  // ---- path strings from flat [x0, y0, x1, y1, ...] arrays (chart nmi)
  function ringsD(rings) {
    const parts = [];
    for (const r of rings) {
      const p = ["M", r[0], r[1]];
      for (let i = 2; i < r.length; i += 2) p.push("L", r[i], r[i + 1]);
      p.push("Z");
      parts.push(p.join(" "));
    }
    return parts.join("");
  }
  function lineD(f) {
    if (f.length < 2) return "";
    const p = ["M", f[0], f[1]];
    for (let i = 2; i < f.length; i += 2) p.push("L", f[i], f[i + 1]);
    return p.join(" ");
  }
  function dotsD(f) {  // zero-length subpaths: round caps draw a dot of the stroke's width
    const p = [];
    for (let i = 0; i < f.length; i += 2) p.push("M", f[i], f[i + 1], "h0");
    return p.join(" ");
  }
  function discsD(pts, sel) {  // all discs wound alike: the fill shows their union
    const p = [];
    for (const i of sel) {
      const x = pts.xy[2 * i], y = pts.xy[2 * i + 1], rx = pts.rx[i], ry = pts.ry[i];
      p.push("M", x - rx, y, "A", rx, ry, 0, 1, 0, x + rx, y, "A", rx, ry, 0, 1, 0, x - rx, y, "Z");
    }
    return p.join(" ");
  }

  // ---- degrees and minutes, as in chart.py
  function minuteDecimals(step) {
    for (let d = 0; d < 4; d++) if (Math.abs(step * 10 ** d - Math.round(step * 10 ** d)) < 1e-9) return d;
    return 4;
  }
  function dm(deg, axis, step) {
    let hemi;
    if (axis === "lon") {
      deg = ((deg + 180) % 360 + 360) % 360 - 180;
      if (Math.abs(deg + 180) < 1e-12) deg = 180;
      hemi = deg > 0 ? "E" : deg < 0 ? "W" : "";
      if (Math.abs(deg) === 180) hemi = "";
    } else {
      hemi = deg > 0 ? "N" : deg < 0 ? "S" : "";
    }
    const dec = minuteDecimals(step);
    const total = Number((Math.abs(deg) * 60).toFixed(dec));
    let d = Math.floor(total / 60);
    let m = Number((total - 60 * d).toFixed(dec));
    if (m >= 60) { d += 1; m = 0; }
    if (total === 0) hemi = "";
    if (m === 0 && step >= 60) return d + "°" + hemi;
    const width = 2 + (dec ? dec + 1 : 0);
    return d + "°" + m.toFixed(dec).padStart(width, "0") + "′" + hemi;
  }
  function stepFor(spanDeg, maxLines) {
    for (const s of STEPS_MIN) if (spanDeg * 60 / s <= maxLines) return s;
    return STEPS_MIN[STEPS_MIN.length - 1];
  }
  function niceNmi(maxNmi) {
    let best = SCALE_NMI[0];
    for (const v of SCALE_NMI) if (v <= maxNmi) best = v;
    return best;
  }
  const C = S.chart;
  const lonOf = x => C.lon_c + x / C.kx;
  const latOf = y => C.lat_c + y / C.ky;
  function latlonText(latE7, lonE7) {
    const lat = latE7 / 1e7, lon = lonE7 / 1e7;
    return dm(lat, "lat", 0.0001) + " " + dm(lon, "lon", 0.0001) + " (" + lat.toFixed(7) + ", " + lon.toFixed(7) + ")";
  }

  // ---- the page
  const side = document.getElementById("side");
  const mapBox = document.getElementById("map");
  const svg = svgEl("svg", { id: "chart", "aria-label": S.title }, mapBox);
  const world = svgEl("g", { id: "world" }, svg);
  const overlay = svgEl("g", { id: "overlay" }, svg);
  const tip = htmlEl("div", { id: "tip" }, mapBox);
  const readout = htmlEl("div", { id: "readout" }, mapBox);
  const zoomBox = htmlEl("div", { id: "zoom" }, mapBox);
  const NSS = { "vector-effect": "non-scaling-stroke" };

  const layers = {};
  function layer(name, label, on) {
    const g = svgEl("g", { id: "layer-" + name, "data-layer": name }, world);
    layers[name] = { g, label, on };
    return g;
  }
  const gArea = layer("area", null, true);
  svgEl("path", Object.assign({ d: ringsD(S.area), fill: S.style.sea, stroke: "#202020", "stroke-width": 1.2,
    "fill-rule": "evenodd" }, NSS), gArea);
  const hasRegions = Object.keys(S.regions).length > 0;
  if (hasRegions) {
    const g = layer("regions", "value-class shading", true);
    for (const c of S.classes) {
      if (!S.regions[c.name]) continue;
      svgEl("path", { d: ringsD(S.regions[c.name]), fill: c.fill, "fill-rule": "evenodd", "data-class": c.name }, g);
    }
  }
  const defs = svgEl("defs", {}, svg);
  const clip = svgEl("clipPath", { id: "sea-clip", clipPathUnits: "userSpaceOnUse" }, defs);
  svgEl("path", { d: ringsD(S.area) }, clip);
  const nPoints = S.points.cls.length;
  if (nPoints) {
    const g = layer("discs", "detection discs", true);
    g.setAttribute("clip-path", "url(#sea-clip)");  // what lies beyond the sea area says nothing
    S.classes.forEach((c, k) => {
      const sel = [];
      for (let i = 0; i < nPoints; i++) if (S.points.cls[i] === k) sel.push(i);
      svgEl("path", Object.assign({ d: discsD(S.points, sel), fill: c.colour, "fill-opacity": 0.05,
        stroke: c.colour, "stroke-opacity": nPoints > 400 ? 0.35 : 0.5, "stroke-width": 0.7, "data-class": c.name },
      NSS), g);
    });
  }
  const nObstacles = S.obstacles.rings.length;
  if (nObstacles) {
    const g = layer("land", "islands / obstacles (" + nObstacles + ")", true);
    svgEl("path", Object.assign({ d: S.obstacles.rings.map(ringsD).join(""), fill: S.style.land,
      stroke: S.style.land_edge, "stroke-width": 0.8, "fill-rule": "evenodd" }, NSS), g);
  }
  (S.zones || []).forEach((z, k) => {  // too shallow for a class; water no vehicle can search
    const g = layer("zone" + k, z.label, true);
    svgEl("path", Object.assign({ d: ringsD(z.rings), fill: z.fill, "fill-opacity": 0.3, stroke: z.stroke,
      "stroke-width": 0.9, "stroke-dasharray": "2 2", "fill-rule": "evenodd", "data-zone": z.kind }, NSS), g);
  });
  if (S.fences.length) {
    const g = layer("fences", "fences (as in the .plan files)", true);
    const inc = S.fences.filter(f => f.inclusion).map(f => f.ring);
    const exc = S.fences.filter(f => !f.inclusion).map(f => f.ring);
    if (inc.length) svgEl("path", Object.assign({ d: ringsD(inc), fill: "none", stroke: S.style.fence_in,
      "stroke-width": 1.6, "stroke-dasharray": "7 4", "data-fence": "inclusion" }, NSS), g);
    if (exc.length) svgEl("path", Object.assign({ d: ringsD(exc), fill: "none", stroke: S.style.fence_out,
      "stroke-width": 1.3, "stroke-dasharray": "5 3", "data-fence": "exclusion" }, NSS), g);
  }
  if (nPoints && !S.vehicles.length) {  // a layout: the points in their class's colour
    const g = layer("points", "detection points (" + nPoints + ")", true);
    S.classes.forEach((c, k) => {
      const f = [];
      for (let i = 0; i < nPoints; i++) if (S.points.cls[i] === k) f.push(S.points.xy[2 * i], S.points.xy[2 * i + 1]);
      svgEl("path", Object.assign({ d: dotsD(f), stroke: c.colour, "stroke-width": nPoints > 800 ? 3.5 : 5,
        "stroke-linecap": "round", fill: "none", "data-class": c.name }, NSS), g);
    });
  }
  const gRoutes = layer("routes", null, true);
  const vehicleGroups = S.vehicles.map((v, k) => {
    const g = svgEl("g", { "data-vehicle": v.name, class: "vehicle" }, gRoutes);
    const width = nPoints > 600 ? 1.3 : 1.8;
    const route = svgEl("path", Object.assign({ d: lineD(v.path), fill: "none", stroke: v.colour,
      "stroke-width": width, "stroke-linejoin": "round", class: "route" }, NSS), g);
    if (v.dash) route.setAttribute("stroke-dasharray", "6 3");
    svgEl("path", Object.assign({ d: dotsD(v.wp.xy), fill: "none", stroke: v.colour,
      "stroke-width": nPoints > 800 ? 3.5 : 5, "stroke-linecap": "round", class: "waypoints" }, NSS), g);
    v.on = true;
    v.index = k;
    return g;
  });
  const gGrid = svgEl("g", { id: "graticule" }, overlay);
  const gMarks = svgEl("g", { id: "markers" }, overlay);
  const gScale = svgEl("g", { id: "scalebar" }, overlay);
  const gNorth = svgEl("g", { id: "north" }, overlay);
  const hoverRing = svgEl("circle", { r: 7, fill: "none", stroke: "#000", "stroke-width": 2, display: "none" },
    overlay);
  layers.graticule = { g: gGrid, label: "graticule", on: true };

  // ---- the view: screen = (x * s + tx, -y * s + ty)
  const view = { s: 1, tx: 0, ty: 0, w: 1, h: 1, fit: 1 };
  const B = S.bounds;
  function fit() {
    const r = mapBox.getBoundingClientRect();
    view.w = Math.max(1, r.width); view.h = Math.max(1, r.height);
    const s = Math.min(view.w / (B[2] - B[0]), view.h / (B[3] - B[1]));
    view.s = view.fit = s;
    view.tx = view.w / 2 - s * (B[0] + B[2]) / 2;
    view.ty = view.h / 2 + s * (B[1] + B[3]) / 2;
    draw();
  }
  const toScreen = (x, y) => [x * view.s + view.tx, -y * view.s + view.ty];
  const toChart = (px, py) => [(px - view.tx) / view.s, (view.ty - py) / view.s];
  function zoomAt(px, py, factor) {
    const s = Math.min(view.fit * 5000, Math.max(view.fit / 4, view.s * factor));
    const [x, y] = toChart(px, py);
    view.s = s;
    view.tx = px - x * s;
    view.ty = py + y * s;
    schedule();
  }
  let pending = false;
  function schedule() {
    if (!pending) { pending = true; requestAnimationFrame(() => { pending = false; draw(); }); }
  }

  function draw() {
    world.setAttribute("transform", "matrix(" + view.s + " 0 0 " + (-view.s) + " " + view.tx + " " + view.ty + ")");
    drawGrid();
    drawMarkers();
    drawScale();
    hoverRing.setAttribute("display", "none");
    tip.style.display = "none";
  }

  function drawGrid() {
    gGrid.replaceChildren();
    if (!layers.graticule.on) return;
    const [x0, y1] = toChart(0, 0), [x1, y0] = toChart(view.w, view.h);
    const lines = [], labels = [];
    if (C.geographic) {
      const lo0 = lonOf(x0), lo1 = lonOf(x1), la0 = latOf(y0), la1 = latOf(y1);
      const ls = stepFor(lo1 - lo0, Math.max(2, Math.floor(view.w / 120)));
      const as = stepFor(la1 - la0, Math.max(2, Math.floor(view.h / 70)));
      for (let k = Math.ceil(lo0 * 60 / ls - 1e-9); k <= Math.floor(lo1 * 60 / ls + 1e-9); k++) {
        const lon = k * ls / 60, px = toScreen((lon - C.lon_c) * C.kx, 0)[0];
        lines.push("M", px, 0, "V", view.h);
        labels.push([px, view.h - 6, dm(lon, "lon", ls), "middle", "lon", lon]);
      }
      for (let k = Math.ceil(la0 * 60 / as - 1e-9); k <= Math.floor(la1 * 60 / as + 1e-9); k++) {
        const lat = k * as / 60, py = toScreen(0, (lat - C.lat_c) * C.ky)[1];
        lines.push("M", 0, py, "H", view.w);
        labels.push([6, py - 3, dm(lat, "lat", as), "start", "lat", lat]);
      }
    } else {  // the local frame near a pole: a grid in nmi
      const step = niceNmi((x1 - x0) / 5);
      for (let k = Math.ceil(x0 / step); k <= Math.floor(x1 / step); k++) {
        const px = toScreen(k * step, 0)[0];
        lines.push("M", px, 0, "V", view.h);
        labels.push([px, view.h - 6, (k * step) + " nmi E", "middle", "x", k * step]);
      }
      for (let k = Math.ceil(y0 / step); k <= Math.floor(y1 / step); k++) {
        const py = toScreen(0, k * step)[1];
        lines.push("M", 0, py, "H", view.w);
        labels.push([6, py - 3, (k * step) + " nmi N", "start", "y", k * step]);
      }
    }
    svgEl("path", { d: lines.join(" "), stroke: "#5f6b77", "stroke-opacity": 0.45, "stroke-width": 0.8, fill: "none" },
      gGrid);
    for (const [x, y, text, anchor, axis, value] of labels) {
      const t = svgEl("text", { x, y, "text-anchor": anchor, "data-axis": axis, "data-value": value }, gGrid);
      t.textContent = text;
    }
  }

  function marker(kind, px, py, colour, name) {
    const a = { fill: colour, stroke: "#000", "stroke-width": 1.2, "data-kind": kind, "data-vehicle": name,
      "data-x": px.toFixed(2), "data-y": py.toFixed(2) };
    if (kind === "start") {
      a.d = "M" + px + " " + (py - 8) + "L" + (px + 7) + " " + (py + 5) + "L" + (px - 7) + " " + (py + 5) + "Z";
    } else {
      a.d = "M" + (px - 5) + " " + (py - 5) + "h10v10h-10Z";
    }
    return svgEl("path", a, gMarks);
  }
  function drawMarkers() {
    gMarks.replaceChildren();
    for (const v of S.vehicles) {
      if (!v.on || v.path.length < 2) continue;
      const n = v.path.length;
      const [px, py] = toScreen(v.path[n - 2], v.path[n - 1]);
      marker("end", px, py, v.colour, v.name);
    }
    const byName = {};
    for (const v of S.vehicles) byName[v.name] = v;
    for (const st of S.starts) {
      const on = st.vehicles.filter(n => !byName[n] || byName[n].on);
      if (!on.length) continue;
      const [px, py] = toScreen(st.xy[0], st.xy[1]);
      const colour = st.vehicles.length === 1 && byName[st.vehicles[0]] ? byName[st.vehicles[0]].colour
        : (S.vehicles.length ? "#ffffff" : "gold");
      marker("start", px, py, colour, st.vehicles.join(" "));
    }
  }

  function drawScale() {
    gScale.replaceChildren();
    gNorth.replaceChildren();
    const widthNmi = view.w / view.s;
    const len = niceNmi(widthNmi * 0.2);
    const px = len * view.s;
    const x = view.w - px - 24, y = view.h - 44;
    svgEl("rect", { x, y, width: px / 2, height: 6, fill: "#000", stroke: "#000" }, gScale);
    svgEl("rect", { x: x + px / 2, y, width: px / 2, height: 6, fill: "#fff", stroke: "#000" }, gScale);
    const t0 = svgEl("text", { x, y: y - 4, "text-anchor": "middle" }, gScale); t0.textContent = "0";
    const t1 = svgEl("text", { x: x + px, y: y - 4, "text-anchor": "middle", id: "scale-label",
      "data-nmi": len, "data-px": px.toFixed(3) }, gScale);
    t1.textContent = len + " nmi";
    if (C.geographic) {
      const t2 = svgEl("text", { x: x + px, y: y + 18, "text-anchor": "end" }, gScale);
      t2.textContent = "true at " + dm(C.lat_c, "lat", 0.1);
    }
    const nx = view.w - 26, ny = 16;
    svgEl("path", { d: "M" + nx + " " + ny + "l8 22l-8 -6l-8 6Z", fill: "#000" }, gNorth);
    const tn = svgEl("text", { x: nx, y: ny + 36, "text-anchor": "middle", "font-weight": "bold" }, gNorth);
    tn.textContent = "N";
  }

  // ---- hover: the nearest waypoint of a visible vehicle within HOVER_PX, and any others on the same spot
  function nearest(px, py) {
    const [cx, cy] = toChart(px, py);
    const lim = HOVER_PX / view.s;
    let bestD = lim * lim;
    const near = [];
    for (const v of S.vehicles) {
      if (!v.on) continue;
      const f = v.wp.xy;
      for (let i = 0; i < f.length; i += 2) {
        const dx = f[i] - cx, dy = f[i + 1] - cy, d = dx * dx + dy * dy;
        if (d <= lim * lim) near.push([d, v, i / 2]);
        if (d < bestD) bestD = d;
      }
    }
    if (!near.length) return [];
    const same = (Math.sqrt(bestD) + 1 / view.s) ** 2;  // within a pixel of the nearest
    return near.filter(h => h[0] <= same).sort((a, b) => a[1].index - b[1].index || a[2] - b[2])
      .map(h => [h[1], h[2]]);
  }
  const KIND = { start: "start", detection: "detection point", detour: "detour around an obstacle",
    return: "on the way back", end: "end of mission" };
  const MAX_ALSO = 6;
  function showTip(px, py) {
    const hits = nearest(px, py);
    if (!hits.length) { tip.style.display = "none"; hoverRing.setAttribute("display", "none"); return; }
    const [v, i] = hits[0];
    const w = v.wp;
    const hold = w.hold[i];
    const holdText = hold === null ? "" : hold === "inf" ? "holds until told otherwise" : "hold " + hold + " s";
    const z = w.z[i];
    const zText = z < 0 ? "depth " + (-z) + " m" : "altitude " + z + " m";
    const what = (u, k) => "seq " + u.wp.seq[k] + " · " + u.wp.cmd[k] +
      (u.wp.kind[k] ? " · " + (KIND[u.wp.kind[k]] || u.wp.kind[k]) : "");
    tip.replaceChildren();
    const line = (text, bold) => {
      const d = htmlEl("div", {}, tip);
      if (bold) htmlEl("b", {}, d, text); else d.textContent = text;
      return d;
    };
    line(v.name + " (" + v.class + ", " + v.firmware + ")", true);
    line(what(v, i));
    line(latlonText(w.latlon[2 * i], w.latlon[2 * i + 1]));
    line([holdText, zText].filter(Boolean).join(" · "));
    for (const [u, k] of hits.slice(1, 1 + MAX_ALSO)) line("also " + u.name + ": " + what(u, k)).className = "also";
    if (hits.length > 1 + MAX_ALSO) line("and " + (hits.length - 1 - MAX_ALSO) + " more here").className = "also";
    tip.dataset.vehicle = v.name;
    tip.dataset.seq = w.seq[i];
    tip.dataset.lat = w.latlon[2 * i];
    tip.dataset.lon = w.latlon[2 * i + 1];
    tip.dataset.hits = hits.length;
    const [sx, sy] = toScreen(w.xy[2 * i], w.xy[2 * i + 1]);
    hoverRing.setAttribute("cx", sx); hoverRing.setAttribute("cy", sy);
    hoverRing.setAttribute("stroke", v.colour); hoverRing.setAttribute("display", "inline");
    tip.style.display = "block";
    const r = tip.getBoundingClientRect();
    tip.style.left = Math.max(4, Math.min(view.w - r.width - 4, sx + 14)) + "px";
    tip.style.top = Math.max(4, Math.min(view.h - r.height - 4, sy + 14)) + "px";
  }
  function showReadout(px, py) {
    const [x, y] = toChart(px, py);
    readout.textContent = C.geographic ? dm(latOf(y), "lat", 0.001) + "  " + dm(lonOf(x), "lon", 0.001)
      : x.toFixed(3) + " nmi E, " + y.toFixed(3) + " nmi N";
  }

  // ---- input
  let drag = null;
  svg.addEventListener("pointerdown", e => {
    drag = { x: e.clientX, y: e.clientY, tx: view.tx, ty: view.ty, moved: false };
    svg.setPointerCapture(e.pointerId);
    svg.classList.add("dragging");
  });
  svg.addEventListener("pointermove", e => {
    const r = svg.getBoundingClientRect();
    const px = e.clientX - r.left, py = e.clientY - r.top;
    if (drag) {
      const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
      if (Math.abs(dx) + Math.abs(dy) > 2) drag.moved = true;
      view.tx = drag.tx + dx; view.ty = drag.ty + dy;
      schedule();
      return;
    }
    showReadout(px, py);
    showTip(px, py);
  });
  const endDrag = () => { drag = null; svg.classList.remove("dragging"); };
  svg.addEventListener("pointerup", endDrag);
  svg.addEventListener("pointercancel", endDrag);
  svg.addEventListener("pointerleave", () => { tip.style.display = "none"; hoverRing.setAttribute("display", "none"); });
  svg.addEventListener("wheel", e => {
    e.preventDefault();
    const r = svg.getBoundingClientRect();
    zoomAt(e.clientX - r.left, e.clientY - r.top, Math.exp(-e.deltaY * 0.0015));
  }, { passive: false });
  svg.addEventListener("dblclick", e => {
    const r = svg.getBoundingClientRect();
    zoomAt(e.clientX - r.left, e.clientY - r.top, e.shiftKey ? 0.5 : 2);
  });
  for (const [text, title, act] of [["+", "zoom in", () => zoomAt(view.w / 2, view.h / 2, 1.6)],
    ["−", "zoom out", () => zoomAt(view.w / 2, view.h / 2, 1 / 1.6)], ["⤢", "fit the area", fit]]) {
    const b = htmlEl("button", { title, type: "button" }, zoomBox, text);
    b.addEventListener("click", act);
  }
  window.addEventListener("keydown", e => {
    if (e.target.tagName === "INPUT") return;
    if (e.key === "+" || e.key === "=") zoomAt(view.w / 2, view.h / 2, 1.6);
    else if (e.key === "-") zoomAt(view.w / 2, view.h / 2, 1 / 1.6);
    else if (e.key === "0") fit();
  });
  window.addEventListener("resize", fit);

  // ---- the side panel
  htmlEl("h1", {}, side, S.title);
  htmlEl("p", { class: "sub" }, side, S.subtitle);
  htmlEl("h2", {}, side, "Layers");
  for (const name of Object.keys(layers)) {
    const L = layers[name];
    if (!L.label) continue;
    const lab = htmlEl("label", {}, side);
    const box = htmlEl("input", { type: "checkbox", "data-layer": name }, lab);
    box.checked = L.on;
    htmlEl("span", {}, lab, L.label);
    box.addEventListener("change", () => {
      L.on = box.checked;
      L.g.style.display = L.on ? "" : "none";
      if (name === "graticule") drawGrid();
    });
  }
  const key = htmlEl("div", { class: "help" }, side);
  for (const c of S.classes) {
    if (!c.fill) continue;
    const d = htmlEl("div", {}, key);
    htmlEl("span", { class: "key", style: "background:" + c.fill }, d);
    d.append(c.label);
  }
  if (nObstacles) {
    const d = htmlEl("div", {}, key);
    htmlEl("span", { class: "key", style: "background:" + S.style.land + ";border-color:" + S.style.land_edge }, d);
    d.append("land / obstacle");
  }
  if (S.fences.length) {
    htmlEl("div", { style: "color:" + S.style.fence_in }, key, "- - - inclusion fence");
    htmlEl("div", { style: "color:" + S.style.fence_out }, key, "- - - exclusion fence");
  }
  htmlEl("div", {}, key, S.vehicles.length ? "▲ route start (white: shared by several)  ■ route end"
    : "▲ vehicle start");
  if (S.vehicles.length) {
    const h2 = htmlEl("h2", {}, side, "Vehicles (" + S.vehicles.length + ")");
    const all = htmlEl("button", { type: "button", id: "all-on" }, h2, "all");
    const none = htmlEl("button", { type: "button", id: "all-off" }, h2, "none");
    const table = htmlEl("table", { class: "vehicles" }, side);
    const head = htmlEl("tr", {}, table);
    for (const t of ["", "", "vehicle", "class", "pts", "nmi", "h"]) htmlEl("td", {}, head, t);
    const boxes = [];
    S.vehicles.forEach((v, k) => {
      const tr = htmlEl("tr", { "data-vehicle": v.name }, table);
      if (!v.feasible) tr.classList.add("bad");
      const cb = htmlEl("input", { type: "checkbox", "data-vehicle": v.name, id: "veh-" + k }, htmlEl("td", {}, tr));
      cb.checked = true;
      htmlEl("span", { class: "swatch" + (v.dash ? " dashed" : ""), style: "border-color:" + v.colour },
        htmlEl("td", {}, tr));
      htmlEl("label", { for: "veh-" + k }, htmlEl("td", { class: "name" }, tr), v.name);
      htmlEl("td", {}, tr, v.class);
      htmlEl("td", { class: "num" }, tr, String(v.points));
      htmlEl("td", { class: "num" }, tr, v.path_nmi.toFixed(1));
      htmlEl("td", { class: "num" }, tr, v.time_h.toFixed(1));
      const set = on => {
        v.on = on; cb.checked = on;
        vehicleGroups[k].style.display = on ? "" : "none";
        tr.classList.toggle("off", !on);
      };
      cb.addEventListener("change", () => { set(cb.checked); drawMarkers(); });
      boxes.push(set);
    });
    all.addEventListener("click", () => { boxes.forEach(f => f(true)); drawMarkers(); });
    none.addEventListener("click", () => { boxes.forEach(f => f(false)); drawMarkers(); });
  }
  htmlEl("p", { class: "help" }, side,
    "Drag to pan; wheel, double-click or + − to zoom; 0 or ⤢ to fit. Hover a waypoint for its vehicle, seq, " +
    "position and hold. Seq is the MAVLink mission seq as uploaded (ArduPilot keeps home at seq 0).");

  fit();

  // ---- what was drawn, for tests and curious users
  const report = { vehicles: {}, discs: 0, obstacles: nObstacles, fences: S.fences.length, points: nPoints,
    zones: (S.zones || []).map(z => z.kind),
    graticule_labels: gGrid.querySelectorAll("text").length };
  S.vehicles.forEach((v, k) => {
    const route = vehicleGroups[k].querySelector("path.route");
    const b = route.getBBox();
    report.vehicles[v.name] = { route_vertices: v.path.length / 2, waypoints: v.wp.seq.length,
      bbox: [b.x, b.y, b.width, b.height], length_px: route.getTotalLength() };
  });
  report.discs = layers.discs ? nPoints : 0;
  report.render_ms = performance.now() - t0;
  document.getElementById("render-report").textContent = JSON.stringify(report);
  document.documentElement.setAttribute("data-ready", "1");
})();
