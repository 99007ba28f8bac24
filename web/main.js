// The app's page (index.html): the editor on the whole window, with the example named
// in `?example=` (the oak by default), or the drawing a share link carries in its
// fragment (`#doc=…`), opened as an undoable edit over whatever was there. The handle is
// `window.treesketch` (a new one after a lost GPU device: see `onGpuLost`).
import { documentFromLink, mount } from "./treesketch.js";

const status = document.getElementById("status");
const app = document.getElementById("app");
const example = new URLSearchParams(location.search).get("example") ?? "oak";

/** Shows `text` in the page's note line (`#gpu-note`). */
function note(text) {
  let p = document.getElementById("gpu-note");
  if (!p) {
    p = document.createElement("p");
    p.id = "gpu-note";
    p.className = "error";
    document.body.append(p);
  }
  p.textContent = text;
}

// A lost GPU device: the app starts again on a new one with the drawing it had (its
// undo history afresh); more than three losses in a minute ask for a reload instead.
const losses = [];
function onGpuLost(message) {
  // Not inside the app's frame, which told of it.
  queueMicrotask(async () => {
    const now = Date.now();
    while (losses.length && now - losses[0] > 60_000) losses.shift();
    if (losses.length >= 3) {
      note(`${message}; the GPU was lost too often: reload the page (your drawing is kept)`);
      return;
    }
    losses.push(now);
    note(`${message}; starting again on a new device…`);
    const old = window.treesketch;
    const json = old.save();
    old.destroy();
    old.free();
    window.treesketch = null;
    try {
      window.treesketch = await mount(app, { document: json, onGpuLost });
      note(`${message}; the view was started again with your drawing`);
    } catch (e) {
      note(`${message}, and treesketch could not start again: ${e?.message ?? e} (reload the page)`);
    }
  });
}

try {
  window.treesketch = await mount(app, { example, onGpuLost });
  status.remove();
  if (location.hash.startsWith("#doc=")) {
    try {
      window.treesketch.load(await documentFromLink(location.hash));
    } catch (e) {
      const note = document.createElement("p");
      note.id = "link-error";
      note.className = "error";
      note.textContent = `this link's drawing could not be opened: ${e?.message ?? e}`;
      document.body.append(note);
    }
  }
} catch (e) {
  status.textContent = `treesketch could not start: ${e?.message ?? e}`;
  status.className = "error";
  console.error(e);
}
