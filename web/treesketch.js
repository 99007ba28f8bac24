// treesketch widget module: the `<tree-sketch>` element, and `mount` for any element.
//
//   <script type="module" src="./treesketch.js"></script>
//   <tree-sketch example="oak" style="width: 600px; height: 400px"></tree-sketch>
//   <tree-sketch mode="view" src="./my-tree.json"></tree-sketch>
//
//   import { mount } from "./treesketch.js";
//   const handle = await mount(document.querySelector("#tree"), { example: "oak" });
//   handle.exportGlb();   // Uint8Array, as the glb menu is set
//   handle.exportGlb("instanced-quantized");   // or "plain", "instanced", "quantized"
//
// Every mount is independent (its own app, history and GPU resources). The wasm module
// itself is loaded once per page. docs/WIDGET.md has the element's attributes, methods
// and events.
import init, {
  mount as mountWasm,
  example as exampleJson,
  exampleNames,
  documentFromFragment as documentFromFragmentWasm,
} from "./pkg/treesketch_web.js";

let ready = null;

/** Loads the wasm module, once per page (again after a failed try). */
function loadModule() {
  ready ??= init().catch((e) => {
    ready = null;
    throw e;
  });
  return ready;
}

/** Loads the wasm module (once) and mounts an app on `element`. */
export async function mount(element, options = {}) {
  if (!element) throw new Error("treesketch: mount needs an element");
  await loadModule();
  return mountWasm(element, options);
}

/**
 * The size of the module's memory in bytes (loads the wasm module): every mount on the
 * page shares it, and it never shrinks, so a page can check that mounting and removing
 * widgets does not make it grow without end.
 */
export async function wasmMemoryBytes() {
  const exports = await loadModule();
  return exports.memory.buffer.byteLength;
}

/** The bundled examples' names (loads the wasm module). */
export async function examples() {
  await loadModule();
  return exampleNames();
}

/**
 * The document (JSON text) a share link carries in its fragment (`#doc=…`, as
 * `shareLink()` makes it); throws with what is wrong with a damaged link.
 */
export async function documentFromLink(link) {
  await loadModule();
  const hash = String(link).includes("#") ? String(link).slice(String(link).indexOf("#")) : String(link);
  return documentFromFragmentWasm(hash);
}

/** An error with a code, as the element's `error` event carries it. */
export class TreeSketchError extends Error {
  constructor(code, message) {
    super(message);
    this.name = "TreeSketchError";
    this.code = code;
  }
}

// The element's own look, inside its shadow root: nothing leaks in or out. The page
// sizes the element (its own rules on `tree-sketch` beat `:host`).
const STYLE = `
:host { display: block; position: relative; width: 100%; height: 400px; overflow: hidden;
  contain: strict; background: #1b1d22; }
:host([hidden]) { display: none; }
.box { position: absolute; inset: 0; }
.status { position: absolute; left: 50%; top: 50%; transform: translate(-50%, -50%);
  max-width: 80%; color: #ddd; font: 14px system-ui, sans-serif; text-align: center; }
.status.error { color: #f88; }
`;

/** Attributes read when the element mounts; changing one mounts it again. */
const REMOUNT = new Set(["mode", "readonly", "autosave-key"]);

/**
 * `<tree-sketch>`: the treesketch editor (or, with `mode="view"`, a viewer) in a
 * shadow root that follows the element's box and the device pixel ratio.
 *
 * Attributes: `example` (a bundled example's name), `src` (a document's URL; over
 * `example`), `mode` (`edit`, the default, or `view`), `readonly` (a viewer whatever
 * the mode), `tool` (`draw`, `brush`, `leaf`, `select` or `orbit`), `autosave-key`
 * (keeps the drawing in localStorage under that key, restored on the next visit; none
 * without it).
 *
 * Events (CustomEvents that bubble out of the shadow root): `ready` ({backend}),
 * `change` ({document}: JSON, after every committed edit the person makes),
 * `export` ({filename, mime, bytes}: a file saved from the panel), `select` ({stroke}:
 * the selected stroke's index, or null), `error` ({code,
 * message}: `mount`, `load`, `build`, or `gpu` when the GPU device was lost and the app
 * started again on a new one with the drawing).
 */
export class TreeSketchElement extends HTMLElement {
  static observedAttributes = ["example", "src", "mode", "readonly", "tool", "autosave-key"];

  #root;
  #box = null;
  #handle = null;
  /** Bumped on every mount and unmount: a mount that finishes late sees it moved on. */
  #generation = 0;
  #ready = null;
  #resolveReady = null;
  /** Whether a mount is under way, and the errors reported meanwhile (sent after it). */
  #mounting = false;
  #pending = [];
  /** When the app was last started again on a new GPU device ([`#recover`]), ms. */
  #recoveredAt = [];

  constructor() {
    super();
    this.#root = this.attachShadow({ mode: "open" });
    const style = document.createElement("style");
    style.textContent = STYLE;
    this.#root.append(style);
    this.#newReady();
  }

  /** Resolves to the element once its app is mounted (again after each remount). */
  get ready() {
    return this.#ready;
  }

  /** The mounted app's handle (`mount`'s), or null before it is ready. */
  get handle() {
    return this.#handle;
  }

  connectedCallback() {
    if (!this.#box) this.#start();
  }

  disconnectedCallback() {
    this.#stop();
  }

  attributeChangedCallback(name, before, after) {
    if (before === after || !this.#handle) return;
    if (REMOUNT.has(name)) {
      this.#stop();
      this.#start();
    } else if (name === "tool") {
      this.#try("load", () => this.#handle.setTool(after ?? (this.#viewer() ? "orbit" : "draw")));
    } else if (name === "src" && after) {
      this.#fetchDocument(after).then((json) => json !== null && this.#try("load", () => this.load(json)));
    } else if (name === "example" && after && !this.hasAttribute("src")) {
      const json = this.#example(after);
      if (json !== null) this.#try("load", () => this.load(json));
    }
  }

  /** Opens a document (JSON text). Throws, keeping the drawing, when it is not one. */
  load(json) {
    this.#mounted().load(json);
  }

  /** The document as JSON. */
  save() {
    return this.#mounted().save();
  }

  /**
   * A link that opens the drawing: `base` (this page without its fragment unless
   * given) and the document in the fragment, `#doc=…`. Throws, saying how large it is,
   * when the drawing is too large for a link.
   */
  shareLink(base = location.href.split("#")[0]) {
    return `${base}#${this.#mounted().shareFragment()}`;
  }

  /**
   * Opens a laser scan: `bytes` (a Uint8Array) of the file `name` (.xyz/.txt, .ply or
   * .las), traced automatically as a new trace document; the "trace" tool then traces
   * strokes drawn over its points. Throws, keeping the drawing, when it cannot be read.
   */
  openScan(name, bytes) {
    this.#mounted().openScan(name, bytes);
  }

  /** Where a world point (metres, y up) lies in the view: [x, y] CSS pixels in the element. */
  project(x, y, z) {
    return this.#mounted().project(x, y, z);
  }

  /** The tree as .glb bytes: as the glb menu is set, or as `kind` says. */
  exportGlb(kind) {
    return this.#mounted().exportGlb(kind);
  }

  /**
   * The 3D view as a PNG Blob: drawn again at `scale` times its pixels (2 unless
   * given; 1 is the last frame as shown), without the sky and the ground (transparent
   * pixels) when `transparent`.
   */
  async screenshot({ scale = 2, transparent = false } = {}) {
    const { width, height, data } = await this.#mounted().readPixels(scale, transparent);
    const canvas = new OffscreenCanvas(width, height);
    const rgba = new Uint8ClampedArray(data.buffer, data.byteOffset, data.byteLength);
    canvas.getContext("2d").putImageData(new ImageData(rgba, width, height), 0, 0);
    return canvas.convertToBlob({ type: "image/png" });
  }

  undo() {
    this.#mounted().undo();
  }

  redo() {
    this.#mounted().redo();
  }

  /** Chooses the tool (the `tool` attribute's names). */
  setTool(name) {
    this.#mounted().setTool(name);
  }

  /** The app's summary (see the handle's `stats`), parsed. */
  stats() {
    return JSON.parse(this.#mounted().stats());
  }

  #mounted() {
    if (!this.#handle) throw new TreeSketchError("mount", "tree-sketch is not ready yet (await element.ready)");
    return this.#handle;
  }

  #viewer() {
    return this.getAttribute("mode") === "view" || this.hasAttribute("readonly");
  }

  #newReady() {
    this.#ready = new Promise((resolve) => (this.#resolveReady = resolve));
  }

  #emit(name, detail) {
    this.dispatchEvent(new CustomEvent(name, { detail, bubbles: true, composed: true }));
  }

  /** An `error` event; while the app is mounting, held until it is ready (or failed). */
  #error(code, message) {
    if (this.#mounting) this.#pending.push([code, message]);
    else this.#emit("error", { code, message });
  }

  #flushErrors() {
    this.#mounting = false;
    for (const [code, message] of this.#pending.splice(0)) this.#emit("error", { code, message });
  }

  /** Runs `f`; what it throws becomes an `error` event with `code`. */
  #try(code, f) {
    try {
      f();
    } catch (e) {
      this.#error(code, String(e?.message ?? e));
    }
  }

  #example(name) {
    const json = exampleJson(name);
    if (json === undefined) {
      this.#error("load", `no example is called ${JSON.stringify(name)} (examples: ${exampleNames().join(", ")})`);
      return null;
    }
    return json;
  }

  /** The document at `src`, or null (an `error` event said why). */
  async #fetchDocument(src) {
    try {
      const response = await fetch(new URL(src, document.baseURI));
      if (!response.ok) throw new Error(`${response.status} ${response.statusText}`);
      return await response.text();
    } catch (e) {
      this.#error("load", `could not fetch ${src}: ${e?.message ?? e}`);
      return null;
    }
  }

  /**
   * The GPU device was lost: the app is started again, on a new device, with the
   * drawing it had (its undo history starts afresh), and an `error` event with code
   * `gpu` says so once it is ready. More than three losses within a minute are left as
   * they are: the status line asks for a reload.
   */
  #recover(message) {
    const now = Date.now();
    this.#recoveredAt = this.#recoveredAt.filter((t) => now - t < 60_000);
    if (this.#recoveredAt.length >= 3 || !this.#handle) {
      this.#error("gpu", `${message}; the GPU was lost too often: reload the page (your drawing is kept)`);
      return;
    }
    this.#recoveredAt.push(now);
    let json;
    try {
      json = this.#handle.save();
    } catch {
      json = undefined;
    }
    this.#stop();
    this.#start(json);
    this.#error("gpu", `${message}; the view was started again with your drawing`);
  }

  /** Mounts the app, with `documentJson` when given, else from the attributes. */
  async #start(documentJson) {
    const generation = ++this.#generation;
    this.#mounting = true;
    const box = document.createElement("div");
    box.className = "box";
    const status = document.createElement("div");
    status.className = "status";
    status.textContent = "loading treesketch…";
    this.#root.append(box, status);
    this.#box = box;
    let handle = null;
    try {
      await loadModule();
      if (generation !== this.#generation) return;
      const src = this.getAttribute("src");
      const example = this.getAttribute("example");
      if (documentJson !== undefined) {
        // A remount after a lost device: the drawing it had.
      } else if (src) documentJson = (await this.#fetchDocument(src)) ?? undefined;
      else if (example) documentJson = this.#example(example) ?? undefined;
      if (generation !== this.#generation) return;
      const key = this.getAttribute("autosave-key");
      const tool = this.getAttribute("tool");
      // The app calls these inside its frame, while it is busy: the events go out once
      // the frame is over, so that a listener can call the element's methods.
      const later = (f) => queueMicrotask(() => generation === this.#generation && f());
      handle = await mountWasm(box, {
        document: documentJson,
        viewer: this.#viewer(),
        autosave: key !== null,
        autosaveKey: key ?? undefined,
        tool: tool ?? undefined,
        onChange: (json) => later(() => this.#emit("change", { document: json })),
        onError: (code, message) => later(() => this.#error(code, message)),
        onExport: (filename, mime, bytes) => later(() => this.#emit("export", { filename, mime, bytes })),
        onSelect: (stroke) => later(() => this.#emit("select", { stroke })),
        onGpuLost: (message) => later(() => this.#recover(message)),
      });
      if (generation !== this.#generation) {
        handle.destroy();
        handle.free();
        return;
      }
      status.remove();
      this.#handle = handle;
      const backend = handle.backend();
      this.#resolveReady(this);
      this.#emit("ready", { backend });
      this.#flushErrors();
    } catch (e) {
      if (generation !== this.#generation) return;
      const message = String(e?.message ?? e);
      status.textContent = `treesketch could not start: ${message}`;
      status.className = "status error";
      this.#flushErrors();
      this.#error("mount", message);
    }
  }

  #stop() {
    this.#generation++;
    this.#mounting = false;
    this.#pending = [];
    if (this.#handle) {
      this.#handle.destroy();
      this.#handle.free();
      this.#handle = null;
      this.#newReady();
    }
    for (const child of [...this.#root.children]) if (child.localName !== "style") child.remove();
    this.#box = null;
  }
}

if (!customElements.get("tree-sketch")) customElements.define("tree-sketch", TreeSketchElement);
