/* servolink live-tuning dashboard. Plain script, no build step, no external resources.
 *
 * Talks to the tuning API (docs/tuning-api.md): GET /api/model builds the parameter
 * controls from each parameter's schema; changes go out as POST /api/params (debounced:
 * all the changes of one gesture in one request, so they apply at the same tick); signals
 * come in over the /api/watch WebSocket; /api/stats is polled. A ?token=T in the page's
 * URL is sent on every request (Authorization header for fetch, ?token= for the
 * WebSocket and the preview image), and so is the run's secret, which the server puts in
 * this page's <meta name="servolink-secret"> (X-Servolink-Secret header for fetch,
 * ?secret= for the WebSocket and the preview image): docs/tuning-api.md, Security.
 */
"use strict";

(() => {
  const TOKEN = new URLSearchParams(location.search).get("token");
  const SECRET = (document.querySelector('meta[name="servolink-secret"]') || {}).content || "";
  const DEBOUNCE_MS = 120;
  const STATS_MS = 1000;
  const WATCH_HZ = 10;
  const SCOPE_SECONDS = 20;
  const SERIES_COLORS = ["#2563eb", "#dc2626", "#059669", "#d97706", "#7c3aed",
                         "#db2777", "#0891b2", "#65a30d", "#9333ea", "#475569"];
  const NUMERIC_KINDS = new Set(["scalar", "vector", "array"]);

  const $ = (sel, root = document) => root.querySelector(sel);
  const el = (tag, attrs = {}, ...children) => {
    const node = document.createElement(tag);
    for (const [key, value] of Object.entries(attrs)) {
      if (value === undefined || value === null || value === false) continue;
      if (key === "class") node.className = value;
      else if (key === "text") node.textContent = value;
      else if (key.startsWith("on")) node.addEventListener(key.slice(2), value);
      else if (key in node && typeof value !== "string") node[key] = value;
      else node.setAttribute(key, value === true ? "" : value);
    }
    for (const child of children.flat()) {
      if (child !== null && child !== undefined && child !== false) {
        node.append(child instanceof Node ? child : document.createTextNode(String(child)));
      }
    }
    return node;
  };
  const slug = (name) => name.replace(/[^A-Za-z0-9_]+/g, "-");

  // -- talking to the server ----------------------------------------------------------
  function withToken(url) {  // the secret and the token, for a WebSocket or an <img>
    const add = (u, key, value) =>
      value ? u + (u.includes("?") ? "&" : "?") + key + "=" + encodeURIComponent(value) : u;
    return add(add(url, "secret", SECRET), "token", TOKEN);
  }

  class ApiError extends Error {
    constructor(status, body) {
      super((body && body.error) || `HTTP ${status}`);
      this.status = status;
      this.name_ = body && body.name;
      this.hint = body && body.hint;
    }
  }

  async function api(path, body) {
    const opts = {headers: {"X-Servolink-Secret": SECRET}, cache: "no-store"};
    if (TOKEN) opts.headers.Authorization = "Bearer " + TOKEN;
    if (body !== undefined) {
      opts.method = "POST";
      opts.headers["Content-Type"] = "application/json";
      opts.body = JSON.stringify(body);
    }
    let reply;
    try {
      reply = await fetch(path, opts);
    } catch (exc) {
      throw new ApiError(0, {error: "the server does not answer (" + exc.message + ")"});
    }
    let data = null;
    try { data = await reply.json(); } catch (exc) { data = null; }
    if (!reply.ok) throw new ApiError(reply.status, data);
    return data;
  }

  function banner(text) {
    const node = $("#banner");
    node.textContent = text || "";
    node.classList.toggle("hidden", !text);
  }

  // -- formatting ---------------------------------------------------------------------
  function fmt(value, digits = 4) {
    if (value === null || value === undefined) return "–";
    if (typeof value === "boolean") return value ? "true" : "false";
    if (typeof value === "number") {
      if (Number.isInteger(value)) return String(value);
      const abs = Math.abs(value);
      if (abs !== 0 && (abs < 1e-3 || abs >= 1e6)) return value.toExponential(2);
      return String(Number(value.toPrecision(digits)));
    }
    if (Array.isArray(value)) return "[" + value.map((v) => fmt(v, digits)).join(", ") + "]";
    return String(value);
  }

  function niceStep(span) {
    if (!(span > 0)) return "any";
    const raw = span / 200;
    const p = Math.pow(10, Math.floor(Math.log10(raw)));
    const m = raw / p;
    return (m < 2 ? 1 : m < 5 ? 2 : 5) * p;
  }

  function niceCeil(x) {
    if (!(x > 0)) return 1;
    const p = Math.pow(10, Math.floor(Math.log10(x)));
    for (const m of [1, 2, 2.5, 5, 10]) if (m * p >= x) return m * p;
    return 10 * p;
  }

  const isNum = (v) => typeof v === "number" || v === null;
  const isPair = (v) => Array.isArray(v) && v.length === 2 && v.every((x) => typeof x === "number");
  const isPairList = (v) => Array.isArray(v) && v.length > 0 && v.every(isPair);
  const sameValue = (a, b) => JSON.stringify(a) === JSON.stringify(b);

  // -- state --------------------------------------------------------------------------
  const state = {
    model: null,
    schema: new Map(),    // block full name -> {param, block}
    usedBy: new Map(),    // block full name -> workspace names that set it
    values: new Map(),    // name -> value in force (as last heard)
    controls: new Map(),  // name -> [control]
    version: null,
    runState: null,
  };

  // -- parameter controls -------------------------------------------------------------
  // A control: {node, names, set(value), onChange(cb)}; it calls send(names, value) itself.

  // The declared bounds in force for this block (GET /api/model); open ends get a range
  // around the value.
  function boundsFor(spec, value) {
    let lo = spec.min, hi = spec.max;
    const flat = [].concat(...[value]).flat().filter((x) => typeof x === "number");
    const top = flat.length ? Math.max(...flat.map(Math.abs)) : 1;
    if (lo === null || lo === undefined) lo = flat.every((x) => x >= 0) ? 0 : -niceCeil(2 * top);
    if (hi === null || hi === undefined) hi = niceCeil(2 * top);
    return [lo, hi];
  }

  function stepFor(spec, lo, hi) {
    if (spec.integer) return 1;
    return niceStep(hi - lo);
  }

  function gradientFor(spec) {
    const g = spec.display;
    if (g === "hue") {
      const stops = [];
      for (let h = 0; h <= 180; h += 15) stops.push(`hsl(${h * 2}, 90%, 50%) ${(h / 180) * 100}%`);
      return `linear-gradient(to right, ${stops.join(", ")})`;
    }
    if (g === "saturation") return "linear-gradient(to right, hsl(0, 0%, 62%), hsl(0, 95%, 50%))";
    if (g === "value") return "linear-gradient(to right, #000, hsl(0, 95%, 50%))";
    return null;
  }

  function numberInput(spec, lo, hi, step, label) {
    return el("input", {
      type: "number", class: "num", step: step === "any" ? "any" : String(step),
      min: lo ?? undefined, max: hi ?? undefined, "aria-label": label,
      placeholder: spec.kind === "float" ? "none" : "",
    });
  }

  // A single slider with its number field.
  function sliderControl(spec, send) {
    const [lo, hi] = [spec.min, spec.max];
    const step = stepFor(spec, lo, hi);
    const range = el("input", {type: "range", class: "slider", min: lo, max: hi, step,
                               "aria-label": spec.label});
    const num = numberInput(spec, lo, hi, step, spec.label + " value");
    range.addEventListener("input", () => { num.value = range.value; send(Number(range.value)); });
    num.addEventListener("change", () => {
      if (num.value === "") return;
      range.value = num.value;
      send(Number(num.value));
    });
    return {
      node: el("div", {class: "slider-row"}, range, num),
      set(v) { range.value = v ?? lo; num.value = v ?? ""; },
    };
  }

  // A two-ended range slider [lo, hi], with two number fields. `emit(pair)` sends.
  function rangeWidget(spec, value, emit, label) {
    let [min, max] = boundsFor(spec, value);
    const step = stepFor(spec, min, max);
    const track = el("div", {class: "track"});
    const grad = gradientFor(spec);
    if (grad) { track.style.background = grad; track.classList.add("gradient"); }
    const fill = el("div", {class: "fill"});
    const loR = el("input", {type: "range", class: "lo", min, max, step,
                             "aria-label": `${label} lower bound`});
    const hiR = el("input", {type: "range", class: "hi", min, max, step,
                             "aria-label": `${label} upper bound`});
    const loN = numberInput(spec, null, null, step, `${label} lower bound value`);
    const hiN = numberInput(spec, null, null, step, `${label} upper bound value`);
    loN.classList.add("lo");
    hiN.classList.add("hi");
    const slider = el("div", {class: "range2"}, track, fill, loR, hiR);
    let current = value.slice();

    function widen(v) {
      if (v < min) { min = v; loR.min = hiR.min = v; }
      if (v > max) { max = v; loR.max = hiR.max = v; }
    }
    function paint() {
      const f = (x) => (max > min ? (x - min) / (max - min) : 0);
      const a = Math.min(f(current[0]), f(current[1])), b = Math.max(f(current[0]), f(current[1]));
      fill.style.left = `calc(8px + (100% - 16px) * ${a})`;
      fill.style.width = `calc((100% - 16px) * ${b - a})`;
      // keep the lower thumb reachable when both sit at the top
      loR.style.zIndex = f(current[0]) > 0.95 ? 4 : 3;
    }
    function show() {
      loR.value = current[0]; hiR.value = current[1];
      loN.value = current[0]; hiN.value = current[1];
      paint();
    }
    function fromSlider(which) {
      let lo = Number(loR.value), hi = Number(hiR.value);
      if (lo > hi) {  // the handles do not cross
        if (which === 0) lo = hi; else hi = lo;
      }
      current = [lo, hi];
      show();
      emit(current.slice());
    }
    function fromNumber() {
      if (loN.value === "" || hiN.value === "") return;
      current = [Number(loN.value), Number(hiN.value)];
      widen(current[0]); widen(current[1]);
      show();
      emit(current.slice());
    }
    loR.addEventListener("input", () => fromSlider(0));
    hiR.addEventListener("input", () => fromSlider(1));
    loN.addEventListener("change", fromNumber);
    hiN.addEventListener("change", fromNumber);
    show();
    return {
      node: el("div", {class: "range-row"}, loN, slider, hiN),
      set(v) {
        if (!isPair(v)) return;
        current = v.slice(); widen(v[0]); widen(v[1]); show();
      },
    };
  }

  function pairControl(spec, send) {
    let value = isPair(spec.value) ? spec.value : [0, 1];
    const w = rangeWidget(spec, value, (pair) => { value = pair; send(pair); }, spec.label);
    return {node: w.node, set(v) { value = v; w.set(v); }};
  }

  function pairListControl(spec, send) {
    let value = spec.value.map((p) => p.slice());
    const box = el("div", {class: "pair-list"});
    let widgets = [];
    function build() {
      box.replaceChildren();
      widgets = value.map((pair, i) => {
        const w = rangeWidget(spec, pair, (p) => {
          value = value.map((q, j) => (j === i ? p : q));
          send(value.map((q) => q.slice()));
        }, `${spec.label} range ${i + 1}`);
        box.append(el("div", {class: "pair-item"}, el("span", {class: "pair-index", text: i + 1}), w.node));
        return w;
      });
    }
    build();
    return {
      node: box,
      set(v) {
        if (!isPairList(v)) return;
        if (v.length !== value.length) { value = v.map((p) => p.slice()); build(); return; }
        value = v.map((p) => p.slice());
        value.forEach((p, i) => widgets[i].set(p));
      },
    };
  }

  function numberControl(spec, send) {
    const step = spec.kind === "int" ? 1 : "any";
    const num = numberInput(spec, spec.min, spec.max, step, spec.label);
    num.addEventListener("change", () => {
      if (num.value === "") return;
      send(Number(num.value));
    });
    return {node: el("div", {class: "number-row"}, num),
            set(v) { num.value = v === null || v === undefined ? "" : v; }};
  }

  function vectorControl(spec, send) {
    let value = spec.value.slice();
    const row = el("div", {class: "vector-row"});
    let inputs = [];
    function build() {
      row.replaceChildren();
      inputs = value.map((x, i) => {
        const num = numberInput(spec, spec.min, spec.max, "any", `${spec.label}[${i}]`);
        num.value = x ?? "";
        num.addEventListener("change", () => {
          if (num.value === "") return;
          value = value.map((y, j) => (j === i ? Number(num.value) : y));
          send(value.slice());
        });
        row.append(num);
        return num;
      });
    }
    build();
    return {node: row, set(v) {
      if (!Array.isArray(v)) return;
      if (v.length !== value.length) { value = v.slice(); build(); return; }
      value = v.slice();
      v.forEach((x, i) => { inputs[i].value = x ?? ""; });
    }};
  }

  function checkboxControl(spec, send) {
    const box = el("input", {type: "checkbox", "aria-label": spec.label});
    box.addEventListener("change", () => send(box.checked));
    return {node: el("label", {class: "switch"}, box, el("span", {class: "switch-ui"})),
            set(v) { box.checked = !!v; }};
  }

  function selectControl(spec, send) {
    const sel = el("select", {"aria-label": spec.label},
                   spec.choices.map((c) => el("option", {value: c, text: c})));
    sel.addEventListener("change", () => send(sel.value));
    return {node: sel, set(v) { sel.value = v; }};
  }

  function textControl(spec, send, asJson) {
    const input = el("input", {type: "text", class: asJson ? "json" : "text",
                               "aria-label": spec.label, spellcheck: "false"});
    input.addEventListener("change", () => {
      if (!asJson) { send(input.value); return; }
      let parsed;
      try { parsed = JSON.parse(input.value); } catch (exc) {
        showError(spec.names, `not valid JSON: ${exc.message}`, "for example [1, 2] or \"text\"");
        return;
      }
      send(parsed);
    });
    return {node: input, set(v) { input.value = asJson ? JSON.stringify(v) : (v ?? ""); }};
  }

  function makeControl(spec, send) {
    const {kind, value} = spec;
    if (kind === "bool" || typeof value === "boolean") return checkboxControl(spec, send);
    if (kind === "choice" && spec.choices) return selectControl(spec, send);
    if ((kind === "float" || kind === "int") && spec.min !== null && spec.min !== undefined &&
        spec.max !== null && spec.max !== undefined) return sliderControl(spec, send);
    if (kind === "float" || kind === "int" || (kind !== "str" && typeof value === "number"))
      return numberControl(spec, send);
    if (kind === "pair" && isPair(value)) return pairControl(spec, send);
    if (kind === "pairs" && isPairList(value)) return pairListControl(spec, send);
    if (Array.isArray(value) && value.length <= 8 && value.every(isNum))
      return vectorControl(spec, send);
    if (kind === "str" || typeof value === "string") return textControl(spec, send, false);
    return textControl(spec, send, true);
  }

  // -- sending changes ----------------------------------------------------------------
  const outbox = {pending: new Map(), timer: null, inFlight: false};

  function queue(names, value) {
    for (const name of names) {
      outbox.pending.set(name, value);
      markRow(name, "pending");
    }
    clearTimeout(outbox.timer);
    outbox.timer = setTimeout(flush, DEBOUNCE_MS);
  }

  async function flush() {
    if (outbox.inFlight || outbox.pending.size === 0) return;
    const changes = Object.fromEntries(outbox.pending);
    outbox.pending.clear();
    outbox.inFlight = true;
    const names = Object.keys(changes);
    names.forEach((n) => clearError(n));
    try {
      const reply = await api("/api/params", {set: changes});
      const ack = $("#last-ack");
      const what = names.length === 1 ? names[0] : `${names.length} parameters`;
      ack.textContent = reply.tick === null || reply.tick === undefined
        ? `staged as v${reply.version}: applies at the next ${reply.state === "paused" ? "step" : "tick"}`
        : `applied at tick ${reply.tick}`;
      ack.title = `${what}, parameter version ${reply.version}`;
      ack.dataset.tick = reply.tick ?? "";
      ack.classList.remove("error");
      ack.classList.add("ok");
      flash(ack);
      state.version = reply.version;
      $("#stat-version").textContent = reply.version;
      for (const [name, value] of Object.entries(reply.values || changes)) {
        state.values.set(name, value);
        if (!outbox.pending.has(name)) {
          updateControls(name, value, false);
          markRow(name, "applied");
        }
      }
    } catch (exc) {
      const offender = exc.name_ && names.includes(exc.name_) ? [exc.name_] : names;
      showError(offender, exc.message, exc.hint);
      const ack = $("#last-ack");
      ack.textContent = `refused (${exc.status || "no answer"}): nothing changed`;
      ack.classList.remove("ok");
      ack.classList.add("error");
      names.forEach((n) => markRow(n, "refused"));
      await refreshValues(names, true);  // show the values in force again
    } finally {
      outbox.inFlight = false;
      if (outbox.pending.size) flush();
    }
  }

  function rowsOf(name) {
    return document.querySelectorAll(`.param[data-names~="${CSS.escape(name)}"]`);
  }

  function markRow(name, status) {
    for (const row of rowsOf(name)) {
      row.classList.remove("pending", "applied", "refused");
      row.classList.add(status);
      if (status === "applied") setTimeout(() => row.classList.remove("applied"), 900);
    }
  }

  function showError(names, message, hint) {
    for (const name of names) {
      for (const row of rowsOf(name)) {
        const box = $(".param-error", row);
        box.replaceChildren(el("strong", {text: message}),
                            hint ? el("span", {class: "hint", text: " " + hint}) : null);
        box.classList.remove("hidden");
        row.classList.add("refused");
      }
    }
  }

  function clearError(name) {
    for (const row of rowsOf(name)) {
      $(".param-error", row).classList.add("hidden");
      row.classList.remove("refused");
    }
  }

  function flash(node) {
    node.classList.remove("flash");
    void node.offsetWidth;
    node.classList.add("flash");
  }

  function updateControls(name, value, fromServer) {
    for (const control of state.controls.get(name) || []) {
      if (fromServer && control.node.contains(document.activeElement) &&
          document.activeElement.type !== "range") continue;  // the user is typing there
      control.set(value);
      if (control.group) {
        const values = control.group.map((n) => state.values.get(n));
        control.row.classList.toggle("mixed", !values.every((v) => sameValue(v, values[0])));
      }
    }
  }

  async function refreshValues(names, force = false) {
    try {
      const query = names && names.length ? "?names=" + names.map(encodeURIComponent).join(",") : "";
      const reply = await api("/api/params" + query);
      state.version = reply.version;
      for (const [name, value] of Object.entries(reply.values)) {
        state.values.set(name, value);
        if (!outbox.pending.has(name)) updateControls(name, value, !force);
      }
    } catch (exc) { /* the stats poll reports a lost server */ }
  }

  // -- building the parameter panel ---------------------------------------------------
  function specOf(decl, block, label, names) {
    return {...decl, label, names};
  }

  function paramRow(spec, extra) {
    const row = el("div", {class: "param", "data-names": spec.names.join(" "),
                           id: "param-" + slug(spec.names.join("+"))});
    const control = makeControl(spec, (value) => {
      for (const n of spec.names) state.values.set(n, value);
      queue(spec.names, value);
    });
    control.set(spec.value);
    control.row = row;
    if (spec.names.length > 1) control.group = spec.names;
    for (const n of spec.names) {
      if (!state.controls.has(n)) state.controls.set(n, []);
      state.controls.get(n).push(control);
    }
    const units = spec.units ? el("span", {class: "units", text: spec.units}) : null;
    const head = el("div", {class: "param-head"},
                    el("span", {class: "param-name", text: spec.label}), units,
                    el("span", {class: "status-dot", "aria-hidden": "true"}),
                    extra || null);
    const help = [spec.doc, spec.accepted ? `accepts ${spec.accepted}` : null,
                  spec.default !== undefined && spec.default !== null ? `default ${fmt(spec.default)}` : null]
      .filter(Boolean).join(" · ");
    row.title = help;
    row.append(head, control.node, el("div", {class: "param-error hidden", role: "alert"}));
    return row;
  }

  function buildParams() {
    const model = state.model;
    const root = $("#params");
    root.replaceChildren();
    state.controls.clear();
    const linked = $("#link-instances").checked;
    const byPath = new Map(model.blocks.map((b) => [b.path, b]));

    // workspace parameters: their schema is that of the block parameter they set
    const wsSection = el("details", {class: "group workspace", open: true},
                         el("summary", {}, el("span", {class: "group-title", text: "Workspace"}),
                            el("span", {class: "group-sub", text: "the graph's named parameters ($name), each sets every block that uses it"})));
    const tunableWs = model.workspace.filter((w) => w.tunable);
    const groups = new Map();  // 'sat' -> [entries of instances]
    for (const w of tunableWs) {
      const dot = w.name.lastIndexOf(".");
      const key = dot < 0 ? "\u0000" + w.name : w.name.slice(dot + 1);
      if (!groups.has(key)) groups.set(key, []);
      groups.get(key).push(w);
    }
    for (const [key, entries] of groups) {
      const now = (w) => (state.values.has(w.name) ? state.values.get(w.name) : w.value);
      const together = linked && entries.length > 1 &&
        entries.every((w) => sameValue(now(w), now(entries[0])));
      const sets = together ? [entries] : entries.map((w) => [w]);
      for (const members of sets) {
        const first = members[0];
        const target = (first.used_by || [])[0];
        const info = target && state.schema.get(target);
        const decl = info ? {...info.param} : {kind: "any"};
        decl.value = now(first);
        decl.default = undefined;
        const label = together ? key : first.name;
        const spec = specOf(decl, info && info.block, label, members.map((w) => w.name));
        const usedBy = [...new Set(members.flatMap((w) => w.used_by || []))];
        spec.doc = [info && info.param.doc, usedBy.length ? `sets ${usedBy.join(", ")}` : null]
          .filter(Boolean).join(" · ");
        const tag = together
          ? el("span", {class: "tag", text: members.map((w) => w.name.split(".")[0]).join(" + ")})
          : null;
        wsSection.append(paramRow(spec, tag));
      }
    }
    if (!tunableWs.length) wsSection.append(el("p", {class: "muted small", text: "no tunable workspace parameters"}));
    root.append(wsSection);

    // blocks, in execution order
    for (const block of model.blocks) {
      const tunable = block.params.filter((p) => p.tunable);
      if (!tunable.length) continue;
      const fixed = block.params.filter((p) => !p.tunable);
      const section = el("details", {class: "group block", "data-block": block.path},
                         el("summary", {},
                            el("span", {class: "group-title", text: block.path}),
                            el("span", {class: "group-sub", text: `${block.type} · ${block.rate}`})));
      for (const decl of tunable) {
        const spec = specOf({...decl, value: state.values.has(decl.full_name)
          ? state.values.get(decl.full_name) : decl.value}, byPath.get(block.path), decl.name,
                            [decl.full_name]);
        const setters = state.usedBy.get(decl.full_name);
        const extra = setters ? el("span", {class: "tag ws", title: "set by this workspace parameter",
                                            text: "$" + setters.join(", $")}) : null;
        section.append(paramRow(spec, extra));
      }
      if (fixed.length) {
        section.append(el("div", {class: "fixed muted small"}, "fixed: ",
          fixed.map((p) => el("span", {class: "fixed-item", title: p.doc || ""}, `${p.name} = ${fmt(p.value)}`))));
      }
      root.append(section);
    }
    applyFilter();
  }

  function applyFilter() {
    const q = $("#param-filter").value.trim().toLowerCase();
    for (const group of document.querySelectorAll("#params .group")) {
      let shown = 0;
      for (const row of group.querySelectorAll(".param")) {
        const hay = (row.dataset.names + " " + (group.dataset.block || "") + " " +
                     $(".param-name", row).textContent).toLowerCase();
        const match = !q || hay.includes(q);
        row.classList.toggle("hidden", !match);
        shown += match;
      }
      group.classList.toggle("hidden", shown === 0);
      if (q && shown) group.open = true;
    }
  }

  // -- signals: readouts and scopes ---------------------------------------------------
  const watch = {socket: null, names: [], retry: 500, readouts: [], scopes: []};

  function readoutTile(name) {
    const value = el("span", {class: "readout-value", id: "signal-" + slug(name), text: "–"});
    return el("div", {class: "readout", title: name},
              el("span", {class: "readout-name", text: name}), value);
  }

  class Scope {
    constructor(signal) {
      this.signal = signal;
      this.samples = [];  // [t, value]
      this.canvas = el("canvas", {class: "scope-canvas", "aria-label": `scope of ${signal}`});
      this.valueText = el("span", {class: "scope-value", text: "–"});
      this.legend = el("div", {class: "scope-legend"});
      const close = el("button", {type: "button", class: "icon", title: "remove this scope",
                                  "aria-label": `remove scope ${signal}`, text: "×",
                                  onclick: () => removeScope(this)});
      this.node = el("div", {class: "scope", "data-signal": signal},
                     el("div", {class: "scope-head"}, el("span", {class: "scope-name", text: signal}),
                        this.valueText, close),
                     this.canvas, this.legend);
      this.dirty = true;
    }
    push(t, value) {
      this.samples.push([t, value]);
      const cut = t - SCOPE_SECONDS;
      while (this.samples.length && this.samples[0][0] < cut) this.samples.shift();
      if (this.samples.length > 2000) this.samples.splice(0, this.samples.length - 2000);
      this.valueText.textContent = fmt(value, 3);
      this.dirty = true;
    }
    // lanes: [{label, series: [{label, pick(value)}]}]
    lanes(value) {
      if (Array.isArray(value) && value.length && Array.isArray(value[0])) {
        const cols = value[0].length;
        const names = cols === 3 ? ["X", "Y", "Z"] : [...Array(cols).keys()].map((c) => `col ${c}`);
        const rows = Math.min(10, Math.max(...this.samples.map(([, v]) => (Array.isArray(v) ? v.length : 0))));
        return names.map((label, c) => ({label, series: [...Array(rows).keys()].map((r) => ({
          label: `#${r}`, pick: (v) => (Array.isArray(v) && v[r] ? v[r][c] : null)}))}));
      }
      if (Array.isArray(value)) {
        const n = Math.min(10, Math.max(...this.samples.map(([, v]) => (Array.isArray(v) ? v.length : 0))));
        return [{label: "", series: [...Array(n).keys()].map((i) => ({
          label: `[${i}]`, pick: (v) => (Array.isArray(v) ? v[i] ?? null : null)}))}];
      }
      return [{label: "", series: [{label: this.signal, pick: (v) => (typeof v === "boolean" ? +v : v)}]}];
    }
    draw() {
      if (!this.dirty) return;
      this.dirty = false;
      const canvas = this.canvas;
      const dpr = window.devicePixelRatio || 1;
      const width = canvas.clientWidth || 400;
      const last = this.samples.length ? this.samples[this.samples.length - 1][1] : null;
      const lanes = this.lanes(last);
      const laneH = lanes.length > 1 ? 70 : 110;
      const height = laneH * lanes.length;
      if (canvas.width !== Math.round(width * dpr) || canvas.height !== Math.round(height * dpr)) {
        canvas.width = Math.round(width * dpr);
        canvas.height = Math.round(height * dpr);
        canvas.style.height = height + "px";
      }
      const ctx = canvas.getContext("2d");
      ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
      ctx.clearRect(0, 0, width, height);
      ctx.font = "11px system-ui, sans-serif";
      const left = 46, right = 8;
      const tEnd = this.samples.length ? this.samples[this.samples.length - 1][0] : 0;
      const tFirst = this.samples.length ? this.samples[0][0] : 0;
      // the window fills from the left until it spans SCOPE_SECONDS, then scrolls
      const tStart = Math.max(tEnd - SCOPE_SECONDS, Math.min(tFirst, tEnd - 5));
      const span = tEnd - tStart;
      const tickEvery = span > 10 ? 5 : 1;
      const x = (t) => left + ((t - tStart) / span) * (width - left - right);
      lanes.forEach((lane, li) => {
        const top = li * laneH + 6, bottom = (li + 1) * laneH - 14;
        let lo = Infinity, hi = -Infinity;
        for (const s of lane.series) {
          for (const [, v] of this.samples) {
            const y = s.pick(v);
            if (typeof y === "number" && Number.isFinite(y)) { lo = Math.min(lo, y); hi = Math.max(hi, y); }
          }
        }
        if (lo === Infinity) { lo = 0; hi = 1; }
        if (hi - lo < 1e-9) { const pad = Math.abs(hi) * 0.1 || 0.5; lo -= pad; hi += pad; }
        const padY = (hi - lo) * 0.08;
        lo -= padY; hi += padY;
        const y = (v) => bottom - ((v - lo) / (hi - lo)) * (bottom - top);
        ctx.fillStyle = "#f8fafc";
        ctx.fillRect(left, top, width - left - right, bottom - top);
        ctx.strokeStyle = "#e2e8f0";
        ctx.lineWidth = 1;
        ctx.beginPath();
        for (let i = 0; i <= 4; i++) {
          const yy = Math.round(top + (i / 4) * (bottom - top)) + 0.5;
          ctx.moveTo(left, yy); ctx.lineTo(width - right, yy);
        }
        for (let s = Math.ceil(tStart / tickEvery) * tickEvery; s <= tEnd; s += tickEvery) {
          const xx = Math.round(x(s)) + 0.5;
          ctx.moveTo(xx, top); ctx.lineTo(xx, bottom);
        }
        ctx.stroke();
        ctx.fillStyle = "#64748b";
        ctx.textAlign = "right";
        ctx.fillText(fmt(hi, 3), left - 4, top + 9);
        ctx.fillText(fmt(lo, 3), left - 4, bottom);
        if (lane.label) {
          ctx.textAlign = "left";
          ctx.font = "600 11px system-ui, sans-serif";
          ctx.fillStyle = "rgba(248, 250, 252, 0.85)";
          ctx.fillRect(left + 2, top + 2, ctx.measureText(lane.label).width + 8, 14);
          ctx.fillStyle = "#334155";
          ctx.fillText(lane.label, left + 6, top + 13);
          ctx.font = "11px system-ui, sans-serif";
        }
        if (li === lanes.length - 1) {
          ctx.textAlign = "center";
          ctx.fillStyle = "#94a3b8";
          for (let s = Math.ceil(tStart / tickEvery) * tickEvery; s <= tEnd; s += tickEvery) {
            if (s >= 0) ctx.fillText(`${s.toFixed(0)} s`, x(s), bottom + 12);
          }
        }
        lane.series.forEach((s, si) => {
          ctx.strokeStyle = SERIES_COLORS[si % SERIES_COLORS.length];
          ctx.lineWidth = 1.6;
          ctx.beginPath();
          let pen = false;
          for (const [t, v] of this.samples) {
            const yv = s.pick(v);
            if (typeof yv !== "number" || !Number.isFinite(yv)) { pen = false; continue; }
            if (pen) ctx.lineTo(x(t), y(yv)); else ctx.moveTo(x(t), y(yv));
            pen = true;
          }
          ctx.stroke();
        });
      });
      const series = lanes[0].series;
      const legendKey = series.map((s) => s.label).join("|");
      if (series.length > 1 && this.legend.dataset.key !== legendKey) {
        this.legend.dataset.key = legendKey;
        this.legend.replaceChildren(...series.map((s, i) => {
          const swatch = el("i");  // CSSOM, not a style attribute (the page's CSP)
          swatch.style.background = SERIES_COLORS[i % SERIES_COLORS.length];
          return el("span", {class: "legend-item"}, swatch, s.label);
        }));
      }
    }
  }

  function addScope(signal) {
    if (watch.scopes.some((s) => s.signal === signal)) return;
    const scope = new Scope(signal);
    watch.scopes.push(scope);
    $("#scopes").append(scope.node);
    if (watch.started) connectWatch();
  }

  function removeScope(scope) {
    watch.scopes = watch.scopes.filter((s) => s !== scope);
    scope.node.remove();
    connectWatch();
  }

  function watchedNames() {
    return [...new Set([...watch.readouts, ...watch.scopes.map((s) => s.signal)])];
  }

  function connectWatch() {
    const names = watchedNames();
    if (watch.socket && sameValue(names, watch.names) && watch.socket.readyState <= 1) return;
    if (watch.socket) { watch.socket.onclose = null; watch.socket.close(); watch.socket = null; }
    watch.names = names;
    if (!names.length) return;
    const scheme = location.protocol === "https:" ? "wss:" : "ws:";
    const url = withToken(`${scheme}//${location.host}/api/watch?signals=` +
                          names.map(encodeURIComponent).join(",") + `&rate_hz=${WATCH_HZ}`);
    const socket = new WebSocket(url);
    watch.socket = socket;
    const dot = $("#watch-status");
    socket.onopen = () => { watch.retry = 500; dot.className = "live-dot live"; dot.title = "signal stream: live"; };
    socket.onmessage = (event) => {
      let msg;
      try { msg = JSON.parse(event.data); } catch (exc) { return; }
      if (msg.error) { banner(`watch: ${msg.error}`); return; }
      $("#watch-tick").textContent = `tick ${msg.tick} · t = ${fmt(msg.t, 4)} s`;
      for (const [name, value] of Object.entries(msg.values || {})) {
        const tile = document.getElementById("signal-" + slug(name));
        if (tile) tile.textContent = fmt(value, 4);
        for (const scope of watch.scopes) if (scope.signal === name) scope.push(msg.t, value);
      }
    };
    socket.onclose = () => {
      if (watch.socket !== socket) return;
      dot.className = "live-dot lost";
      dot.title = "signal stream: reconnecting";
      watch.socket = null;
      setTimeout(connectWatch, watch.retry);
      watch.retry = Math.min(watch.retry * 2, 5000);
    };
  }

  function drawScopes() {
    for (const scope of watch.scopes) scope.draw();
    requestAnimationFrame(drawScopes);
  }

  // -- preview ------------------------------------------------------------------------
  function startPreview(signal) {
    const img = $("#preview");
    const placeholder = $("#preview-placeholder");
    if (!signal) { img.removeAttribute("src"); placeholder.classList.remove("hidden"); return; }
    img.onerror = () => {
      placeholder.classList.remove("hidden");
      setTimeout(() => { if ($("#preview-signal").value === signal) startPreview(signal); }, 3000);
    };
    img.onload = () => placeholder.classList.add("hidden");
    img.src = withToken(`/api/preview?signal=${encodeURIComponent(signal)}&fps=10`);
  }

  function rateName(r) {
    if (r === null || typeof r !== "object") return typeof r === "number" ? `${fmt(r)} s` : String(r);
    if (r.name) return r.name;
    return `${fmt(r.period)} s` + (r.offset ? ` + ${fmt(r.offset)} s` : "");
  }

  // -- stats and run control ----------------------------------------------------------
  function showRunState(runState) {
    state.runState = runState;
    const pill = $("#run-state");
    pill.textContent = runState || "?";
    pill.className = "pill " + (runState || "");
    $("#btn-pause").disabled = runState !== "running";
    $("#btn-resume").disabled = runState !== "paused";
    $("#btn-step").disabled = runState !== "paused";  // a single step, from a pause
    $("#btn-stop").disabled = runState === "stopped";
  }

  async function pollStats() {
    try {
      const s = await api("/api/stats");
      banner("");
      showRunState(s.state);
      $("#stat-tick").textContent = s.tick;
      $("#stat-time").textContent = fmt(s.time, 5) + " s";
      $("#stat-fps").textContent = s.fps === null || s.fps === undefined ? "–" : s.fps.toFixed(1);
      $("#stat-version").textContent = s.version;
      const body = $("#stats-table tbody");
      body.replaceChildren(...(s.rates || []).map((r) => el("tr", {class: r.overruns ? "overrun" : ""},
        el("td", {text: rateName(r)}),
        el("td", {text: r.median_ms === null || r.median_ms === undefined ? "–" : `${r.median_ms.toFixed(2)} ms`}),
        el("td", {text: r.p99_ms === null || r.p99_ms === undefined ? "–" : `${r.p99_ms.toFixed(2)} ms`}),
        el("td", {class: "num-cell", text: r.overruns ?? "–"}))));
      showDevices(s.devices || {});
      const undone = s.rolled_back || [];
      if (undone.length) {  // a committed change made a block fail: its values were put back
        const [version, message] = undone[undone.length - 1];
        if (state.rolledBack !== version) {
          state.rolledBack = version;
          state.rolledBackUntil = Date.now() + 15000;  // shown for a while, then cleared
          refreshValues();
        }
        if (Date.now() < state.rolledBackUntil)
          banner(`Change v${version} was undone (the run goes on with the values before it): ${message}`);
      }
      if (state.version !== null && s.version !== state.version && !outbox.pending.size && !outbox.inFlight) {
        state.version = s.version;
        refreshValues();  // someone else (the CLI, another page) changed parameters
      }
      if (s.state === "stopped") {
        banner("The run has ended. Start it again with `servolink run GRAPH --tune …`.");
        return;  // nothing more will change
      }
    } catch (exc) {
      banner(exc.status === 401 ? "The server wants a token: open the address it printed (…/?token=…)."
                                : `Lost the server: ${exc.message}`);
    }
    setTimeout(pollStats, STATS_MS);
  }

  // Cameras and serial links: up or down, and their counters (frames, losses, faults ...).
  function showDevices(devices) {
    const paths = Object.keys(devices);
    const table = $("#devices-table");
    table.hidden = paths.length === 0;
    table.querySelector("tbody").replaceChildren(...paths.map((path) => {
      const d = devices[path];
      const up = d.connected !== undefined ? d.connected : d.state === "up";
      const counters = Object.entries(d)
        .filter(([k, v]) => !["connected", "state", "url"].includes(k) && v !== null && v !== "")
        .map(([k, v]) => `${k} ${typeof v === "number" && !Number.isInteger(v) ? v.toFixed(2) : v}`);
      return el("tr", {class: up ? "" : "overrun"},
        el("td", {text: path}),
        el("td", {class: "num-cell", text: up ? "up" : (d.state || "down")}),
        el("td", {text: counters.join(", ")}));
    }));
  }

  let stopArmed = null;
  async function runAction(action, button) {
    if (action === "stop" && !stopArmed) {
      button.textContent = "Really stop?";
      button.classList.add("armed");
      stopArmed = setTimeout(() => { stopArmed = null; button.textContent = "■ Stop"; button.classList.remove("armed"); }, 3000);
      return;
    }
    if (stopArmed) { clearTimeout(stopArmed); stopArmed = null; button.textContent = "■ Stop"; button.classList.remove("armed"); }
    try {
      const reply = await api("/api/run", {action});
      showRunState(reply.state);
      $("#stat-tick").textContent = reply.tick;
    } catch (exc) {
      banner(`${action}: ${exc.message}${exc.hint ? " — " + exc.hint : ""}`);
    }
  }

  async function save() {
    const out = $("#save-result");
    const button = $("#btn-save");
    button.disabled = true;
    out.className = "save-result";
    out.textContent = "saving…";
    try {
      const r = await api("/api/save", {});
      const changed = r.changed;
      const list = Array.isArray(changed) ? changed : changed && typeof changed === "object" ? Object.keys(changed) : null;
      const count = list ? list.length : typeof changed === "number" ? changed : null;
      const what = count === 0 ? "no values changed" : count === null ? "saved"
        : `${count} value${count === 1 ? "" : "s"} written${list ? ": " + list.join(", ") : ""}`;
      out.replaceChildren(el("strong", {text: `Saved to ${r.file}`}), ` — ${what}`,
                          r.backup ? el("span", {class: "muted"}, ` (previous file kept as ${r.backup})`) : "");
      out.classList.add("ok");
    } catch (exc) {
      out.replaceChildren(el("strong", {text: "Not saved: "}), exc.message, exc.hint ? ` — ${exc.hint}` : "");
      out.classList.add("error");
    } finally {
      button.disabled = false;
    }
  }

  // -- start --------------------------------------------------------------------------
  async function start() {
    let model;
    try {
      model = await api("/api/model");
    } catch (exc) {
      $("#model-name").textContent = "not connected";
      banner(exc.status === 401 ? "The server wants a token: open the address it printed (…/?token=…)."
                                : `Cannot read the model: ${exc.message}`);
      setTimeout(start, 2000);
      return;
    }
    banner("");
    state.model = model;
    state.version = model.version;
    document.title = `${model.name} · servolink tuning`;
    $("#model-name").textContent = model.name;
    $("#footer").textContent = `${model.file} · base period ${fmt(model.base_period)} s · rates ${(model.rates || []).map(rateName).join(", ")}`;
    showRunState(model.state);
    for (const block of model.blocks) {
      for (const p of block.params) {
        state.schema.set(p.full_name, {param: p, block});
        if (p.tunable) state.values.set(p.full_name, p.value);
      }
    }
    for (const w of model.workspace) {
      state.values.set(w.name, w.value);
      for (const target of w.used_by || []) {
        if (!state.usedBy.has(target)) state.usedBy.set(target, []);
        state.usedBy.get(target).push(w.name);
      }
    }
    buildParams();

    // preview: the image signals, overlay.image first
    const images = model.signals.filter((s) => s.kind === "image").map((s) => s.name);
    images.sort((a, b) => (b === "overlay.image") - (a === "overlay.image"));
    const previewSel = $("#preview-signal");
    previewSel.replaceChildren(...images.map((n) => el("option", {value: n, text: n})));
    previewSel.onchange = () => startPreview(previewSel.value);
    startPreview(images[0]);

    // readouts: the scalar signals; scopes: the object count and the XYZ if present
    const numeric = model.signals.filter((s) => NUMERIC_KINDS.has(s.kind));
    watch.readouts = numeric.filter((s) => s.kind === "scalar").map((s) => s.name).slice(0, 12);
    $("#readouts").replaceChildren(...watch.readouts.map(readoutTile));
    const scopeSel = $("#scope-add");
    scopeSel.replaceChildren(el("option", {value: "", text: "a numeric signal…"}),
                             ...numeric.map((s) => el("option", {value: s.name, text: `${s.name} (${s.kind})`})));
    scopeSel.onchange = () => { if (scopeSel.value) addScope(scopeSel.value); scopeSel.value = ""; };
    const names = new Set(numeric.map((s) => s.name));
    const defaults = ["localize.count", "localize.xyz"].filter((n) => names.has(n));
    if (!defaults.length && watch.readouts.length) defaults.push(watch.readouts[0]);
    defaults.forEach(addScope);
    watch.started = true;
    connectWatch();
    requestAnimationFrame(drawScopes);
    pollStats();
  }

  document.addEventListener("DOMContentLoaded", () => {
    for (const button of document.querySelectorAll("[data-action]")) {
      button.addEventListener("click", () => runAction(button.dataset.action, button));
    }
    $("#btn-save").addEventListener("click", save);
    $("#param-filter").addEventListener("input", applyFilter);
    $("#link-instances").addEventListener("change", () => { if (state.model) { buildParams(); refreshValues(); } });
    start();
  });
})();
