// The app's page (index.html): the editor on the whole window, with the example named
// in `?example=` (the oak by default). The handle is `window.treesketch`.
import { mount } from "./treesketch.js";

const status = document.getElementById("status");
try {
  const example = new URLSearchParams(location.search).get("example") ?? "oak";
  window.treesketch = await mount(document.getElementById("app"), { example });
  status.remove();
} catch (e) {
  status.textContent = `treesketch could not start: ${e?.message ?? e}`;
  status.className = "error";
  console.error(e);
}
