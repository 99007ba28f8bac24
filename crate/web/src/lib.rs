//! Starts treesketch on a web page element and exposes the handle that the JS widget
//! (`web/treesketch.js`) wraps.
//!
//! ```js
//! import init, { mount } from "./pkg/treesketch_web.js";
//! await init();
//! const handle = await mount(document.getElementById("tree"), { example: "oak" });
//! const glb = handle.exportGlb();          // Uint8Array, as the glb menu is set
//! const small = handle.exportGlb("instanced-quantized"); // or "plain", "instanced", "quantized"
//! ```
//!
//! Options: `document` (JSON text to open), `example` (name of a bundled example),
//! `autosave` (default true: the drawing is kept in localStorage under `autosaveKey`,
//! default `"treesketch:" + element.id`, or for an element without an id
//! `"treesketch:" + location.pathname + "#" + n`, the mount's place among the page's
//! mounts on elements without one; restored on the next mount). Beside the drawing the
//! mount keeps `autosaveKey + ":good"`, the last drawing that built and was drawn, and
//! sets `autosaveKey + ":building"` while the saved drawing is built, clearing it once
//! its tree is drawn. A mount that finds the mark standing (the page died in that
//! build) opens the drawing in safe mode: shown as flat strokes, not built, with a
//! banner offering "Undo last edit", "Reduce detail", "Build anyway" and "Download
//! document"; `stats().safe` says so. `viewer` (default false): the 3D view alone, no
//! side panel, the pointer orbiting and never drawing, and no autosave unless
//! `autosave` is true. `tool` (`"draw"`, `"brush"`, `"leaf"`, `"select"` or `"orbit"`):
//! the tool to start with. Callbacks, each called inside the app's frame (defer what
//! they do: the handle is busy until the frame ends): `onChange(json)` after every
//! committed edit, with the document (not after the page's own `load`); `onError(code,
//! message)` when a build fails (`code` is `"build"`; the drawing is kept);
//! `onExport(filename, mime, bytes)` when the person saves a file from the panel;
//! `onSelect(stroke)` when the selection changes (the stroke's index, or null);
//! `onGpuLost(message)` once when the GPU device is lost (WebGPU's device-lost handler,
//! or WebGL's `webglcontextlost`): the app has stopped drawing and says so, the
//! document is still there to `save()`, and the page may destroy the handle and mount
//! again with it (the `<tree-sketch>` element and the app's page do). Every mount owns its own app, history and GPU resources; nothing is global. It
//! fetches nothing from the network. `web/treesketch.js` registers the `<tree-sketch>`
//! element on top of this (see `docs/WIDGET.md`).
//!
//! Only wasm32 has content; on other targets the crate is empty so that the workspace
//! builds everywhere.

#[cfg(target_arch = "wasm32")]
mod web;

#[cfg(target_arch = "wasm32")]
pub use web::*;
