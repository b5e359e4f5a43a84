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
  // the run's secret: a new run (the server restarted) has a new one, read again from "/"
  let SECRET = (document.querySelector('meta[name="servolink-secret"]') || {}).content || "";
  const DEBOUNCE_MS = 120;
  const STATS_MS = 1000;
  const WATCH_HZ = 10;
  const SCOPE_SECONDS = 20;  // the scopes' window when live
  const KEEP_SECONDS = 120;  // what a scope keeps to pan back over
  const MAX_SAMPLES = 6000;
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
    if (typeof value === "object") {  // a mapping (ports, a chart's states ...): as YAML flow
      return "{" + Object.entries(value).map(([k, v]) => `${k}: ${fmt(v, digits)}`).join(", ") + "}";
    }
    return String(value);
  }

  // A number typed into a field: the number, or an Error saying what is wrong with it.
  function parseNumber(text, spec, what) {
    const t = String(text).trim();
    if (t === "") return new Error(`${what} is empty`);
    if (!/^[-+]?(\d+\.?\d*|\.\d+)(e[-+]?\d+)?$/i.test(t)) return new Error(`${what}: "${t}" is not a number`);
    const v = Number(t);
    if ((spec.integer || spec.kind === "int") && !Number.isInteger(v))
      return new Error(`${what}: ${t} is not a whole number`);
    return v;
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
    version: null,        // the highest parameter version this page knows of
    runState: null,
    staged: null,         // {version, names}: sent, not yet in force
    ended: false,         // the run was seen stopped: a silent server is the end, not a loss
    away: false,          // the last stats poll had no answer
    signalInfo: new Map(),  // signal -> {name, kind, rate, units}
    numericSignals: [],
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

  // A text field with a decimal keyboard, not type=number: a browser empties a number
  // field that holds "abc", so the page could not say what was wrong with it.
  function numberInput(spec, label) {
    return el("input", {
      type: "text", inputmode: "decimal", class: "num", "aria-label": label, spellcheck: "false",
      autocomplete: "off", placeholder: spec.kind === "float" ? "none" : "",
    });
  }

  // The bounds a slider spans, written at its ends (declared, or made up around the value).
  function scaleLabels(spec, lo, hi) {
    const open = (b) => b === null || b === undefined;
    const label = (text, declared, cls) => el("span", {class: cls + (declared ? "" : " open"),
      title: declared ? "declared bound" : "no declared bound: the scale follows the value", text});
    return el("div", {class: "scale"}, label(fmt(lo), !open(spec.min), "scale-lo"),
              label(fmt(hi), !open(spec.max), "scale-hi"));
  }

  // A single slider with its number field.
  function sliderControl(spec, send) {
    const [lo, hi] = [spec.min, spec.max];
    const step = stepFor(spec, lo, hi);
    const range = el("input", {type: "range", class: "slider", min: lo, max: hi, step,
                               "aria-label": spec.label});
    const num = numberInput(spec, spec.label + " value");
    range.addEventListener("input", () => { num.value = range.value; send(Number(range.value)); });
    num.addEventListener("change", () => {
      const v = parseNumber(num.value, spec, spec.label);
      if (v instanceof Error) { refuseHere(spec.names, v.message, spec.accepted); return; }
      range.value = v;
      send(v);
    });
    return {
      node: el("div", {class: "slider-row"},
               el("div", {class: "slider-box"}, range, scaleLabels(spec, lo, hi)), num),
      set(v) { range.value = v ?? lo; num.value = v ?? ""; },
    };
  }

  // A two-ended range slider [lo, hi], with two number fields. `emit(pair)` sends.
  function rangeWidget(spec, value, emit, label) {
    // the scale: the declared bounds (or a made-up span around the first value), widened
    // only to hold a value in force (set), never to what was typed (it may be refused)
    const [baseMin, baseMax] = boundsFor(spec, value);
    let [min, max] = [baseMin, baseMax];
    const step = stepFor(spec, min, max);
    const track = el("div", {class: "track"});
    const grad = gradientFor(spec);
    if (grad) { track.style.background = grad; track.classList.add("gradient"); }
    const fill = el("div", {class: "fill"});
    const loR = el("input", {type: "range", class: "lo", min, max, step,
                             "aria-label": `${label} lower bound`});
    const hiR = el("input", {type: "range", class: "hi", min, max, step,
                             "aria-label": `${label} upper bound`});
    const loN = numberInput(spec, `${label} lower bound value`);
    const hiN = numberInput(spec, `${label} upper bound value`);
    loN.classList.add("lo");
    hiN.classList.add("hi");
    const scale = scaleLabels(spec, min, max);
    const slider = el("div", {class: "range2"}, track, fill, loR, hiR);
    let current = value.slice();

    function rescale(pair) {  // the base scale, widened to hold the pair in force
      min = Math.min(baseMin, ...pair);
      max = Math.max(baseMax, ...pair);
      loR.min = hiR.min = min;
      loR.max = hiR.max = max;
      $(".scale-lo", scale).textContent = fmt(min);
      $(".scale-hi", scale).textContent = fmt(max);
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
      const lo = parseNumber(loN.value, spec, `${label}: the lower bound`);
      const hi = parseNumber(hiN.value, spec, `${label}: the upper bound`);
      const wrong = [lo, hi].filter((v) => v instanceof Error);
      if (wrong.length) {  // nothing is sent while either end is not a number
        refuseHere(spec.names, wrong.map((e) => e.message).join("; "), spec.accepted);
        return;
      }
      current = [lo, hi];
      show();
      emit(current.slice());
    }
    loR.addEventListener("input", () => fromSlider(0));
    hiR.addEventListener("input", () => fromSlider(1));
    loN.addEventListener("change", fromNumber);
    hiN.addEventListener("change", fromNumber);
    show();
    return {
      node: el("div", {class: "range-row"}, loN, el("div", {class: "slider-box"}, slider, scale), hiN),
      set(v) {
        if (!isPair(v)) return;
        current = v.slice(); rescale(v); show();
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
    const num = numberInput(spec, spec.label);
    num.addEventListener("change", () => {
      const v = parseNumber(num.value, spec, spec.label);
      if (v instanceof Error) { refuseHere(spec.names, v.message, spec.accepted); return; }
      send(v);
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
        const num = numberInput(spec, `${spec.label}[${i}]`);
        num.value = x ?? "";
        num.addEventListener("change", () => {
          const v = parseNumber(num.value, spec, `${spec.label}[${i}]`);
          if (v instanceof Error) { refuseHere(spec.names, v.message, spec.accepted); return; }
          value = value.map((y, j) => (j === i ? v : y));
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
        refuseHere(spec.names, `not valid JSON: ${exc.message}`, "for example [1, 2] or \"text\"");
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

  // The status line under Parameters: one message, of one kind (ok, staged, error).
  function setAck(text, kind, title) {
    const ack = $("#last-ack");
    ack.textContent = text;
    ack.title = title || "";
    ack.className = "ack" + (kind ? " " + kind : "");
    if (kind === "ok") flash(ack);
  }

  // A value the page will not send (not a number, an empty end of a pair): said at the
  // field and in the status line; the value in force is unchanged.
  function refuseHere(names, message, hint) {
    clearAllErrors();
    showError(names, message, hint ? `accepted: ${hint}` : null);
    setAck(`not sent: ${message}`, "error");
  }

  async function flush() {
    if (outbox.inFlight || outbox.pending.size === 0) return;
    const changes = Object.fromEntries(outbox.pending);
    outbox.pending.clear();
    outbox.inFlight = true;
    const names = Object.keys(changes);
    clearAllErrors();  // an old error never stays beside a new result
    try {
      const reply = await api("/api/params", {set: changes});
      const what = names.length === 1 ? names[0] : `${names.length} parameters`;
      const staged = reply.tick === null || reply.tick === undefined;
      state.staged = staged ? {version: reply.version, names} : null;
      if (staged) {
        setAck(`staged as v${reply.version}: applies at the next ${reply.state === "paused" ? "step" : "tick"}`,
               "staged", `${what}, parameter version ${reply.version}`);
      } else {
        setAck(`applied at tick ${reply.tick}`, "ok", `${what}, parameter version ${reply.version}`);
      }
      $("#last-ack").dataset.tick = reply.tick ?? "";
      state.version = Math.max(state.version ?? 0, reply.version);
      $("#stat-version").textContent = reply.version;
      for (const [name, value] of Object.entries(reply.values || changes)) {
        state.values.set(name, value);
        if (!outbox.pending.has(name)) {
          updateControls(name, value, false);
          markRow(name, staged ? "pending" : "applied");
        }
      }
    } catch (exc) {
      const offender = exc.name_ && names.includes(exc.name_) ? [exc.name_] : names;
      showError(offender, exc.message, exc.hint);
      setAck(`refused (${exc.status || "no answer"}): nothing changed`, "error");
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

  function clearAllErrors() {
    for (const row of document.querySelectorAll("#params .param.refused, #params .param-error:not(.hidden)")) {
      const box = row.classList.contains("param") ? $(".param-error", row) : row;
      box.classList.add("hidden");
      box.replaceChildren();
      (box.closest(".param") || row).classList.remove("refused");
    }
  }

  // A staged change (sent while paused, or not applied within the reply's wait) is in
  // force once the run's parameter version reaches it.
  function checkStaged(inForce, tick) {
    if (!state.staged || inForce < state.staged.version) return;
    const {version, names} = state.staged;
    state.staged = null;
    setAck(`applied (v${version} in force at tick ${tick})`, "ok");
    names.forEach((n) => markRow(n, "applied"));
  }

  function flash(node) {
    node.classList.remove("flash");
    void node.offsetWidth;
    node.classList.add("flash");
  }

  // A value in force reaches the controls. Where the user has the keyboard in the field
  // (typing, perhaps), the field keeps what is typed and the new value is shown beside it:
  // leaving the field without a change (or Escape) takes it; Enter sends what was typed.
  function updateControls(name, value, fromServer) {
    for (const control of state.controls.get(name) || []) {
      const focused = control.node.contains(document.activeElement) &&
        document.activeElement.type !== "range";
      if (fromServer && focused) {
        const note = $(".remote-note", control.row);
        if (!sameValue(value, control.shown)) {
          note.textContent = `changed elsewhere to ${fmt(value)}: leave the field (or Esc) to take it, Enter keeps yours`;
          note.classList.remove("hidden");
          control.remote = value;
        }
        continue;
      }
      control.remote = undefined;
      $(".remote-note", control.row)?.classList.add("hidden");
      control.shown = value;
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
      // the value in force again (a field left after the page set it: the browser's change
      // event) is no change; sent anyway it would undo a newer change from elsewhere
      if (sameValue(value, control.shown) && !outbox.inFlight &&
          !spec.names.some((n) => outbox.pending.has(n))) return;
      for (const n of spec.names) state.values.set(n, value);
      queue(spec.names, value);
    });
    control.set(spec.value);
    control.shown = spec.value;
    control.row = row;
    const takeRemote = () => {
      if (control.remote === undefined) return;
      const value = control.remote;
      control.remote = undefined;
      $(".remote-note", row).classList.add("hidden");
      // what the user typed and sent is the newest change: it wins
      if (spec.names.some((n) => outbox.pending.has(n)) || outbox.inFlight) return;
      control.shown = value;
      control.set(value);
    };
    row.addEventListener("focusout", (event) => {
      if (!row.contains(event.relatedTarget)) setTimeout(takeRemote, 0);  // after its change event
    });
    row.addEventListener("keydown", (event) => { if (event.key === "Escape") takeRemote(); });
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
    row.append(head, control.node, el("div", {class: "remote-note hidden", role: "status"}),
               el("div", {class: "param-error hidden", role: "alert"}));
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
      if (!block.params.length) continue;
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
      if (fixed.length) {  // set in the graph file or with --set before a run
        section.append(el("div", {class: "fixed muted small", title: "fixed while the run goes on"}, "fixed: ",
          fixed.map((p) => {
            const text = p.omitted ? "(too big to show)" : fmt(p.value);
            return el("span", {class: "fixed-item", title: [p.doc, text].filter(Boolean).join(": ")},
                      `${p.name} = `, el("span", {class: "fixed-value", text}));
          })));
      }
      root.append(section);
    }
    applyFilter();
  }

  function applyFilter() {
    const q = $("#param-filter").value.trim().toLowerCase();
    for (const group of document.querySelectorAll("#params .group")) {
      let shown = 0;
      const rows = group.querySelectorAll(".param");
      if (!rows.length) {  // a block with fixed parameters only: found by its name
        const match = !q || (group.dataset.block || "").toLowerCase().includes(q);
        group.classList.toggle("hidden", !match);
        continue;
      }
      for (const row of rows) {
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
    const units = state.signalInfo.get(name)?.units;
    const value = el("span", {class: "readout-value", id: "signal-" + slug(name), text: "–"});
    return el("div", {class: "readout", title: name},
              el("span", {class: "readout-name", text: name + (units ? ` (${units})` : "")}), value);
  }

  const unitsOf = (signal) => (state.signalInfo.get(signal) || {}).units || "";
  const isRows = (v) => Array.isArray(v) && v.length > 0 && Array.isArray(v[0]);
  const csvCell = (v) => (typeof v === "boolean" ? String(+v) : typeof v === "number" ? String(v)
    : v === null || v === undefined ? "" : `"${JSON.stringify(v).replace(/"/g, '""')}"`);

  function download(name, blob) {
    const a = el("a", {href: URL.createObjectURL(blob), download: name});
    document.body.append(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(a.href), 10000);
  }

  // One scope: one or more signals against model time, drawn as steps (every servolink
  // signal is discrete: it holds its value between two hits of its block). Live, the
  // window follows the run; frozen (the button, a drag, a trigger) it stays put while
  // the samples keep coming. Wheel or -/+ zoom the time axis, a drag pans it, the
  // pointer reads the values held at a time; CSV and PNG export what is shown.
  class Scope {
    constructor(signal) {
      this.signals = [signal];  // the first one is the trigger's source
      this.data = new Map([[signal, []]]);  // signal -> [[t, value]]
      this.span = SCOPE_SECONDS;
      this.frozenEnd = null;  // the window's right edge when frozen (null: live)
      this.trigger = {mode: "off", level: 0, armed: false, at: null};
      this.cursorX = null;
      const button = (text, title, onclick, cls) => el("button", {type: "button", class: "tool " + (cls || ""), title,
                                                                    "aria-label": title, text, onclick});
      this.freezeButton = button("❚❚ Freeze", "freeze the display (the run goes on)", () => this.toggleFreeze(), "freeze");
      this.addSelect = el("select", {class: "scope-add-signal", "aria-label": `add a signal to the scope of ${signal}`});
      this.addSelect.onchange = () => { if (this.addSelect.value) this.addSignal(this.addSelect.value); this.addSelect.value = ""; };
      this.triggerMode = el("select", {class: "trigger-mode", "aria-label": "trigger"},
                            ["off", "rising", "falling"].map((m) => el("option", {value: m, text: m === "off" ? "trigger off" : m})));
      this.triggerLevel = el("input", {type: "text", inputmode: "decimal", class: "num trigger-level",
                                       "aria-label": "trigger level", value: "0"});
      this.armButton = button("Arm", "capture once when the first signal crosses the level", () => this.arm(), "arm");
      this.status = el("span", {class: "scope-status muted small"});
      this.cursorText = el("div", {class: "scope-cursor hidden"});
      this.canvas = el("canvas", {class: "scope-canvas", "aria-label": `scope of ${signal}`});
      this.valueText = el("span", {class: "scope-value", text: "–"});
      this.legend = el("div", {class: "scope-legend"});
      this.nameText = el("span", {class: "scope-name"});
      const close = el("button", {type: "button", class: "icon", title: "remove this scope",
                                  "aria-label": `remove scope ${signal}`, text: "×",
                                  onclick: () => removeScope(this)});
      this.node = el("div", {class: "scope", "data-signal": signal},
                     el("div", {class: "scope-head"}, this.nameText, this.valueText, close),
                     el("div", {class: "scope-tools"}, this.freezeButton,
                        button("−", "zoom out (longer window)", () => this.zoom(1.5), "zoom-out"),
                        button("+", "zoom in (shorter window)", () => this.zoom(1 / 1.5), "zoom-in"),
                        this.addSelect, this.triggerMode, this.triggerLevel, this.armButton,
                        button("CSV", "download what is shown as CSV", () => this.exportCsv(), "csv"),
                        button("PNG", "download what is shown as PNG", () => this.exportPng(), "png"),
                        this.status),
                     this.canvas, this.cursorText, this.legend);
      this.fillAddSelect();
      this.showName();
      this.listen();
      this.dirty = true;
    }
    showName() {
      this.nameText.replaceChildren(...this.signals.map((n, i) => el("span", {class: "scope-signal"},
        i ? " + " : "", n, unitsOf(n) ? el("span", {class: "units", text: ` [${unitsOf(n)}]`}) : null)));
      this.node.dataset.signals = this.signals.join(" ");
    }
    fillAddSelect() {
      this.addSelect.replaceChildren(el("option", {value: "", text: "+ signal…"}),
        ...state.numericSignals.filter((n) => !this.signals.includes(n))
          .map((n) => el("option", {value: n, text: n})));
    }
    addSignal(name) {
      if (this.signals.includes(name)) return;
      this.signals.push(name);
      this.data.set(name, []);
      this.fillAddSelect();
      this.showName();
      this.legend.dataset.key = "";
      this.dirty = true;
      connectWatch();
    }
    clear() {  // a new run: its times start again at 0
      for (const name of this.signals) this.data.set(name, []);
      this.frozenEnd = null;
      this.trigger.armed = false;
      this.trigger.at = null;
      this.showFrozen();
      this.status.textContent = "";
      this.dirty = true;
    }
    latest() {
      let t = -Infinity;
      for (const rows of this.data.values()) if (rows.length) t = Math.max(t, rows[rows.length - 1][0]);
      return t === -Infinity ? 0 : t;
    }
    first() {
      let t = Infinity;
      for (const rows of this.data.values()) if (rows.length) t = Math.min(t, rows[0][0]);
      return t === Infinity ? 0 : t;
    }
    window() {  // [start, end] of model time shown
      if (this.frozenEnd !== null) return [this.frozenEnd - this.span, this.frozenEnd];
      const end = this.latest();
      // live: fills from the left until it spans the window, then scrolls
      return [Math.max(end - this.span, Math.min(this.first(), end - Math.min(this.span, 5))), end];
    }
    push(signal, t, value) {
      const rows = this.data.get(signal);
      if (!rows) return;
      const before = rows.length ? rows[rows.length - 1][1] : undefined;
      rows.push([t, value]);
      const cut = t - KEEP_SECONDS;
      while (rows.length && rows[0][0] < cut) rows.shift();
      if (rows.length > MAX_SAMPLES) rows.splice(0, rows.length - MAX_SAMPLES);
      if (signal === this.signals[0]) {
        this.valueText.textContent = fmt(value, 3) + (unitsOf(signal) ? " " + unitsOf(signal) : "");
        this.checkTrigger(before, value, t);
      }
      if (this.frozenEnd === null) this.dirty = true;
    }
    // -- freeze, zoom, pan ------------------------------------------------------------
    freeze(end) {
      if (this.frozenEnd === null) {  // the window as it is shown (it may still be filling)
        const [start, shownEnd] = this.window();
        this.span = Math.max(shownEnd - start, 0.2);
      }
      this.frozenEnd = end;
      this.showFrozen();
      this.dirty = true;
    }
    resume() {
      this.frozenEnd = null;
      this.trigger.at = null;
      this.status.textContent = "";
      this.showFrozen();
      this.dirty = true;
    }
    toggleFreeze() { if (this.frozenEnd === null) this.freeze(this.latest()); else this.resume(); }
    showFrozen() {
      const frozen = this.frozenEnd !== null;
      this.freezeButton.textContent = frozen ? "▶ Live" : "❚❚ Freeze";
      this.freezeButton.title = frozen ? "follow the run again" : "freeze the display (the run goes on)";
      this.node.classList.toggle("frozen", frozen);
    }
    zoom(factor, aboutT) {
      const [start, end] = this.window();
      if (this.frozenEnd === null) this.span = Math.max(end - start, 0.2);  // from what is shown
      const span = Math.min(KEEP_SECONDS, Math.max(0.2, this.span * factor));
      if (this.frozenEnd !== null) {  // keep the time under the pointer (or the middle) in place
        const pivot = aboutT ?? (start + end) / 2;
        this.frozenEnd = pivot + (end - pivot) * (span / this.span);
      }
      this.span = span;
      this.dirty = true;
    }
    plotWidth() { return (this.canvas.clientWidth || 400) - 46 - 8; }
    timeAt(x) { const [start, end] = this.window(); return start + ((x - 46) / this.plotWidth()) * (end - start); }
    listen() {
      const canvas = this.canvas;
      canvas.addEventListener("wheel", (event) => {
        event.preventDefault();
        const x = event.offsetX;
        this.zoom(event.deltaY > 0 ? 1.25 : 0.8, this.timeAt(x));
      }, {passive: false});
      let drag = null;
      canvas.addEventListener("pointerdown", (event) => {
        const [start, end] = this.window();
        drag = {x: event.clientX, end, span: end - start};
        canvas.setPointerCapture(event.pointerId);
      });
      canvas.addEventListener("pointermove", (event) => {
        if (drag && Math.abs(event.clientX - drag.x) > 3) {  // a pan: the display freezes
          this.freeze(drag.end - ((event.clientX - drag.x) / this.plotWidth()) * drag.span);
        }
        this.cursorX = event.offsetX;
        this.dirty = true;
      });
      canvas.addEventListener("pointerup", () => { drag = null; });
      canvas.addEventListener("pointerleave", () => { if (!drag) { this.cursorX = null; this.dirty = true; } });
    }
    // -- trigger: one capture when the first signal crosses the level ------------------
    arm() {
      const level = parseNumber(this.triggerLevel.value, {}, "trigger level");
      if (level instanceof Error) { this.status.textContent = level.message; return; }
      if (this.triggerMode.value === "off") this.triggerMode.value = "rising";
      this.trigger = {mode: this.triggerMode.value, level, armed: true, at: null};
      if (this.frozenEnd !== null) this.resume();
      this.status.textContent = `armed: ${this.trigger.mode} through ${fmt(level)}`;
      this.node.classList.add("armed");
    }
    checkTrigger(before, value, t) {
      const tr = this.trigger;
      const scalar = (v) => (typeof v === "boolean" ? +v : Array.isArray(v) ? v[0] : v);
      if (tr.armed) {
        const a = scalar(before), b = scalar(value);
        const rising = typeof a === "number" && typeof b === "number" && a < tr.level && b >= tr.level;
        const falling = typeof a === "number" && typeof b === "number" && a > tr.level && b <= tr.level;
        if ((tr.mode === "rising" && rising) || (tr.mode === "falling" && falling)) {
          tr.armed = false;
          tr.at = t;  // the crossing: the first sample past the level (a step)
          this.status.textContent = `triggered at t = ${fmt(t, 6)} s, capturing…`;
          this.node.classList.remove("armed");
          this.node.dataset.triggeredAt = String(t);
        }
      }
      if (tr.at !== null && this.frozenEnd === null && t >= tr.at + 0.75 * this.span) {
        // a quarter of the window before the crossing, the rest after
        this.frozenEnd = tr.at + 0.75 * this.span;
        this.showFrozen();
        this.dirty = true;
        this.status.textContent = `captured: ${tr.mode} through ${fmt(tr.level)} at t = ${fmt(tr.at, 6)} s`;
        this.node.dataset.captured = String(tr.at);
      }
    }
    // -- what is shown ----------------------------------------------------------------
    lanes() {
      const main = {label: "", series: []};
      const lanes = [];
      this.signals.forEach((signal) => {
        const rows = this.data.get(signal);
        const last = rows.length ? rows[rows.length - 1][1] : null;
        const units = unitsOf(signal);
        const longest = Math.min(10, Math.max(0, ...rows.map(([, v]) => (Array.isArray(v) ? v.length : 0))));
        if (isRows(last)) {
          const cols = last[0].length;
          const names = cols === 3 ? ["X", "Y", "Z"] : [...Array(cols).keys()].map((c) => `col ${c}`);
          names.forEach((name, c) => lanes.push({label: `${signal} ${name}` + (units ? ` [${units}]` : ""),
            series: [...Array(longest).keys()].map((r) => ({signal, units, label: `${signal}#${r} ${name}`,
              pick: (v) => (Array.isArray(v) && v[r] ? v[r][c] : null)}))}));
        } else if (Array.isArray(last)) {
          for (let i = 0; i < longest; i++) main.series.push({signal, units, label: `${signal}[${i}]`,
            pick: (v) => (Array.isArray(v) ? v[i] ?? null : null)});
        } else {
          main.series.push({signal, units, label: signal, pick: (v) => (typeof v === "boolean" ? +v : v)});
        }
      });
      if (main.series.length) {
        const units = [...new Set(main.series.map((s) => s.units).filter(Boolean))];
        main.label = units.length ? `[${units.join(", ")}]` : "";
        lanes.unshift(main);
      }
      return lanes.length ? lanes : [main];
    }
    // the value of a series held at time t (sample and hold): the last sample at or before t
    heldAt(series, t) {
      const rows = this.data.get(series.signal);
      let found = null;
      for (const [ts, v] of rows) { if (ts > t) break; found = [ts, v]; }
      return found === null ? null : [found[0], series.pick(found[1])];
    }
    shownRows() {  // [signal, t, value] inside the window, and the sample held at its start
      const [start, end] = this.window();
      const out = [];
      for (const signal of this.signals) {
        const rows = this.data.get(signal);
        let held = null;
        for (const [t, v] of rows) {
          if (t < start) { held = [t, v]; continue; }
          if (t > end) break;
          if (held) { out.push([signal, held[0], held[1]]); held = null; }
          out.push([signal, t, v]);
        }
        if (held) out.push([signal, held[0], held[1]]);
      }
      return out;
    }
    exportCsv() {
      const [start, end] = this.window();
      const lines = ["signal,time,value", ...this.shownRows().map(([n, t, v]) => `${n},${t},${csvCell(v)}`)];
      download(`${slug(this.signals.join("+"))}_${fmt(start)}-${fmt(end)}s.csv`,
               new Blob([lines.join("\n") + "\n"], {type: "text/csv"}));
    }
    exportPng() {
      this.dirty = true;
      this.draw(true);
      this.canvas.toBlob((blob) => download(`${slug(this.signals.join("+"))}.png`, blob), "image/png");
    }
    draw(force) {
      if (!this.dirty && !force) return;
      this.dirty = false;
      const canvas = this.canvas;
      const dpr = window.devicePixelRatio || 1;
      const width = canvas.clientWidth || 400;
      const lanes = this.lanes();
      const laneH = lanes.length > 1 ? 80 : 120;
      const height = laneH * lanes.length;
      if (canvas.width !== Math.round(width * dpr) || canvas.height !== Math.round(height * dpr)) {
        canvas.width = Math.round(width * dpr);
        canvas.height = Math.round(height * dpr);
        canvas.style.height = height + "px";
      }
      const ctx = canvas.getContext("2d");
      ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
      ctx.fillStyle = "#ffffff";  // opaque: the PNG export has a background
      ctx.fillRect(0, 0, width, height);
      ctx.font = "11px system-ui, sans-serif";
      const left = 46, right = 8;
      const [tStart, tEnd] = this.window();
      this.node.dataset.windowStart = String(tStart);  // what is shown (and exported)
      this.node.dataset.windowEnd = String(tEnd);
      this.node.dataset.samplesFrom = String(this.first());
      const span = Math.max(tEnd - tStart, 1e-9);
      const tickEvery = niceCeil(span / 5);
      const x = (t) => left + ((t - tStart) / span) * (width - left - right);
      const colorOf = new Map();
      lanes.forEach((lane, li) => {
        const top = li * laneH + 6, bottom = (li + 1) * laneH - 14;
        let lo = Infinity, hi = -Infinity;
        for (const s of lane.series) {
          for (const [t, v] of this.data.get(s.signal)) {
            if (t < tStart - span || t > tEnd) continue;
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
          const digits = tickEvery < 1 ? 1 : 0;
          for (let s = Math.ceil(tStart / tickEvery) * tickEvery; s <= tEnd; s += tickEvery) {
            if (s >= 0) ctx.fillText(`${s.toFixed(digits)} s`, x(s), bottom + 12);
          }
        }
        ctx.save();
        ctx.beginPath();
        ctx.rect(left, top, width - left - right, bottom - top);
        ctx.clip();
        lane.series.forEach((s) => {
          if (!colorOf.has(s.label)) colorOf.set(s.label, SERIES_COLORS[colorOf.size % SERIES_COLORS.length]);
          ctx.strokeStyle = colorOf.get(s.label);
          ctx.lineWidth = 1.6;
          ctx.beginPath();
          let pen = null;  // the previous point's y: a step holds it until the next sample
          for (const [t, v] of this.data.get(s.signal)) {
            const yv = s.pick(v);
            if (typeof yv !== "number" || !Number.isFinite(yv)) { pen = null; continue; }
            if (pen === null) ctx.moveTo(x(t), y(yv));
            else { ctx.lineTo(x(t), pen); ctx.lineTo(x(t), y(yv)); }
            pen = y(yv);
          }
          if (pen !== null && this.frozenEnd === null) ctx.lineTo(x(tEnd), pen);
          ctx.stroke();
        });
        ctx.restore();
        if (this.trigger.at !== null && this.trigger.at >= tStart && this.trigger.at <= tEnd && li === 0) {
          ctx.strokeStyle = "#d97706";
          ctx.setLineDash([4, 3]);
          ctx.beginPath();
          ctx.moveTo(x(this.trigger.at) + 0.5, top); ctx.lineTo(x(this.trigger.at) + 0.5, bottom);
          ctx.moveTo(left, y(this.trigger.level) + 0.5); ctx.lineTo(width - right, y(this.trigger.level) + 0.5);
          ctx.stroke();
          ctx.setLineDash([]);
        }
      });
      this.drawCursor(ctx, lanes, laneH, width, left, right, x);
      const series = lanes.flatMap((l) => l.series);
      const legendKey = series.map((s) => s.label).join("|");
      if (series.length > 1 && this.legend.dataset.key !== legendKey) {
        this.legend.dataset.key = legendKey;
        this.legend.replaceChildren(...series.map((s) => {
          const swatch = el("i");  // CSSOM, not a style attribute (the page's CSP)
          swatch.style.background = colorOf.get(s.label);
          return el("span", {class: "legend-item"}, swatch, s.label);
        }));
      }
    }
    drawCursor(ctx, lanes, laneH, width, left, right) {
      if (this.cursorX === null || this.cursorX < left || this.cursorX > width - right) {
        this.cursorText.classList.add("hidden");
        return;
      }
      const t = this.timeAt(this.cursorX);
      ctx.strokeStyle = "rgba(15, 23, 42, 0.55)";
      ctx.beginPath();
      ctx.moveTo(Math.round(this.cursorX) + 0.5, 0);
      ctx.lineTo(Math.round(this.cursorX) + 0.5, laneH * lanes.length - 14);
      ctx.stroke();
      const parts = lanes.flatMap((l) => l.series).slice(0, 6).map((s) => {
        const held = this.heldAt(s, t);
        return held === null ? `${s.label} –` : `${s.label} = ${fmt(held[1], 4)}${s.units ? " " + s.units : ""} (since ${fmt(held[0], 6)} s)`;
      });
      this.cursorText.textContent = `t = ${fmt(t, 5)} s · ` + parts.join(" · ");
      this.cursorText.dataset.t = String(t);
      this.cursorText.classList.remove("hidden");
    }
  }

  function addScope(signal) {
    if (watch.scopes.some((s) => s.signals[0] === signal)) return;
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
    return [...new Set([...watch.readouts, ...watch.scopes.flatMap((s) => s.signals)])];
  }

  function connectWatch(force) {
    const names = watchedNames();
    if (!force && watch.socket && sameValue(names, watch.names) && watch.socket.readyState <= 1) return;
    if (watch.socket) { watch.socket.onclose = null; watch.socket.close(); watch.socket = null; }
    clearTimeout(watch.timer);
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
        for (const scope of watch.scopes) scope.push(name, msg.t, value);
      }
    };
    socket.onclose = () => {
      if (watch.socket !== socket) return;
      dot.className = "live-dot lost";
      dot.title = "signal stream: reconnecting";
      watch.socket = null;
      watch.timer = setTimeout(retryWatch, watch.retry);
      watch.retry = Math.min(watch.retry * 2, 5000);
    };
  }

  // A lost signal stream asks /api/stats before it opens a new WebSocket: after a restart
  // on this address the old run's secret is refused, and a WebSocket handshake refused
  // that way is only a console error, never a status the page can read. A fetch's 403
  // says "a new run" (rejoin() then connects with its secret); a server that does not
  // answer is pollStats's to follow, which reconnects the stream when it is back.
  async function retryWatch() {
    if (state.away) return;
    try {
      await api("/api/stats");
    } catch (exc) {
      if (exc.status === 403 && /secret/.test(exc.message)) await rejoin();
      else if (!state.away) {
        watch.timer = setTimeout(retryWatch, watch.retry);
        watch.retry = Math.min(watch.retry * 2, 5000);
      }
      return;
    }
    if (!watch.socket) connectWatch();
  }

  function drawScopes() {
    for (const scope of watch.scopes) scope.draw();
    requestAnimationFrame(drawScopes);
  }

  // -- preview ------------------------------------------------------------------------
  // An MJPEG stream that the server ends (a restart, a stop) fires no error in every
  // browser: the page restarts it itself whenever it has been away from the server, and
  // retries a stream that failed.
  const preview = {signal: null, timer: null, frames: 0};

  function startPreview(signal) {
    const img = $("#preview");
    const placeholder = $("#preview-placeholder");
    clearTimeout(preview.timer);
    preview.signal = signal;
    if (!signal) { img.removeAttribute("src"); placeholder.classList.remove("hidden"); return; }
    img.onerror = () => {
      placeholder.classList.remove("hidden");
      preview.timer = setTimeout(() => { if (preview.signal === signal) startPreview(signal); }, 2000);
    };
    img.onload = () => {
      placeholder.classList.add("hidden");
      preview.frames += 1;
      img.dataset.frames = String(preview.frames);
    };
    preview.started = (preview.started || 0) + 1;  // a new address each time: a new request
    img.src = withToken(`/api/preview?signal=${encodeURIComponent(signal)}&fps=10&n=${preview.started}`);
  }

  function rateName(r) {
    if (r === null || typeof r !== "object") return typeof r === "number" ? `${fmt(r)} s` : String(r);
    if (r.name) return r.name;
    return `${fmt(r.period)} s` + (r.offset ? ` + ${fmt(r.offset)} s` : "");
  }

  // -- stats and run control ----------------------------------------------------------
  // The pill: the run's state as the server last said it, or "no server" / "ended" when
  // it does not answer; the buttons follow (nothing to pause, step or save without a run).
  function showRunState(runState) {
    state.runState = runState;
    const pill = $("#run-state");
    const labels = {offline: "no server", ended: "ended"};
    pill.textContent = labels[runState] || runState || "?";
    pill.className = "pill " + (runState || "");
    const live = runState === "running" || runState === "paused";
    $("#btn-pause").disabled = runState !== "running";
    $("#btn-resume").disabled = runState !== "paused";
    $("#btn-step").disabled = runState !== "paused";  // a single step, from a pause
    $("#btn-stop").disabled = !live;
    $("#btn-save").disabled = !live;
    $("#btn-record").disabled = !live;
    document.body.classList.toggle("run-over", !live);
    for (const input of document.querySelectorAll("#params input, #params select")) {
      if (input.id !== "param-filter") input.disabled = !live;
    }
  }

  function showStats(s) {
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
    showRecording(s.recording);
  }

  async function pollStats() {
    try {
      const s = await api("/api/stats");
      state.reached = true;
      if (state.away) {  // back after a gap: the same run (a new one has a new secret)
        state.away = false;
        startPreview(preview.signal);
        connectWatch(true);
      }
      banner("");
      showStats(s);
      checkStaged(s.version, s.tick);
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
      if (state.version !== null && s.version > state.version && !outbox.pending.size && !outbox.inFlight) {
        state.version = s.version;
        refreshValues();  // someone else (the CLI, another page) changed parameters
      }
      if (s.state === "stopped") {
        state.ended = true;
        banner("The run has ended. Start it again with `servolink run GRAPH --tune …`.");
      }
    } catch (exc) {
      if (exc.status === 403 && /secret/.test(exc.message)) {
        await rejoin();  // a new run on this address: its page secret is new
      } else if (exc.status === 401) {
        banner("The server wants a token: open the address it printed (…/?token=…).");
      } else {
        state.away = true;
        if (state.ended) {
          showRunState("ended");
          banner("The run ended (it was stopped). Start it again with `servolink run GRAPH --tune …`; this page reconnects.");
        } else {
          showRunState("offline");
          banner(`Lost the server: ${exc.message}. The page reconnects when it is back.`);
        }
        $("#stat-fps").textContent = "–";
      }
    }
    setTimeout(pollStats, STATS_MS);
  }

  // A new run answers on this address (the server restarted): read its secret from its
  // page, forget the old run's ticks, statuses and errors, and build the page for it.
  async function rejoin() {
    let text;
    try {
      const reply = await fetch(withTokenOnly("/"), {cache: "no-store"});
      text = await reply.text();
    } catch (exc) { return; }
    const found = /<meta name="servolink-secret" content="([^"]*)">/.exec(text);
    if (!found || found[1] === SECRET) return;
    SECRET = found[1];
    state.ended = false;
    state.away = false;
    state.staged = null;
    outbox.pending.clear();
    setAck("a new run: no changes sent to it yet", "");
    $("#save-result").classList.add("hidden");
    hideDiff();
    $("#record-result").classList.add("hidden");
    for (const id of ["#stat-tick", "#stat-time", "#stat-fps", "#stat-version"]) $(id).textContent = "–";
    $("#watch-tick").textContent = "";
    for (const scope of watch.scopes) scope.clear();
    banner("");
    await loadModel();
    startPreview(preview.signal);
    connectWatch(true);
  }

  function withTokenOnly(url) {
    return TOKEN ? url + (url.includes("?") ? "&" : "?") + "token=" + encodeURIComponent(TOKEN) : url;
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
      if (action === "stop" && record.active) await toggleRecord();  // keep what was recorded
      const reply = await api("/api/run", {action});
      if (reply.state === "stopped") {
        state.ended = true;
        banner("The run ended (stopped from this page). Start it again with `servolink run GRAPH --tune …`; this page reconnects.");
      }
      showRunState(reply.state);
      $("#stat-tick").textContent = reply.tick;
      try { showStats(await api("/api/stats")); } catch (exc) { /* the poll says why */ }
      checkStaged(Number($("#stat-version").textContent), reply.tick);
    } catch (exc) {
      banner(`${action}: ${exc.message}${exc.hint ? " — " + exc.hint : ""}`);
    }
  }

  // -- record: a span of the run to a --log file ---------------------------------------
  const record = {active: false};

  function showRecording(info) {
    record.active = !!info;
    const button = $("#btn-record");
    button.classList.toggle("recording", record.active);
    button.textContent = record.active ? `■ Stop recording (from tick ${info.from_tick})` : "● Record";
    $("#record-format").disabled = record.active;
  }

  async function toggleRecord() {
    const out = $("#record-result");
    out.classList.remove("hidden", "ok", "error");
    try {
      if (!record.active) {
        const format = $("#record-format").value;
        const images = format === "mcap" && preview.signal ? [preview.signal] : [];
        const r = await api("/api/record", {action: "start", format, images});
        showRecording(r);
        out.textContent = `recording from tick ${r.from_tick} (.${r.format}${images.length ? ", with " + images.join(", ") : ""})…`;
      } else {
        const r = await api("/api/record", {action: "stop"});
        showRecording(null);
        out.replaceChildren(el("strong", {text: `Recorded ticks ${r.from_tick}–${r.to_tick}`}),
                            ` (${r.signals} signals${r.images_cut ? ", images cut short" : ""}) to `,
                            el("code", {class: "record-file", text: r.file}));
        out.classList.add("ok");
      }
    } catch (exc) {
      out.replaceChildren(el("strong", {text: "Not recorded: "}), exc.message, exc.hint ? ` — ${exc.hint}` : "");
      out.classList.add("error");
    }
  }

  // -- save: the diff first, then the file --------------------------------------------
  function hideDiff() { $("#save-diff").classList.add("hidden"); }

  async function save() {
    const out = $("#save-result");
    out.className = "save-result";
    out.textContent = "comparing with the file…";
    try {
      const r = await api("/api/save", {preview: true});
      if (!r.changed.length) {
        out.textContent = `Nothing to save: ${r.file} already holds these values.`;
        hideDiff();
        return;
      }
      out.classList.add("hidden");
      $("#save-diff-title").textContent = `${r.changed.length} value${r.changed.length === 1 ? "" : "s"} to write into ${r.file}: ${r.changed.join(", ")}`;
      $("#save-diff-text").replaceChildren(...r.diff.split("\n").map((line) =>
        el("span", {class: line.startsWith("+") && !line.startsWith("+++") ? "add"
          : line.startsWith("-") && !line.startsWith("---") ? "del" : line.startsWith("@@") ? "hunk" : "", text: line + "\n"})));
      $("#save-diff").classList.remove("hidden");
    } catch (exc) {
      out.replaceChildren(el("strong", {text: "Not saved: "}), exc.message, exc.hint ? ` — ${exc.hint}` : "");
      out.classList.add("error");
    }
  }

  async function confirmSave() {
    const out = $("#save-result");
    hideDiff();
    out.className = "save-result";
    out.textContent = "saving…";
    try {
      const r = await api("/api/save", {});
      const count = r.changed.length;
      const what = count === 0 ? "no values changed"
        : `${count} value${count === 1 ? "" : "s"} written: ${r.changed.join(", ")}`;
      out.replaceChildren(el("strong", {text: `Saved to ${r.file}`}), ` — ${what}`,
                          r.backup ? el("span", {class: "muted"}, ` (previous file kept as ${r.backup})`) : "");
      out.classList.add("ok");
    } catch (exc) {
      out.replaceChildren(el("strong", {text: "Not saved: "}), exc.message, exc.hint ? ` — ${exc.hint}` : "");
      out.classList.add("error");
    }
  }

  // -- start --------------------------------------------------------------------------
  async function loadModel() {
    const model = await api("/api/model");
    state.model = model;
    state.version = model.version;
    state.schema.clear();
    state.usedBy.clear();
    state.values.clear();
    document.title = `${model.name} · servolink tuning`;
    $("#model-name").textContent = model.name;
    $("#footer").textContent = `${model.file} · base period ${fmt(model.base_period)} s · rates ${(model.rates || []).map(rateName).join(", ")}`;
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
    state.signalInfo = new Map(model.signals.map((s) => [s.name, s]));
    state.numericSignals = model.signals.filter((s) => NUMERIC_KINDS.has(s.kind)).map((s) => s.name);
    buildParams();
    showRunState(model.state);
    return model;
  }

  async function start() {
    let model;
    try {
      model = await loadModel();
    } catch (exc) {
      $("#model-name").textContent = "not connected";
      banner(exc.status === 401 ? "The server wants a token: open the address it printed (…/?token=…)."
                                : `Cannot read the model: ${exc.message}`);
      setTimeout(start, 2000);
      return;
    }
    banner("");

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
    $("#btn-save-confirm").addEventListener("click", confirmSave);
    $("#btn-save-cancel").addEventListener("click", () => { hideDiff(); $("#save-result").className = "save-result hidden"; });
    $("#btn-record").addEventListener("click", toggleRecord);
    $("#param-filter").addEventListener("input", applyFilter);
    $("#link-instances").addEventListener("change", () => { if (state.model) { buildParams(); refreshValues(); } });
    start();
  });
})();
