// ibtree viewer: every optimal tree of a map, drawn from the exact beta-path.
//
// Data (see ibtree/viewer.py): for each algorithm, the rank of every interior-level node's
// critical beta among the breakpoints; the tree at slider position p (0 = root, m = beta inf)
// has as interior nodes exactly the nodes of rank < p whose parent is interior. Its leaves are
// the non-interior nodes whose parent is interior (the root if the root is not interior).
// Every level holds only the nodes that meet the grid, in C order.
(function () {
  "use strict";

  const TYPES = {
    uint8: Uint8Array, uint16: Uint16Array, uint32: Uint32Array, int32: Int32Array,
    float32: Float32Array, float64: Float64Array,
  };
  const COLOURS = { qtree: "#1f77b4", greedy: "#ff7f0e" };
  const LABELS = { qtree: "Q-tree search", greedy: "Greedy" };
  const MIN_BORDER_PX = 6; // leaves at least this many screen pixels wide get a border

  const meta = JSON.parse(document.getElementById("ibtree-meta").textContent);
  const [H, W] = meta.shape;
  const D = meta.depth;
  const shapes = meta.level_shapes;
  const status = document.getElementById("status");

  // Offsets of each level in the concatenated per-level arrays.
  const nodeOffset = [0];
  for (let k = 0; k < shapes.length; k++) nodeOffset.push(nodeOffset[k] + shapes[k][0] * shapes[k][1]);

  async function decodeArray(spec) {
    const element = document.getElementById("ibtree-array-" + spec.name);
    const binary = atob(element.textContent);
    const bytes = new Uint8Array(binary.length);
    for (let i = 0; i < binary.length; i++) bytes[i] = binary.charCodeAt(i);
    // zlib (deflate) data, inflated by the browser itself: no request is made.
    const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("deflate"));
    const buffer = await new Response(stream).arrayBuffer();
    const Type = TYPES[spec.dtype];
    if (!Type || buffer.byteLength !== spec.length * Type.BYTES_PER_ELEMENT) {
      throw new Error("ibtree viewer: array " + spec.name + " is damaged");
    }
    element.textContent = ""; // free the base64 text
    // Undo the byte shuffle: byte b of element i was stored at b * length + i.
    const size = Type.BYTES_PER_ELEMENT, length = spec.length;
    if (!spec.shuffled) return new Type(buffer);
    const shuffled = new Uint8Array(buffer), plain = new Uint8Array(buffer.byteLength);
    for (let b = 0; b < size; b++) {
      const base = b * length;
      for (let i = 0; i < length; i++) plain[i * size + b] = shuffled[base + i];
    }
    return new Type(plain.buffer);
  }

  function bisectLeft(sorted, value) {
    // Number of entries < value (value may be Infinity).
    let lo = 0, hi = sorted.length;
    while (lo < hi) {
      const mid = (lo + hi) >>> 1;
      if (sorted[mid] < value) lo = mid + 1; else hi = mid;
    }
    return lo;
  }

  function formatNumber(value, digits) {
    if (value === Infinity) return "inf";
    if (value === 0) return "0";
    const magnitude = Math.abs(value);
    if (magnitude >= 1e6 || magnitude < 1e-4) return value.toExponential(digits - 1);
    return value.toPrecision(digits);
  }

  // -- state -------------------------------------------------------------------------------
  const data = {};
  const algorithms = Object.keys(meta.algorithms);
  const view = { scale: 1, x: 0, y: 0 };
  const state = { algorithm: algorithms[0], position: 0, beta: Infinity, nLeaves: 1, drawn: null, layer: 0 };
  let interior = [];
  let cellImage, cellPixels, cellCanvas, palette32;
  const timings = {};

  function table() { return data.algorithms[state.algorithm]; }
  function minPosition(t) { return t.m > 0 && t.beta[0] === 0 ? 1 : 0; }
  function positionBeta(t, p) { return p < t.m ? t.beta[p] : Infinity; }
  function measures(t, p) {
    // Several variables: each one's I(T;V) too, by name (bits).
    const information = {};
    (meta.variables || []).forEach((v, n) => { information[v.name] = p === 0 ? 0 : t.I_TV[n][p - 1]; });
    if (p === 0) return { nLeaves: 1, I_TX: 0, I_TY: 0, information: information };
    return { nLeaves: t.nLeaves[p - 1], I_TX: t.I_TX[p - 1], I_TY: t.I_TY[p - 1], information: information };
  }

  // -- drawing the tree at cell resolution --------------------------------------------------
  // Top-down over the tree itself: level k visits only the children of level k-1's interior
  // nodes, so the work is proportional to the tree drawn (plus the pixels filled).
  let interiorList = [], interiorCount = [], unknownCells = null;

  function drawTree() {
    const t = table();
    const p = state.position;
    const rank = t.rank, step = data.step;
    for (let k = 0; k < D; k++) {  // forget the previous tree's interior nodes
      const mask = interior[k], list = interiorList[k];
      for (let n = 0; n < interiorCount[k]; n++) mask[list[n]] = 0;
      interiorCount[k] = 0;
    }
    let leaves = 0;
    for (let k = 0; k <= D; k++) {
      const h = shapes[k][0], w = shapes[k][1];
      const size = 1 << (D - k);
      const base = nodeOffset[k];
      const mask = k < D ? interior[k] : null, list = k < D ? interiorList[k] : null;
      let count = 0;
      const parents = k > 0 ? interiorCount[k - 1] : 1;
      const parentList = k > 0 ? interiorList[k - 1] : null;
      const parentWidth = k > 0 ? shapes[k - 1][1] : 1;
      for (let n = 0; n < parents; n++) {
        const q = k > 0 ? parentList[n] : 0;
        const pi = (q / parentWidth) | 0, pj = q - pi * parentWidth;
        const iEnd = k > 0 ? Math.min(2 * pi + 2, h) : 1, jEnd = k > 0 ? Math.min(2 * pj + 2, w) : 1;
        for (let i = k > 0 ? 2 * pi : 0; i < iEnd; i++) {
          for (let j = k > 0 ? 2 * pj : 0; j < jEnd; j++) {
            const index = i * w + j;
            if (mask !== null && rank[base + index] < p) {
              mask[index] = 1;
              list[count++] = index;
              continue;
            }
            leaves++;
            const colour = palette32[step[base + index]];
            if (size === 1) {
              cellPixels[i * W + j] = colour;
            } else {
              const row0 = i * size, row1 = Math.min(row0 + size, H);
              const col0 = j * size, col1 = Math.min(col0 + size, W);
              if (col1 - col0 > 64) {
                for (let r = row0; r < row1; r++) cellPixels.fill(colour, r * W + col0, r * W + col1);
              } else {  // a plain loop beats fill()'s call overhead on short rows
                for (let r = row0; r < row1; r++) {
                  const end = r * W + col1;
                  for (let c = r * W + col0; c < end; c++) cellPixels[c] = colour;
                }
              }
            }
          }
        }
      }
      if (k < D) interiorCount[k] = count;
    }
    if (unknownCells) {
      const unknown = palette32[meta.colour_slots.unknown];
      for (let n = 0; n < unknownCells.length; n++) cellPixels[unknownCells[n]] = unknown;
    }
    cellCanvas.getContext("2d").putImageData(cellImage, 0, 0);
    state.nLeaves = leaves;
    state.drawn = state.algorithm + ":" + p;
  }

  // -- the map canvas: zoom, pan, borders ---------------------------------------------------
  const mapCanvas = document.getElementById("map");
  const tooltip = document.getElementById("tooltip");

  function resizeMap() {
    const ratio = window.devicePixelRatio || 1;
    const width = Math.max(1, Math.round(mapCanvas.clientWidth * ratio));
    const height = Math.max(1, Math.round(mapCanvas.clientHeight * ratio));
    if (mapCanvas.width !== width || mapCanvas.height !== height) {
      mapCanvas.width = width;
      mapCanvas.height = height;
      return true;
    }
    return false;
  }

  function fitView() {
    resizeMap();
    view.scale = Math.min(mapCanvas.width / W, mapCanvas.height / H);
    view.x = (mapCanvas.width - W * view.scale) / 2;
    view.y = (mapCanvas.height - H * view.scale) / 2;
  }

  function renderMap() {
    const context = mapCanvas.getContext("2d");
    context.setTransform(1, 0, 0, 1, 0, 0);
    context.fillStyle = "#f6f6f6";
    context.fillRect(0, 0, mapCanvas.width, mapCanvas.height);
    // Below one pixel per cell let the browser filter (thin walls survive); above, crisp cells.
    context.imageSmoothingEnabled = view.scale < 1;
    context.imageSmoothingQuality = "high";
    context.drawImage(cellCanvas, view.x, view.y, W * view.scale, H * view.scale);
    drawBorders(context);
  }

  function drawBorders(context) {
    // Borders of the leaves that are large on screen, visible part only: cheap at any zoom.
    context.strokeStyle = "rgba(64, 64, 64, 0.75)";
    context.lineWidth = 1;
    context.beginPath();
    const r0 = Math.max(0, Math.floor(-view.y / view.scale));
    const c0 = Math.max(0, Math.floor(-view.x / view.scale));
    const r1 = Math.min(H, Math.ceil((mapCanvas.height - view.y) / view.scale));
    const c1 = Math.min(W, Math.ceil((mapCanvas.width - view.x) / view.scale));
    for (let k = 0; k <= D; k++) {
      const size = 1 << (D - k);
      if (size * view.scale < MIN_BORDER_PX) break;
      const w = shapes[k][1];
      const parent = k > 0 ? interior[k - 1] : null;
      const parentWidth = k > 0 ? shapes[k - 1][1] : 0;
      const mine = k < D ? interior[k] : null;
      for (let i = Math.floor(r0 / size); i * size < r1; i++) {
        for (let j = Math.floor(c0 / size); j * size < c1; j++) {
          const index = i * w + j;
          if (k > 0 && parent[(i >> 1) * parentWidth + (j >> 1)] === 0) continue;
          if (mine && mine[index] === 1) continue;
          const x = view.x + j * size * view.scale, y = view.y + i * size * view.scale;
          const width = (Math.min((j + 1) * size, W) - j * size) * view.scale;
          const height = (Math.min((i + 1) * size, H) - i * size) * view.scale;
          context.rect(Math.round(x) + 0.5, Math.round(y) + 0.5, Math.round(width), Math.round(height));
        }
      }
    }
    context.stroke();
  }

  function leafAt(row, col) {
    if (!(row >= 0 && row < H && col >= 0 && col < W)) return null;
    row = Math.floor(row); col = Math.floor(col);
    let k = 0;
    for (; k < D; k++) {
      const index = (row >> (D - k)) * shapes[k][1] + (col >> (D - k));
      if (interior[k][index] === 0) break;
    }
    const size = 1 << (D - k);
    const i = row >> (D - k), j = col >> (D - k);
    const node = nodeOffset[k] + i * shapes[k][1] + j;
    const rows = [i * size, Math.min((i + 1) * size, H)];
    const cols = [j * size, Math.min((j + 1) * size, W)];
    let box = null;
    if (meta.frame) {
      const v = [rows[0], cols[0], rows[1], cols[1]];
      const m = meta.frame.matrix, o = meta.frame.offset;
      box = o.map((offset, a) => offset + m[a][0] * v[0] + m[a][1] * v[1] + m[a][2] * v[2] + m[a][3] * v[3]);
    }
    const pOccupied = data.p_occupied[node];
    // Several variables: every layer's p(v | t) of the leaf, by label (null where p(t) = 0).
    const layers = {};
    for (const [n, layer] of meta.layers.entries()) {
      const value = data.layers[n].p[node];
      layers[layer.label] = Number.isNaN(value) ? null : value;
    }
    return {
      level: k, index: [i, j], rows: rows, cols: cols, box_m: box,
      p_occupied: Number.isNaN(pOccupied) ? null : pOccupied, layers: layers,
      p_t: Math.pow(2, data.log2_p_t[node]),
      known: data.known ? data.known[row * W + col] === 1 : true,
      cell: [row, col],
    };
  }

  function showTooltip(event) {
    const rect = mapCanvas.getBoundingClientRect();
    const ratio = mapCanvas.width / rect.width;
    const x = (event.clientX - rect.left) * ratio, y = (event.clientY - rect.top) * ratio;
    const leaf = leafAt((y - view.y) / view.scale, (x - view.x) / view.scale);
    if (!leaf) { tooltip.hidden = true; return; }
    const lines = [
      "leaf level " + leaf.level + ", index (" + leaf.index.join(", ") + ")",
      "cells rows [" + leaf.rows.join(", ") + "), columns [" + leaf.cols.join(", ") + ")",
    ];
    if (leaf.box_m) {
      const b = leaf.box_m.map((v) => v.toFixed(3));
      lines.push("x [" + b[0] + ", " + b[2] + "] m, y [" + b[1] + ", " + b[3] + "] m");
    }
    if (meta.variables) {
      for (const [label, value] of Object.entries(leaf.layers)) {
        lines.push(label + " " + (value === null ? "undefined (p(t) = 0)" : value.toFixed(4)));
      }
    } else {
      lines.push("p(occupied | t) " + (leaf.p_occupied === null ? "undefined (p(t) = 0)" : leaf.p_occupied.toFixed(4)));
    }
    lines.push("p(t) " + formatNumber(leaf.p_t, 4));
    lines.push("cell (" + leaf.cell.join(", ") + ")" + (leaf.known ? "" : ": unknown"));
    tooltip.textContent = lines.join("\n");
    tooltip.hidden = false;
    const panel = mapCanvas.parentElement.getBoundingClientRect();
    let left = event.clientX - panel.left + 14, top = event.clientY - panel.top + 14;
    if (left + tooltip.offsetWidth > panel.width) left -= tooltip.offsetWidth + 28;
    tooltip.style.left = left + "px";
    tooltip.style.top = top + "px";
  }

  function installMapEvents() {
    let drag = null;
    mapCanvas.addEventListener("wheel", (event) => {
      event.preventDefault();
      const rect = mapCanvas.getBoundingClientRect();
      const ratio = mapCanvas.width / rect.width;
      const x = (event.clientX - rect.left) * ratio, y = (event.clientY - rect.top) * ratio;
      const factor = Math.exp(-event.deltaY * 0.0015);
      const scale = Math.min(64, Math.max(0.05, view.scale * factor));
      view.x = x - (x - view.x) * (scale / view.scale);
      view.y = y - (y - view.y) * (scale / view.scale);
      view.scale = scale;
      renderMap();
    }, { passive: false });
    mapCanvas.addEventListener("mousedown", (event) => { drag = { x: event.clientX, y: event.clientY }; });
    window.addEventListener("mouseup", () => { drag = null; });
    mapCanvas.addEventListener("mousemove", (event) => {
      if (drag) {
        const ratio = mapCanvas.width / mapCanvas.getBoundingClientRect().width;
        view.x += (event.clientX - drag.x) * ratio;
        view.y += (event.clientY - drag.y) * ratio;
        drag = { x: event.clientX, y: event.clientY };
        renderMap();
      }
      showTooltip(event);
    });
    mapCanvas.addEventListener("mouseleave", () => { tooltip.hidden = true; });
    mapCanvas.addEventListener("dblclick", () => { fitView(); renderMap(); });
    window.addEventListener("resize", () => { if (resizeMap()) { fitView(); renderMap(); } drawPlots(true); });
  }

  // -- the slider: log beta, snapped to the breakpoints --------------------------------------
  const slider = document.getElementById("beta-slider");
  const field = document.getElementById("beta-field");
  const fieldError = document.getElementById("field-error");
  let logRange = [0, 1];

  function computeLogRange() {
    let lo = Infinity, hi = -Infinity;
    for (const name of algorithms) {
      const t = data.algorithms[name];
      for (let p = minPosition(t); p < t.m; p++) {
        if (t.beta[p] > 0) { lo = Math.min(lo, Math.log10(t.beta[p])); break; }
      }
      if (t.m > 0 && t.beta[t.m - 1] > 0) hi = Math.max(hi, Math.log10(t.beta[t.m - 1]));
    }
    if (!(lo <= hi)) { lo = 0; hi = 1; }
    const pad = Math.max(0.15, 0.04 * (hi - lo));
    logRange = [lo - pad, hi + pad];
  }

  function sliderValue(t, p) {
    if (p >= t.m) return 1;
    const beta = t.beta[p];
    if (!(beta > 0)) return 0;
    const u = (Math.log10(beta) - logRange[0]) / (logRange[1] - logRange[0]);
    return Math.min(0.98, Math.max(0, u)); // position inf alone sits at the right end
  }

  function snap(u) {
    const t = table();
    const beta = Math.pow(10, logRange[0] + u * (logRange[1] - logRange[0]));
    const first = bisectLeft(t.beta, beta);
    let best = t.m, bestDistance = Math.abs(1 - u);
    for (const p of [first - 1, first]) {
      if (p < minPosition(t) || p > t.m) continue;
      const distance = Math.abs(sliderValue(t, p) - u);
      if (distance < bestDistance) { best = p; bestDistance = distance; }
    }
    return best;
  }

  function installControls() {
    slider.addEventListener("input", () => setPosition(snap(Number(slider.value))));
    slider.addEventListener("keydown", (event) => {
      const t = table();
      const big = Math.max(1, Math.ceil(t.m / 50));
      const moves = { ArrowRight: 1, ArrowUp: 1, ArrowLeft: -1, ArrowDown: -1, PageUp: big, PageDown: -big };
      let target = null;
      if (event.key in moves) target = state.position + moves[event.key];
      else if (event.key === "Home") target = minPosition(t);
      else if (event.key === "End") target = t.m;
      if (target === null) return;
      event.preventDefault();
      setPosition(Math.min(t.m, Math.max(minPosition(t), target)));
    });
    document.getElementById("previous").addEventListener("click", () => {
      setPosition(Math.max(minPosition(table()), state.position - 1));
    });
    document.getElementById("next").addEventListener("click", () => {
      setPosition(Math.min(table().m, state.position + 1));
    });
    field.addEventListener("keydown", (event) => { if (event.key === "Enter") applyField(); });
    field.addEventListener("change", applyField);
  }

  function applyField() {
    const text = field.value.trim().toLowerCase();
    const value = text === "inf" || text === "infinity" ? Infinity : Number(text);
    if (!(value > 0) || text === "") {
      fieldError.textContent = "beta: expected a number > 0 or inf, got " + JSON.stringify(field.value);
      return;
    }
    fieldError.textContent = "";
    setBeta(value);
  }

  function installToggle() {
    const toggle = document.getElementById("algorithm-toggle");
    if (algorithms.length < 2) {
      toggle.textContent = LABELS[state.algorithm];
      toggle.style.color = COLOURS[state.algorithm];
      return;
    }
    for (const name of algorithms) {
      const label = document.createElement("label");
      const input = document.createElement("input");
      input.type = "radio"; input.name = "algorithm"; input.value = name;
      input.checked = name === state.algorithm;
      input.addEventListener("change", () => setAlgorithm(name));
      label.appendChild(input);
      label.appendChild(document.createTextNode(" " + LABELS[name]));
      label.style.color = COLOURS[name];
      toggle.appendChild(label);
    }
  }

  // -- readouts --------------------------------------------------------------------------------
  const readouts = document.querySelector("#readouts tbody");

  function lagrangian(m, beta) { return beta === Infinity ? m.I_TY : m.I_TY - m.I_TX / beta; }

  function updateReadouts() {
    const t = table(), p = state.position, m = measures(t, p);
    const low = p === 0 ? 0 : t.beta[p - 1], high = positionBeta(t, p);
    const rows = [
      ["algorithm", LABELS[state.algorithm]],
      ["beta", formatNumber(state.beta, 7)],
      ["tree on", "(" + formatNumber(low, 6) + ", " + formatNumber(high, 6) + "]"],
      ["breakpoint", p + " of " + t.m + (p === 0 ? " (root)" : p === t.m ? " (inf)" : "")],
      ["leaves", state.nLeaves + "  (" + (state.nLeaves / meta.n_cells).toFixed(4) + " of cells)"],
      ["I(T;Y)", m.I_TY.toFixed(6) + " bits"],
      ["I(T;X)", m.I_TX.toFixed(6) + " bits"],
      ["I(T;Y)/I(X;Y)", meta.I_XY > 0 ? (m.I_TY / meta.I_XY).toFixed(6) : "n/a"],
      ["L", lagrangian(m, state.beta).toFixed(6) + " bits"],
    ];
    if (meta.variables) {
      // Several variables: I(T;Y) above is the weighted sum; each variable's own bits follow.
      rows[5][0] = "sum w I(T;V)";
      rows[7][0] = "of sum w I(X;V)";
      rows.push(["colours", meta.layers[state.layer].label]);
      for (const v of meta.variables) {
        const kept = m.information[v.name];
        const share = v.I_XV > 0 ? "  (" + (kept / v.I_XV).toFixed(4) + " of I(X;V))" : "";
        rows.push(["I(T;" + v.name + ")", kept.toFixed(6) + " bits" + share + ", " + v.role + " w " + v.weight]);
      }
    }
    readouts.innerHTML = "";
    for (const [name, value] of rows) {
      const tr = document.createElement("tr");
      const th = document.createElement("th"); th.textContent = name;
      const td = document.createElement("td"); td.textContent = value;
      tr.appendChild(th); tr.appendChild(td); readouts.appendChild(tr);
    }
    if (document.activeElement !== field) field.value = formatNumber(state.beta, 10);
    slider.value = String(sliderValue(t, p));
  }

  // -- plots: static curves cached, the marker drawn on top ----------------------------------
  const plots = {
    plane: { canvas: document.getElementById("plane"), cache: null },
    cardinality: { canvas: document.getElementById("cardinality"), cache: null },
  };
  const MARGIN = { left: 44, right: 10, top: 10, bottom: 30 };
  let maxLeaves = 1;

  function planePoint(t, p) {
    const m = measures(t, p);
    return [meta.H_X > 0 ? m.I_TX / meta.H_X : 0, meta.I_XY > 0 ? m.I_TY / meta.I_XY : 0];
  }

  function toPixel(plot, x, y) {
    const c = plot.canvas, f = plot.frame;
    const px = MARGIN.left + (x - f.x0) / (f.x1 - f.x0) * (c.width - MARGIN.left - MARGIN.right);
    const py = c.height - MARGIN.bottom - (y - f.y0) / (f.y1 - f.y0) * (c.height - MARGIN.top - MARGIN.bottom);
    return [px, py];
  }

  function fromPixel(plot, px, py) {
    const c = plot.canvas, f = plot.frame;
    const x = f.x0 + (px - MARGIN.left) / (c.width - MARGIN.left - MARGIN.right) * (f.x1 - f.x0);
    const y = f.y0 + (c.height - MARGIN.bottom - py) / (c.height - MARGIN.top - MARGIN.bottom) * (f.y1 - f.y0);
    return [x, y];
  }

  function cardinalityX(beta) {
    if (beta === Infinity) return plots.cardinality.frame.x1;
    if (!(beta > 0)) return plots.cardinality.frame.x0;
    return Math.min(plots.cardinality.frame.x1, Math.max(plots.cardinality.frame.x0, Math.log10(beta)));
  }

  function axes(context, plot, xLabel, yLabel, xTicks, yTicks) {
    const c = plot.canvas;
    context.fillStyle = "#fff";
    context.fillRect(0, 0, c.width, c.height);
    context.strokeStyle = "#999";
    context.lineWidth = 1;
    context.strokeRect(MARGIN.left + 0.5, MARGIN.top + 0.5, c.width - MARGIN.left - MARGIN.right, c.height - MARGIN.top - MARGIN.bottom);
    context.fillStyle = "#444";
    context.font = "10px system-ui, sans-serif";
    context.textAlign = "center";
    for (const [value, text] of xTicks) {
      const [px] = toPixel(plot, value, plot.frame.y0);
      context.fillText(text, px, c.height - MARGIN.bottom + 12);
    }
    context.fillText(xLabel, (MARGIN.left + c.width - MARGIN.right) / 2, c.height - 4);
    context.textAlign = "right";
    for (const [value, text] of yTicks) {
      const [, py] = toPixel(plot, plot.frame.x0, value);
      context.fillText(text, MARGIN.left - 4, py + 3);
    }
    context.save();
    context.translate(10, (MARGIN.top + c.height - MARGIN.bottom) / 2);
    context.rotate(-Math.PI / 2);
    context.textAlign = "center";
    context.fillText(yLabel, 0, 0);
    context.restore();
  }

  function polyline(context, plot, points, count, colour, width) {
    // Consecutive points that fall on the same pixel are skipped: O(count), fast at 1e6 points.
    context.strokeStyle = colour;
    context.lineWidth = width;
    context.beginPath();
    let lastX = NaN, lastY = NaN;
    for (let n = 0; n < count; n++) {
      const [x, y] = points(n);
      const [px, py] = toPixel(plot, x, y);
      const rx = Math.round(px * 2), ry = Math.round(py * 2);
      if (rx === lastX && ry === lastY && n < count - 1) continue;
      if (n === 0) context.moveTo(px, py); else context.lineTo(px, py);
      lastX = rx; lastY = ry;
    }
    context.stroke();
  }

  function decadeTicks(lo, hi) {
    const ticks = [];
    const stride = Math.max(1, Math.ceil((hi - lo) / 6));
    for (let e = Math.ceil(lo); e <= hi; e += stride) ticks.push([e, "1e" + e]);
    return ticks;
  }

  function drawPlots(force) {
    const plane = plots.plane, card = plots.cardinality;
    if (force || !plane.cache || plane.cache.algorithm !== state.algorithm) {
      plane.frame = { x0: 0, x1: 1, y0: 0, y1: 1.02 };
      card.frame = { x0: logRange[0], x1: logRange[1], y0: 0, y1: Math.max(1, Math.log10(maxLeaves) * 1.05) };
      for (const plot of [plane, card]) {
        const cache = document.createElement("canvas");
        cache.width = plot.canvas.width; cache.height = plot.canvas.height;
        plot.cache = cache;
        plot.cache.algorithm = state.algorithm;
      }
      const ticks = [0, 0.25, 0.5, 0.75, 1].map((v) => [v, String(v)]);
      let context = plane.cache.getContext("2d");
      axes(context, plane, "I(T;X) / H(X)", "I(T;Y) / I(X;Y)", ticks, ticks);
      // The current algorithm last, on top.
      const order = algorithms.filter((n) => n !== state.algorithm).concat([state.algorithm]);
      for (const name of order) {
        const t = data.algorithms[name];
        polyline(context, plane, (n) => planePoint(t, n), t.m + 1, COLOURS[name], name === state.algorithm ? 1.8 : 1);
      }
      context = card.cache.getContext("2d");
      axes(context, card, "beta (log)", "leaves (log)", decadeTicks(card.frame.x0, card.frame.x1),
           decadeTicks(0, card.frame.y1).map(([v]) => [v, "1e" + v]));
      for (const name of order) {
        const t = data.algorithms[name];
        // Steps: the tree of position p (leaves n_p) holds on (beta[p-1], beta[p]].
        const leavesAt = (p) => Math.log10(measures(t, p).nLeaves);
        const curve = (n) => {
          if (n === 0) return [card.frame.x0, 0];
          if (n === 2 * t.m + 1) return [card.frame.x1, leavesAt(t.m)];
          const q = n - 1, p = q >> 1;
          return [cardinalityX(t.beta[p]), leavesAt((q & 1) === 0 ? p : p + 1)];
        };
        polyline(context, card, curve, 2 * t.m + 2, COLOURS[name], name === state.algorithm ? 1.8 : 1);
      }
    }
    const t = table(), m = measures(t, state.position);
    for (const [plot, point] of [
      [plane, planePoint(t, state.position)],
      [card, [cardinalityX(state.beta), Math.log10(m.nLeaves)]],
    ]) {
      const context = plot.canvas.getContext("2d");
      context.drawImage(plot.cache, 0, 0);
      const [px, py] = toPixel(plot, point[0], point[1]);
      context.fillStyle = "#000";
      context.strokeStyle = "#fff";
      context.lineWidth = 1.5;
      context.beginPath();
      context.arc(px, py, 4.5, 0, 2 * Math.PI);
      context.fill();
      context.stroke();
    }
  }

  function installPlotEvents() {
    plots.plane.canvas.addEventListener("click", (event) => {
      const rect = event.target.getBoundingClientRect();
      const ratio = event.target.width / rect.width;
      const px = (event.clientX - rect.left) * ratio, py = (event.clientY - rect.top) * ratio;
      const t = table();
      let best = minPosition(t), bestDistance = Infinity;
      for (let p = minPosition(t); p <= t.m; p++) {
        const [x, y] = planePoint(t, p);
        const [qx, qy] = toPixel(plots.plane, x, y);
        const distance = (qx - px) * (qx - px) + (qy - py) * (qy - py);
        if (distance < bestDistance) { best = p; bestDistance = distance; }
      }
      setPosition(best);
    });
    plots.cardinality.canvas.addEventListener("click", (event) => {
      const rect = event.target.getBoundingClientRect();
      const ratio = event.target.width / rect.width;
      const [x] = fromPixel(plots.cardinality, (event.clientX - rect.left) * ratio, (event.clientY - rect.top) * ratio);
      const t = table();
      const p = x >= plots.cardinality.frame.x1 ? t.m : bisectLeft(t.beta, Math.pow(10, x));
      setPosition(Math.min(t.m, Math.max(minPosition(t), p)));
    });
  }

  // -- the public interface ------------------------------------------------------------------
  function update() {
    const key = state.algorithm + ":" + state.position;
    const t0 = performance.now();
    if (state.drawn !== key) drawTree();
    const t1 = performance.now();
    renderMap();
    const t2 = performance.now();
    updateReadouts();
    drawPlots(false);
    timings.last_update = { tree_ms: t1 - t0, map_ms: t2 - t1, panel_ms: performance.now() - t2 };
  }

  function setPosition(p) {
    const t = table();
    state.position = p;
    state.beta = positionBeta(t, p);
    update();
  }

  function setBeta(beta) {
    beta = Number(beta);
    if (!(beta > 0)) throw new Error("ibtree viewer: beta must be a number > 0 or Infinity, got " + beta);
    const t = table();
    // The tree for beta: the nodes with beta* < beta are interior, i.e. rank < #{breakpoints < beta}.
    state.position = bisectLeft(t.beta, beta);
    state.beta = beta;
    update();
  }

  function setAlgorithm(name) {
    if (!(name in data.algorithms)) throw new Error("ibtree viewer: no algorithm " + name);
    state.algorithm = name;
    for (const input of document.querySelectorAll("#algorithm-toggle input")) input.checked = input.value === name;
    setBeta(state.beta);
  }

  function currentState() {
    const t = table(), m = measures(t, state.position);
    return {
      beta: state.beta, n_leaves: state.nLeaves, I_TY: m.I_TY, I_TX: m.I_TX,
      lagrangian: lagrangian(m, state.beta), algorithm: state.algorithm,
      position: state.position, n_breakpoints: t.m,
      layer: meta.layers[state.layer].label, information: m.information,
    };
  }

  function setLayer(which) {
    // A layer by position or label: its p(v | t) colours the leaves.
    const n = typeof which === "number" ? which : meta.layers.findIndex((layer) => layer.label === which);
    if (!(n >= 0 && n < meta.layers.length)) throw new Error("ibtree viewer: no layer " + which);
    state.layer = n;
    data.step = data.layers[n].step;
    data.p_occupied = data.layers[n].p;
    const select = document.getElementById("layer-select");
    if (select) select.value = String(n);
    redraw();
  }

  function installLayers() {
    // Several variables: a selector of the layer that colours the leaves (labels as text).
    if (!meta.variables) return;
    const box = document.createElement("div");
    box.id = "layer-box";
    const label = document.createElement("label");
    label.htmlFor = "layer-select";
    label.textContent = "colour by ";
    const select = document.createElement("select");
    select.id = "layer-select";
    meta.layers.forEach((layer, n) => {
      const option = document.createElement("option");
      option.value = String(n);
      option.textContent = layer.label;
      select.appendChild(option);
    });
    select.addEventListener("change", () => setLayer(Number(select.value)));
    box.appendChild(label);
    box.appendChild(select);
    document.querySelector("header").appendChild(box);
  }

  function redraw() {
    // A full redraw of the tree on screen (tree, map view, readouts, plots), in milliseconds.
    const start = performance.now();
    state.drawn = null;
    update();
    return performance.now() - start;
  }

  function legend() {
    const entries = [["#ffffff", meta.variables ? "the chosen p(v | t) = 0" : "free, p(occupied | t) = 0"],
                     ["#c80000", meta.variables ? "1" : "occupied, 1"],
                     ["rgb(" + meta.palette[meta.colour_slots.no_mass].join(",") + ")", "no mass, p(t) = 0"]];
    if (data.known) entries.push(["rgb(" + meta.palette[meta.colour_slots.unknown].join(",") + ")", "unknown cell"]);
    const box = document.getElementById("legend");
    for (const [colour, text] of entries) {
      const span = document.createElement("span");
      const swatch = document.createElement("span");
      swatch.className = "swatch"; swatch.style.background = colour;
      span.appendChild(swatch); span.appendChild(document.createTextNode(text));
      box.appendChild(span);
    }
  }

  async function main() {
    const start = performance.now();
    const decoded = await Promise.all(meta.arrays.map(decodeArray));
    const arrays = {};
    meta.arrays.forEach((spec, n) => { arrays[spec.name] = decoded[n]; });
    data.layers = meta.variables
      ? meta.layers.map((layer, n) => ({ step: arrays["step_" + n], p: arrays["p_" + n] }))
      : [{ step: arrays.step, p: arrays.p_occupied }];
    data.step = data.layers[0].step;
    data.p_occupied = data.layers[0].p;
    data.log2_p_t = arrays.log2_p_t;
    data.known = arrays.known || null;
    data.algorithms = {};
    for (const name of algorithms) {
      const t = {
        rank: arrays["rank_" + name], beta: arrays["bp_beta_" + name], nLeaves: arrays["bp_n_leaves_" + name],
        I_TX: arrays["bp_I_TX_" + name], I_TY: arrays["bp_I_TY_" + name],
        I_TV: (meta.variables || []).map((v, n) => arrays["bp_I_TV_" + name + "_" + n]),
      };
      t.m = t.beta.length;
      data.algorithms[name] = t;
      if (t.m > 0) maxLeaves = Math.max(maxLeaves, t.nLeaves[t.m - 1]);
    }
    timings.decode_ms = performance.now() - start;
    palette32 = new Uint32Array(256);
    const bytes = new Uint8Array(palette32.buffer);
    meta.palette.forEach((rgb, n) => { bytes.set([rgb[0], rgb[1], rgb[2], 255], 4 * n); });
    interior = shapes.slice(0, D).map(([h, w]) => new Uint8Array(h * w));
    interiorList = shapes.slice(0, D).map(([h, w]) => new Int32Array(h * w));
    interiorCount = shapes.slice(0, D).map(() => 0);
    if (data.known) {
      let n = 0;
      for (let c = 0; c < data.known.length; c++) n += data.known[c] === 0 ? 1 : 0;
      unknownCells = new Int32Array(n);
      n = 0;
      for (let c = 0; c < data.known.length; c++) if (data.known[c] === 0) unknownCells[n++] = c;
    }
    cellCanvas = document.createElement("canvas");
    cellCanvas.width = W; cellCanvas.height = H;
    cellImage = cellCanvas.getContext("2d").createImageData(W, H);
    cellPixels = new Uint32Array(cellImage.data.buffer);
    document.getElementById("source").textContent =
      (meta.source ? meta.source + ", " : "") + H + " x " + W + " cells, depth " + D +
      ", I(X;Y) = " + meta.I_XY.toFixed(4) + " bits, H(X) = " + meta.H_X.toFixed(4) + " bits";
    computeLogRange();
    installToggle();
    installLayers();
    installControls();
    installMapEvents();
    installPlotEvents();
    legend();
    fitView();
    const drawStart = performance.now();
    const t = table();
    // Open on a middle breakpoint: a tree with some structure.
    setPosition(Math.min(t.m, Math.max(minPosition(t), Math.floor(t.m / 2))));
    timings.first_draw_ms = performance.now() - drawStart;
    timings.load_ms = performance.now() - start;
    status.textContent = "";
    window.ibtree.ready = true;
  }

  window.ibtree = {
    ready: false,
    setBeta: setBeta,
    setAlgorithm: setAlgorithm,
    setLayer: setLayer,
    setPosition: (p) => setPosition(Math.min(table().m, Math.max(minPosition(table()), p))),
    state: currentState,
    leafAt: leafAt,
    redraw: redraw,
    timings: () => Object.assign({}, timings),
    // The drawing at cell resolution, RGBA rows, as base64 (compact for tests and tools).
    cellPixels: () => {
      const bytes = cellImage.data;
      let text = "";
      for (let start = 0; start < bytes.length; start += 0x8000) {
        text += String.fromCharCode.apply(null, bytes.subarray(start, start + 0x8000));
      }
      return btoa(text);
    },
    meta: meta,
  };
  main().catch((error) => {
    status.textContent = String(error);
    console.error(error);
  });
})();
