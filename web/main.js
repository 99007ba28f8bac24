// The app's page (index.html): the editor on the whole window, with the example named
// in `?example=` (the oak by default), or the drawing a share link carries in its
// fragment (`#doc=…`), opened as an undoable edit over whatever was there. The handle is
// `window.treesketch`.
import { documentFromLink, mount } from "./treesketch.js";

const status = document.getElementById("status");
try {
  const example = new URLSearchParams(location.search).get("example") ?? "oak";
  window.treesketch = await mount(document.getElementById("app"), { example });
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
