// The graph editor's page (docs/editor.md). Plain JS and SVG: the graph's YAML text lives
// on the server, which applies each edit in place and answers with the view to draw.
"use strict";

const SECRET = document.querySelector('meta[name="servolink-secret"]').content;
const SVG = "http://www.w3.org/2000/svg";
const WIDTH = 160, PORT_GAP = 20, HEAD = 34, MIN_SCALE = 0.5;
const state = { view: null, palette: [], kinds: {}, selected: null, link: null, sub: null,
                drag: null };
const $ = (id) => document.getElementById(id);

async function api(path, body) {
  const options = { headers: { "X-Servolink-Secret": SECRET } };
  if (body !== undefined) {
    options.method = "POST";
    options.headers["Content-Type"] = "application/json";
    options.body = JSON.stringify(body);
  }
  const reply = await fetch("/api/edit/" + path, options);
  const data = await reply.json();
  if (!reply.ok) throw new Error(data.error + (data.hint ? "; " + data.hint : ""));
  return data;
}

function status(text, error) {
  const node = $("status");
  node.textContent = text;
  node.classList.toggle("error", !!error);
}

async function run(action) {
  try {
    const view = await action();
    if (view && view.blocks) show(view);
    return view;
  } catch (exc) {
    status(exc.message, true);
    return null;
  }
}

const edit = (op) => run(() => api("op", op));

// -- palette ----------------------------------------------------------------------------
function drawPalette() {
  const words = $("palette-search").value.toLowerCase().split(/\s+/).filter(Boolean);
  const list = $("palette");
  list.replaceChildren();
  for (const block of state.palette) {
    const text = (block.type + " " + block.family + " " + block.summary).toLowerCase();
    if (!words.every((w) => text.includes(w))) continue;
    const item = document.createElement("li");
    item.className = "palette-item";
    item.dataset.type = block.type;
    item.title = "Add a " + block.type + " block";
    const name = document.createElement("span");
    name.className = "type";
    name.textContent = block.type;
    const summary = document.createElement("span");
    summary.className = "summary";
    summary.textContent = block.summary;
    item.append(name, summary);
    item.addEventListener("click", () => addBlock(block.type));
    list.append(item);
  }
}

function freeName(type) {
  const base = type.replace(/([a-z0-9])([A-Z])/g, "$1_$2").toLowerCase();
  const names = new Set(state.view.blocks.map((b) => b.name));
  for (let i = 1; ; i++) if (!names.has(base + i)) return base + i;
}

async function addBlock(type) {
  if (!state.view || !state.view.editable) return;
  const name = freeName(type);
  if (await edit({ op: "add_block", name, type })) select(name);
}

// -- drawing ----------------------------------------------------------------------------
function el(tag, attrs, parent) {
  const node = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs || {})) node.setAttribute(k, v);
  if (parent) parent.append(node);
  return node;
}

function position(name) {
  const v = state.view;
  return v.positions[name] || v.auto_positions[name] || [30, 30];
}

function height(block) {
  return HEAD + PORT_GAP * Math.max(block.inputs.length, block.outputs.length, 1);
}

function portPoint(name, port, output) {
  const block = state.view.blocks.find((b) => b.name === name);
  if (!block) return null;
  const list = output ? block.outputs : block.inputs;
  const index = list.findIndex((p) => p.name === port);
  if (index < 0) return null;
  const [x, y] = position(name);
  return [x + (output ? WIDTH : 0), y + HEAD + PORT_GAP * index + PORT_GAP / 2];
}

function curve(a, b, under) {
  if (under !== undefined && b[0] < a[0] + 30) {  // a feedback link: round beneath both
    return `M${a[0]},${a[1]} H${a[0] + 15} V${under} H${b[0] - 15} V${b[1]} H${b[0]}`;
  }
  const dx = Math.max(40, Math.abs(b[0] - a[0]) / 2);
  return `M${a[0]},${a[1]} C${a[0] + dx},${a[1]} ${b[0] - dx},${b[1]} ${b[0]},${b[1]}`;
}

function messagesFor(kind, key) {
  return state.view.messages.filter((m) => kind === "block" ? m.block === key
    : m.link && m.link.some(([s, d]) => s === key[0] && d === key[1]));
}

function show(view) {
  state.view = view;
  $("file-name").textContent = view.file;
  $("btn-undo").disabled = !view.can_undo || !view.editable;
  $("btn-redo").disabled = !view.can_redo || !view.editable;
  $("btn-save").disabled = !view.dirty || !view.editable;
  $("btn-run").disabled = !view.editable;
  const crumbs = $("crumbs");
  crumbs.replaceChildren();
  if (state.sub) {
    const up = document.createElement("button");
    up.id = "btn-up";
    up.textContent = "\u2190 back to the graph";
    up.addEventListener("click", () => openView(null));
    crumbs.append(" / " + state.sub + " (read-only)", up);
  }
  if (state.selected && !view.blocks.some((b) => b.name === state.selected)) {
    state.selected = null;
  }
  draw();
  inspect();
  const list = $("messages");
  list.replaceChildren();
  for (const message of view.messages) {
    const item = document.createElement("li");
    item.textContent = message.text;
    if (message.block) item.dataset.block = message.block;
    list.append(item);
  }
  if (!view.messages.length) {
    const item = document.createElement("li");
    item.className = "ok";
    item.textContent = view.blocks.length ? "compiles" : "an empty graph: add blocks";
    list.append(item);
  }
  status(view.dirty ? "edited, not saved" : "saved", false);
}

function draw() {
  const view = state.view;
  const blocks = $("blocks"), links = $("links");
  blocks.replaceChildren();
  links.replaceChildren();
  let right = 400, bottom = 300;
  for (const block of view.blocks) {
    const [x, y] = position(block.name);
    const h = height(block);
    right = Math.max(right, x + WIDTH + 60);
    bottom = Math.max(bottom, y + h + 40);
    const g = el("g", { class: "block", transform: `translate(${x},${y})` }, blocks);
    g.dataset.name = block.name;
    if (block.subsystem) g.classList.add("subsystem");
    if (block.io) g.classList.add("io");
    if (block.name === state.selected) g.classList.add("selected");
    const errors = messagesFor("block", block.name);
    if (errors.length) g.classList.add("has-error");
    el("rect", { class: "body", width: WIDTH, height: h }, g);
    el("text", { class: "title", x: 8, y: 15 }, g).textContent = block.name;
    el("text", { class: "type", x: 8, y: 28 }, g).textContent =
      block.subsystem ? "\u25a3 " + block.subsystem : block.io || block.type;
    if (errors.length) el("title", {}, g).textContent = errors.map((m) => m.text).join("\n");
    block.inputs.forEach((port, i) => {
      const cy = HEAD + PORT_GAP * i + PORT_GAP / 2;
      const c = el("circle", { class: "port in", cx: 0, cy, r: 6 }, g);
      c.dataset.port = port.name;
      c.dataset.kind = port.kind;
      el("title", {}, c).textContent = `${port.name} (${port.kind})`;
      el("text", { x: 10, y: cy + 4 }, g).textContent = port.name;
    });
    block.outputs.forEach((port, i) => {
      const cy = HEAD + PORT_GAP * i + PORT_GAP / 2;
      const c = el("circle", { class: "port out", cx: WIDTH, cy, r: 6 }, g);
      c.dataset.port = port.name;
      c.dataset.kind = port.kind;
      el("title", {}, c).textContent = `${port.name} (${port.kind})`;
      el("text", { x: WIDTH - 10, y: cy + 4, "text-anchor": "end" }, g).textContent = port.name;
    });
  }
  for (const [source, destination] of view.links) {
    const [sb, sp = ""] = source.split("."), [db, dp = ""] = destination.split(".");
    const a = portPoint(sb, sp, true), b = portPoint(db, dp, false);
    if (!a || !b) continue;
    const under = Math.max(...[sb, db].map((n) => position(n)[1] +
      height(view.blocks.find((k) => k.name === n)))) + 12;
    const path = el("path", { class: "link", d: curve(a, b, under) }, links);
    path.dataset.source = source;
    path.dataset.destination = destination;
    const errors = messagesFor("link", [source, destination]);
    if (errors.length) {
      path.classList.add("has-error");
      el("title", {}, path).textContent = errors.map((m) => m.text).join("\n");
    }
    if (state.link && state.link[0] === source && state.link[1] === destination) {
      path.classList.add("selected");
    }
  }
  const svg = $("canvas");
  // the whole graph when it fits, else at least half size, scrolled inside its pane
  const pane = $("canvas-scroll");
  const scale = Math.min(1, Math.max(MIN_SCALE, pane.clientWidth / right));
  svg.setAttribute("viewBox", `0 0 ${right} ${bottom}`);
  svg.setAttribute("width", Math.max(right * scale, pane.clientWidth - 1));
  svg.setAttribute("height", Math.max(bottom * scale, pane.clientHeight - 1));
}

// -- the inspector ----------------------------------------------------------------------
function field(label, input, parent) {
  const row = document.createElement("div");
  row.className = "field";
  const name = document.createElement("label");
  name.textContent = label;
  if (input.id) name.htmlFor = input.id;
  row.append(name, input);
  parent.append(row);
  return row;
}

function input(id, value, onChange) {
  const node = document.createElement("input");
  if (id) node.id = id;
  node.value = value === undefined || value === null ? "" : value;
  node.addEventListener("change", () => onChange(node.value));
  return node;
}

function button(id, text, onClick, parent) {
  const node = document.createElement("button");
  node.id = id;
  node.textContent = text;
  node.addEventListener("click", onClick);
  parent.append(node);
  return node;
}

const yamlText = (value) => value === undefined || value === null ? "" :
  typeof value === "string" ? value : JSON.stringify(value);

function inspect() {
  const pane = $("inspector");
  pane.replaceChildren();
  const view = state.view;
  const block = view.blocks.find((b) => b.name === state.selected);
  if (state.link && view.editable) {
    const h = document.createElement("h2");
    h.textContent = "Link " + state.link.join(" \u2192 ");
    pane.append(h);
    button("btn-delete-link", "Delete link", () => deleteLink(state.link), pane);
  }
  if (!block) return inspectGraph(pane);
  if (block.io) {
    const h = document.createElement("h2");
    h.textContent = block.name + " (" + block.summary + ")";
    return pane.append(h);
  }
  const ro = !view.editable;
  const h = document.createElement("h2");
  h.textContent = block.name;
  const summary = document.createElement("p");
  summary.className = "summary";
  summary.textContent = (block.type || block.subsystem) + ": " + block.summary;
  pane.append(h, summary);
  const name = input("block-name", block.name, (v) => rename(block.name, v));
  name.disabled = ro;
  field("Name", name, pane);
  const rate = input("block-rate", yamlText(block.rate),
    (v) => edit({ op: "set_rate", block: block.name, value: v === "" ? null : number(v) }));
  rate.placeholder = "inherited";
  rate.disabled = ro;
  field("Rate (s)", rate, pane);
  for (const message of messagesFor("block", block.name)) {
    const p = document.createElement("p");
    p.className = "block-messages";
    p.textContent = message.text;
    pane.append(p);
  }
  for (const decl of block.declarations) pane.append(paramControl(block, decl, ro));
  if (block.subsystem) button("btn-open", "Open subsystem", () => openView(block.name), pane);
  if (!ro) button("btn-delete-block", "Delete block", () => deleteBlock(block.name), pane);
}

function number(text) {
  const n = Number(text);
  return text.trim() !== "" && Number.isFinite(n) ? n : text;
}

function inspectGraph(pane) {
  const view = state.view;
  const ro = !view.editable;
  const h = document.createElement("h2");
  h.textContent = "Graph " + (view.name || "");
  pane.append(h);
  const rate = input("graph-rate", yamlText(view.rate),
    (v) => edit({ op: "set_rate", block: null, value: v === "" ? null : number(v) }));
  rate.placeholder = "none";
  rate.disabled = ro;
  field("Rate (s)", rate, pane);
  const title = document.createElement("h2");
  title.textContent = "Workspace parameters";
  pane.append(title);
  for (const [name, value] of Object.entries(view.parameters)) {
    const row = input(null, yamlText(value),
      (v) => edit({ op: "set_workspace", name, text: v }));
    row.className = "ws";
    row.dataset.name = name;
    row.disabled = ro;
    field(name, row, pane);
  }
  if (ro) return;
  const wsName = input("ws-name", "", () => {});
  wsName.placeholder = "name";
  const wsValue = input("ws-value", "", () => {});
  wsValue.placeholder = "value";
  field("New parameter", wsName, pane);
  pane.append(wsValue);
  button("btn-ws-add", "Add parameter", () =>
    edit({ op: "set_workspace", name: wsName.value, text: wsValue.value }), pane);
}

// One control per parameter, from its declaration (kind, bounds, choices, pairs); a text
// field takes any YAML value, a `$name` workspace reference included.
function paramControl(block, decl, ro) {
  const row = document.createElement("div");
  row.className = "param";
  row.dataset.param = decl.name;
  const label = document.createElement("label");
  label.textContent = decl.name + " ";
  if (decl.units) {
    const units = document.createElement("span");
    units.className = "units";
    units.textContent = "[" + decl.units + "]";
    label.append(units);
  }
  row.append(label);
  const written = Object.prototype.hasOwnProperty.call(block.params, decl.name);
  const value = written ? block.params[decl.name] : decl.default;
  const reference = typeof value === "string" && value.startsWith("$");
  const set = (v) => edit({ op: "set_param", block: block.name, param: decl.name, value: v });
  const setText = (t) => edit({ op: "set_param", block: block.name, param: decl.name,
                                text: t });
  let control;
  if (decl.kind === "choice" && !reference) {
    control = document.createElement("select");
    for (const choice of decl.choices) {
      const option = document.createElement("option");
      option.value = JSON.stringify(choice);
      option.textContent = String(choice);
      option.selected = choice === value;
      control.append(option);
    }
    control.addEventListener("change", () => set(JSON.parse(control.value)));
  } else if (decl.kind === "bool" && !reference) {
    control = document.createElement("input");
    control.type = "checkbox";
    control.checked = !!value;
    control.addEventListener("change", () => set(control.checked));
  } else if (decl.kind === "pair" && isPair(value)) {
    control = document.createElement("div");
    const parts = pairRow(decl, value, control);
    for (const part of parts) {
      part.addEventListener("change", () => set(parts.map((p) => number(p.value))));
    }
  } else if (decl.kind === "pairs" && Array.isArray(value) && value.every(isPair)) {
    // one row of two bounds per pair (hue: [[0, 10], [170, 180]]), and one more to add
    control = document.createElement("div");
    const rows = value.map((pair) => pairRow(decl, pair, control));
    rows.push(pairRow(decl, ["", ""], control));
    const send = () => set(rows.map((r) => r.map((p) => number(p.value)))
      .filter((pair) => pair.some((v) => v !== "")));
    for (const row of rows) for (const part of row) part.addEventListener("change", send);
  } else {
    control = document.createElement("input");
    control.type = "text";
    if (["float", "int"].includes(decl.kind)) control.inputMode = "decimal";
    control.value = value === null || value === undefined ? "" : yamlText(value);
    if (!written) control.placeholder = control.value;
    if (!written) control.value = "";
    control.addEventListener("change", () => {
      const text = control.value.trim();
      if (text === "") set(null);
      else if (decl.kind === "str" && !text.startsWith("$")) set(text);
      else setText(text);
    });
  }
  control.classList.add("value");
  const bounded = ["float", "int"].includes(decl.kind) && typeof decl.min === "number" &&
    typeof decl.max === "number" && !reference;
  if (bounded) {  // a slider across the declared bounds, as the tuning view has
    const slider = document.createElement("input");
    slider.type = "range";
    slider.className = "slider";
    slider.min = decl.min;
    slider.max = decl.max;
    slider.step = decl.integer ? 1 : (decl.max - decl.min) / 100;
    slider.value = typeof value === "number" ? value : decl.min;
    slider.disabled = ro;
    slider.title = `${decl.min} .. ${decl.max}`;
    slider.addEventListener("change", () => set(Number(slider.value)));
    row.append(slider);
  }
  if (control.tagName !== "DIV") control.disabled = ro;
  else for (const part of control.querySelectorAll("input")) part.disabled = ro;
  row.append(control);
  const accepted = document.createElement("div");
  accepted.className = "accepted";
  accepted.textContent = (decl.doc ? decl.doc + "; " : "") + decl.accepted +
    (decl.required ? " (required)" : "") + "; or $name";
  row.append(accepted);
  return row;
}

const isPair = (v) => Array.isArray(v) && v.length === 2 &&
  v.every((x) => typeof x === "number");

function pairRow(decl, pair, parent) {
  const row = document.createElement("div");
  row.className = "pair";
  const parts = pair.map((v, i) => {
    const part = document.createElement("input");
    part.type = "number";
    part.className = i ? "hi" : "lo";
    part.value = v;
    part.title = decl.accepted;
    if (typeof decl.min === "number") part.min = decl.min;
    if (typeof decl.max === "number") part.max = decl.max;
    row.append(part);
    return part;
  });
  parent.append(row);
  return parts;
}

// -- edits ------------------------------------------------------------------------------
function select(name) {
  state.selected = name;
  state.link = null;
  draw();
  inspect();
}

async function rename(old, name) {
  if (name === old) return;
  if (await edit({ op: "rename_block", name: old, new_name: name })) select(name);
}

async function deleteBlock(name) {
  state.selected = null;
  await edit({ op: "delete_block", name });
}

async function deleteLink(link) {
  state.link = null;
  await edit({ op: "delete_link", source: link[0], destination: link[1] });
}

async function openView(name) {
  state.sub = name;
  state.selected = null;
  state.link = null;
  await run(() => api("graph" + (name ? "?view=" + encodeURIComponent(name) : "")));
}

// a graph's own port is written by its name alone ("image -> hsv.image")
const endpoint = (block, port) => port ? block + "." + port : block;

function svgPoint(event) {
  const svg = $("canvas");
  const point = svg.createSVGPoint();
  point.x = event.clientX;
  point.y = event.clientY;
  return point.matrixTransform(svg.getScreenCTM().inverse());
}

function onPointerDown(event) {
  const target = event.target;
  const g = target.closest(".block");
  if (target.classList.contains("link")) {
    state.link = [target.dataset.source, target.dataset.destination];
    state.selected = null;
    draw();
    inspect();
    return;
  }
  if (!g) {
    if (state.selected || state.link) { state.selected = null; state.link = null; draw(); inspect(); }
    return;
  }
  const name = g.dataset.name;
  const p = svgPoint(event);
  event.preventDefault();
  if (target.classList.contains("out") && state.view.editable) {
    const kind = target.dataset.kind;
    const allowed = state.kinds[kind] || [];
    for (const port of document.querySelectorAll(".port.in")) {
      port.classList.add(allowed.includes(port.dataset.kind) ? "compatible" : "incompatible");
    }
    state.drag = { kind: "link", source: endpoint(name, target.dataset.port), allowed,
                   from: portPoint(name, target.dataset.port, true) };
    return;
  }
  // a double click (the page redraws on the first, so no dblclick event reaches it)
  const now = Date.now();
  const again = state.lastDown && state.lastDown.name === name && now - state.lastDown.at < 500;
  state.lastDown = { name, at: now };
  if (again) return onDoubleClick(event);
  if (state.selected !== name) select(name);
  const [x, y] = position(name);
  state.drag = { kind: "move", name, dx: p.x - x, dy: p.y - y, moved: false };
}

function onPointerMove(event) {
  const drag = state.drag;
  if (!drag) return;
  const p = svgPoint(event);
  if (drag.kind === "link") {
    const line = $("drag-link");
    line.classList.remove("hidden");
    line.setAttribute("d", curve(drag.from, [p.x, p.y]));
    return;
  }
  if (!state.view.editable) return;
  drag.moved = true;
  drag.x = Math.max(0, p.x - drag.dx);
  drag.y = Math.max(0, p.y - drag.dy);
  state.view.positions[drag.name] = [drag.x, drag.y];
  draw();
}

async function onPointerUp(event) {
  const drag = state.drag;
  state.drag = null;
  $("drag-link").classList.add("hidden");
  if (!drag) return;
  if (drag.kind === "move") {
    const io = state.view.blocks.some((b) => b.name === drag.name && b.io);
    if (drag.moved && !io) await edit({ op: "move", block: drag.name, x: drag.x, y: drag.y });
    return;
  }
  for (const port of document.querySelectorAll(".port.in")) {
    port.classList.remove("compatible", "incompatible");
  }
  const target = document.elementFromPoint(event.clientX, event.clientY);
  if (!target || !target.classList.contains("in")) return;
  if (!drag.allowed.includes(target.dataset.kind)) {
    status(`${drag.source} cannot feed a ${target.dataset.kind} input`, true);
    return;
  }
  const destination = endpoint(target.closest(".block").dataset.name, target.dataset.port);
  await edit({ op: "add_link", source: drag.source, destination });
}

function onDoubleClick(event) {
  const g = event.target.closest(".block");
  state.drag = null;
  const block = g && state.view.blocks.find((b) => b.name === g.dataset.name);
  if (block && block.subsystem && !state.sub) openView(block.name);
}

function onKey(event) {
  const typing = ["INPUT", "SELECT", "TEXTAREA"].includes(document.activeElement.tagName);
  if (typing || !state.view || !state.view.editable) return;
  const mod = event.ctrlKey || event.metaKey;
  if (mod && event.key.toLowerCase() === "z" && !event.shiftKey) {
    event.preventDefault();
    run(() => api("undo", {}));
  } else if (mod && (event.key.toLowerCase() === "y" ||
                     (event.key.toLowerCase() === "z" && event.shiftKey))) {
    event.preventDefault();
    run(() => api("redo", {}));
  } else if (event.key === "Delete" || event.key === "Backspace") {
    if (state.link) deleteLink(state.link);
    else if (state.selected && !state.view.blocks.some((b) => b.name === state.selected
                                                         && b.io)) deleteBlock(state.selected);
  }
}

async function save() {
  try {
    const { diff, file } = await api("diff");
    $("diff-file").textContent = file;
    $("diff").textContent = diff || "(no change)";
    $("diff-dialog").showModal();
  } catch (exc) {
    status(exc.message, true);
  }
}

async function confirmSave() {
  $("diff-dialog").close();
  const view = await run(() => api("save", {}));
  if (view) status("saved to " + view.saved.file, false);
}

async function startRun() {
  status("starting the run\u2026", false);
  const started = await run(() => api("run", {}));
  if (started && started.url) window.location.href = started.url;
}

async function main() {
  const palette = await api("palette");
  state.palette = palette.blocks;
  state.kinds = palette.kinds;
  drawPalette();
  $("palette-search").addEventListener("input", drawPalette);
  $("btn-undo").addEventListener("click", () => run(() => api("undo", {})));
  $("btn-redo").addEventListener("click", () => run(() => api("redo", {})));
  $("btn-save").addEventListener("click", save);
  $("btn-confirm-save").addEventListener("click", confirmSave);
  $("btn-cancel-save").addEventListener("click", () => $("diff-dialog").close());
  $("btn-run").addEventListener("click", startRun);
  const svg = $("canvas");
  svg.addEventListener("pointerdown", onPointerDown);
  window.addEventListener("pointermove", onPointerMove);
  window.addEventListener("pointerup", onPointerUp);
  document.addEventListener("keydown", onKey);
  window.addEventListener("resize", () => state.view && draw());
  await openView(null);
  document.body.dataset.ready = "1";
}

main();
