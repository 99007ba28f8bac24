// The widget demo (demo.html): the viewer loads every document the editor reports.
import "./treesketch.js";

const editor = document.getElementById("editor");
const viewer = document.getElementById("viewer");
const log = document.getElementById("log");

function note(text) {
  const li = document.createElement("li");
  li.textContent = text;
  log.prepend(li);
}

for (const el of [editor, viewer]) {
  el.addEventListener("ready", (e) => note(`${el.id}: ready on ${e.detail.backend}`));
  el.addEventListener("error", (e) => note(`${el.id}: error (${e.detail.code}) ${e.detail.message}`));
}
editor.addEventListener("change", async (e) => {
  const strokes = JSON.parse(e.detail.document).strokes.length;
  note(`editor: change (${strokes} strokes)`);
  await viewer.ready;
  try {
    viewer.load(e.detail.document);
  } catch (err) {
    note(`viewer: could not load the editor's document: ${err?.message ?? err}`);
  }
});
editor.addEventListener("export", (e) => note(`editor: saved ${e.detail.filename} (${e.detail.bytes.length} bytes)`));
