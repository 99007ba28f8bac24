// treesketch widget module: mounts the app into any element.
//
//   import { mount } from "./treesketch.js";
//   const handle = await mount(document.querySelector("#tree"), { example: "oak" });
//   handle.exportGlb();   // Uint8Array, as the glb menu is set
//   handle.exportGlb("instanced-quantized");   // or "plain", "instanced", "quantized"
//
// Every mount is independent (its own app, history and GPU resources). The wasm module
// itself is loaded once per page.
import init, { mount as mountWasm } from "./pkg/treesketch_web.js";

let ready = null;

/** Loads the wasm module (once) and mounts an app on `element`. */
export async function mount(element, options = {}) {
  if (!element) throw new Error("treesketch: mount needs an element");
  ready ??= init();
  await ready;
  return mountWasm(element, options);
}
