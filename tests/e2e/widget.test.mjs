// The `<tree-sketch>` element on a page, as a web developer uses it: the demo page
// (web/demo.html) puts an editor and a viewer side by side, served under a strict
// Content-Security-Policy. Driven with real pointer events: a stroke drawn in the
// editor reaches the viewer through the editor's `change` event; a scribble over it
// erases it; a slash across it cuts it; the viewer orbits and never draws; each species draws its own leaves;
// attributes, methods and the `error` event; a document dropped on it opens, and its
// share link opens it in the app's page; styles do not cross the shadow root; an element taken off the page and put back mounts again,
// 20 times over without its memory growing.
import { test } from "node:test";
import assert from "node:assert/strict";
import { writeFileSync } from "node:fs";
import { join } from "node:path";
import { launch, log, measure, out } from "./lib.mjs";

/** Runs `f(element, arg)` in the page on the element with id `id`. */
const on = (page, id, f, arg) => page.locator(`#${id}`).evaluate(f, arg);

for (const backend of ["WebGPU", "WebGL2"]) {
  test(`<tree-sketch>: an editor and a viewer on one page, on ${backend}`, { timeout: 600_000 }, async () => {
    const { browser, base, close } = await launch(backend);
    try {
      const context = await browser.newContext({ viewport: { width: 1300, height: 760 } });
      // Every event the elements send, and every policy violation, from the start.
      await context.addInitScript(() => {
        window.events = [];
        for (const name of ["ready", "change", "error", "export", "select"]) {
          document.addEventListener(name, (e) => {
            if (e.target?.localName !== "tree-sketch") return;
            const d = { ...e.detail };
            if (d.document) d.strokes = JSON.parse(d.document).strokes.length;
            delete d.document;
            delete d.bytes;
            window.events.push({ name, id: e.target.id, ...d });
          });
        }
        window.violations = [];
        document.addEventListener("securitypolicyviolation", (e) => window.violations.push(`${e.violatedDirective} ${e.blockedURI}`));
      });
      const page = await context.newPage();
      const errors = [];
      page.on("pageerror", (e) => errors.push(String(e)));
      const response = await page.goto(`${base}/demo.html`);
      assert.match(response.headers()["content-security-policy"], /^script-src 'self' 'wasm-unsafe-eval'/);
      const events = () => page.evaluate(() => window.events);
      // Until `count` events called `name` have come.
      const waitFor = (name, count, what) =>
        page
          .waitForFunction(([name, count]) => window.events.filter((e) => e.name === name).length >= count, [name, count], {
            timeout: 120_000,
          })
          .catch(async () => assert.fail(`${what}; events: ${JSON.stringify(await events())}`));
      await waitFor("ready", 2, "both elements are ready");
      let ev = await events();
      for (const id of ["editor", "viewer"]) {
        assert.deepEqual(ev.filter((e) => e.name === "ready" && e.id === id).map((e) => e.backend), [backend], id);
      }
      log(`both ready on ${backend}`);
      const stats = (id) => on(page, id, (el) => el.stats());
      const until = async (id, pred, what) => {
        const deadline = Date.now() + 90_000;
        let s;
        do {
          s = await stats(id);
          if (pred(s)) return s;
          await page.waitForTimeout(100);
        } while (Date.now() < deadline);
        assert.fail(`${what}: ${JSON.stringify(s)}`);
      };
      const oak = await until("editor", (s) => s.triangles > 1000 && s.frames > 0, "the editor shows the oak");
      await until("viewer", (s) => s.triangles === oak.triangles && s.frames > 0, "the viewer shows the oak");
      const [editorStats, viewerStats] = [await stats("editor"), await stats("viewer")];
      assert.equal(editorStats.viewer, false);
      assert.equal(editorStats.tool, "draw");
      assert.equal(viewerStats.viewer, true);
      assert.equal(viewerStats.tool, "orbit");

      // The canvases live in the shadow roots; a page rule on canvases does not reach them.
      assert.equal(await page.evaluate(() => document.querySelectorAll("canvas").length), 0);
      await page.addStyleTag({ content: "canvas { visibility: hidden !important; } .status { color: red; }" });
      const inside = await on(page, "editor", (el) => {
        const c = el.shadowRoot.querySelector("canvas");
        return { visibility: getComputedStyle(c).visibility, width: c.width, css: c.getBoundingClientRect().width };
      });
      assert.equal(inside.visibility, "visible");
      assert.ok(inside.width >= inside.css, `the canvas follows its box (${inside.width} for ${inside.css} CSS pixels)`);

      // The panel is the editor's alone.
      const widget = (id, name) => on(page, id, (el, name) => {
        const r = el.handle.widgetRect(name);
        const c = el.shadowRoot.querySelector("canvas").getBoundingClientRect();
        return r ? { x: c.x + r[0], y: c.y + r[1], w: r[2], h: r[3] } : null;
      }, name);
      assert.ok(await widget("editor", "tool:draw"));
      assert.equal(await widget("viewer", "tool:draw"), null);
      assert.equal(await widget("viewer", "Export .glb"), null);
      const editorView = await widget("editor", "view");
      const viewerView = await widget("viewer", "view");
      assert.ok(editorView && viewerView);

      // A stroke drawn in the editor with the mouse: one `change`, and the viewer follows.
      const drawIn = async (view, points) => {
        await page.mouse.move(view.x + points[0][0] * view.w, view.y + points[0][1] * view.h);
        await page.mouse.down();
        for (const [x, y] of points.slice(1)) await page.mouse.move(view.x + x * view.w, view.y + y * view.h, { steps: 6 });
        await page.mouse.up();
      };
      const shootView = async (view, file) => {
        const png = await page.screenshot({ clip: { x: view.x, y: view.y, width: view.w, height: view.h } });
        writeFileSync(join(out, file), png);
        return png;
      };
      const viewerBefore = await shootView(viewerView, `widget-${backend}-viewer-before.png`);
      await drawIn(editorView, [[0.5, 0.62], [0.42, 0.5], [0.3, 0.38], [0.2, 0.3]]);
      await waitFor("change", 1, "the editor sends a change");
      const drawn = await until("editor", (s) => s.strokes === oak.strokes + 1 && s.frames > 0, "the stroke is in the editor");
      await until("viewer", (s) => s.strokes === oak.strokes + 1 && s.triangles === drawn.triangles, "the viewer follows");
      ev = await events();
      const changes = ev.filter((e) => e.name === "change");
      assert.deepEqual(changes, [{ name: "change", id: "editor", strokes: oak.strokes + 1 }], "one change, not echoed by the viewer");
      log(`drawn: ${oak.strokes} → ${drawn.strokes} strokes, ${drawn.triangles} triangles in both`);
      await page.waitForTimeout(1500);
      const viewerAfter = await shootView(viewerView, `widget-${backend}-viewer-followed.png`);
      await shootView({ x: 0, y: 0, w: 1300, h: 760 }, `widget-${backend}-page.png`);
      const followed = await measure(page, viewerAfter, viewerBefore);
      assert.ok(followed.changed > 0.002, `the viewer's picture shows the new limb (${followed.changed} changed)`);
      assert.ok(followed.leaf > 2000 && followed.bark > 200, `the viewer shows a tree (${JSON.stringify(followed)})`);

      // The Select tool: a click on the new limb selects its stroke, a `select` event.
      await on(page, "editor", (el) => el.setTool("select"));
      await page.mouse.click(editorView.x + 0.3 * editorView.w, editorView.y + 0.38 * editorView.h);
      await waitFor("select", 1, "a click with the Select tool is a select event");
      const selected = (await events()).find((e) => e.name === "select");
      assert.deepEqual([selected.id, selected.stroke], ["editor", oak.strokes], "the new limb's stroke");
      // Dragged with the Select tool, the limb slides along its parent: one change, every
      // point shifted alike, and undo puts it back.
      const limbBefore = JSON.parse(await on(page, "editor", (el) => el.save())).strokes.at(-1).points;
      const changesAtMove = (await events()).filter((e) => e.name === "change").length;
      await drawIn(editorView, [[0.3, 0.38], [0.3, 0.33], [0.3, 0.28]]);
      await waitFor("change", changesAtMove + 1, "the move is a change");
      const afterMove = await until("editor", (s) => s.frames > 0, "the moved limb is drawn");
      assert.equal(afterMove.strokes, oak.strokes + 1, `a move adds no stroke (status: ${afterMove.status})`);
      assert.match(afterMove.status ?? "", /^moved stroke/);
      const limbMoved = JSON.parse(await on(page, "editor", (el) => el.save())).strokes.at(-1).points;
      const [dx, dy] = [limbMoved[0][0] - limbBefore[0][0], limbMoved[0][1] - limbBefore[0][1]];
      assert.ok(Math.hypot(dx, dy) > 8, `the limb's base moved: ${dx}, ${dy}`);
      assert.ok(limbMoved.every((p, i) => Math.abs(p[0] - limbBefore[i][0] - dx) < 0.01 && Math.abs(p[1] - limbBefore[i][1] - dy) < 0.01),
        "the whole limb moved with its base");
      log(`move: the limb's base went ${dx.toFixed(1)}, ${dy.toFixed(1)} px along its parent`);
      await on(page, "editor", (el) => el.undo());
      await until("editor", (s) => s.strokes === oak.strokes + 1, "undo after the move");
      assert.deepEqual(JSON.parse(await on(page, "editor", (el) => el.save())).strokes.at(-1).points, limbBefore, "undo puts the limb back");
      await on(page, "editor", (el) => el.setTool("draw"));

      // A drag in the viewer orbits: the picture turns, the drawing stays.
      const changesBeforeOrbit = (await events()).filter((e) => e.name === "change").length;
      await drawIn(viewerView, [[0.3, 0.5], [0.45, 0.5], [0.6, 0.5]]);
      await page.waitForTimeout(1500);
      const orbited = await shootView(viewerView, `widget-${backend}-viewer-orbited.png`);
      const turned = await measure(page, orbited, viewerAfter);
      assert.ok(turned.changed > 0.02, `the viewer orbits (${turned.changed} changed)`);
      assert.equal((await stats("viewer")).strokes, oak.strokes + 1, "the viewer did not draw");
      assert.equal((await events()).filter((e) => e.name === "change").length, changesBeforeOrbit, "the orbit is no change");

      // Methods: undo and redo (each a change), the screenshot's PNG, the tool.
      await on(page, "editor", (el) => el.undo());
      await until("editor", (s) => s.strokes === oak.strokes, "undone");
      await on(page, "editor", (el) => el.redo());
      await until("editor", (s) => s.strokes === oak.strokes + 1, "redone");

      // A scribble with the draw tool over the new limb erases it (one change), and
      // undo brings it back.
      const changesBefore = (await events()).filter((e) => e.name === "change").length;
      const scribble = [];
      for (let i = 0; i < 7; i++) scribble.push([i % 2 ? 0.33 : 0.27, 0.37 + 0.004 * i]);
      await drawIn(editorView, scribble);
      await until("editor", (s) => s.strokes === oak.strokes, "the scribble erased the new limb");
      await waitFor("change", changesBefore + 1, "the erasure is a change");
      await on(page, "editor", (el) => el.undo());
      await until("editor", (s) => s.strokes === oak.strokes + 1, "the erased limb came back");

      // A short slash across the new limb's outer half cuts it there (one change, no new
      // stroke), and undo brings it back whole.
      const lastStroke = async () => JSON.parse(await on(page, "editor", (el) => el.save())).strokes.at(-1).points;
      const length = (p) => p.slice(1).reduce((sum, q, i) => sum + Math.hypot(q[0] - p[i][0], q[1] - p[i][1]), 0);
      const whole = await lastStroke();
      const changesAtCut = (await events()).filter((e) => e.name === "change").length;
      await drawIn(editorView, [[0.23, 0.37], [0.25, 0.34], [0.27, 0.31]]);
      await waitFor("change", changesAtCut + 1, "the cut is a change");
      const afterCut = await until("editor", (s) => s.frames > 0, "the cut limb is drawn");
      assert.equal(afterCut.strokes, oak.strokes + 1, `a cut adds no stroke (status: ${afterCut.status})`);
      const cutLimb = await lastStroke();
      assert.ok(length(cutLimb) < length(whole) - 20, `the limb is shorter: ${length(cutLimb)} px of ${length(whole)}`);
      // It ends where the slash crossed it (the stroke's points are the view's pixels).
      const end = cutLimb.at(-1);
      const centre = [0.25 * editorView.w, 0.34 * editorView.h];
      assert.ok(Math.hypot(end[0] - centre[0], end[1] - centre[1]) < 6, `the cut limb ends at ${end}, the slash crossed at ${centre}`);
      assert.match(afterCut.status ?? "", /^cut stroke/);
      await on(page, "editor", (el) => el.undo());
      await until("editor", (s) => s.strokes === oak.strokes + 1, "undo after the cut");
      assert.deepEqual(await lastStroke(), whole, "undo brings the whole limb back");
      log(`cut: the limb ${length(whole).toFixed(0)} → ${length(cutLimb).toFixed(0)} px, and back`);
      // Screenshots: the last frame (1×), twice as sharp (the default), and transparent:
      // PNGs of the view's size, its double, and clear around an opaque tree.
      const shots = await on(page, "viewer", async (el) => {
        const decode = async (blob) => {
          const bmp = await createImageBitmap(blob);
          const c = new OffscreenCanvas(bmp.width, bmp.height);
          const g = c.getContext("2d");
          g.drawImage(bmp, 0, 0);
          const px = g.getImageData(0, 0, bmp.width, bmp.height).data;
          let clear = 0;
          let opaque = 0;
          for (let i = 3; i < px.length; i += 4) {
            if (px[i] === 0) clear++;
            else if (px[i] === 255) opaque++;
          }
          return { type: blob.type, width: bmp.width, height: bmp.height, clear, opaque, corner: px[3] };
        };
        const c = el.shadowRoot.querySelector("canvas");
        return {
          one: await decode(await el.screenshot({ scale: 1 })),
          two: await decode(await el.screenshot()),
          clear: await decode(await el.screenshot({ transparent: true })),
          canvas: [c.width, c.height],
        };
      });
      const { one, two, clear } = shots;
      for (const shot of [one, two, clear]) assert.equal(shot.type, "image/png");
      assert.ok(one.width > 100 && one.height > 100 && one.width <= shots.canvas[0] && one.height <= shots.canvas[1], JSON.stringify(shots));
      assert.deepEqual([two.width, two.height], [2 * one.width, 2 * one.height], JSON.stringify(shots));
      assert.deepEqual([clear.width, clear.height], [two.width, two.height]);
      assert.equal(one.clear + two.clear, 0, "with the sky nothing is transparent");
      assert.equal(clear.corner, 0, "the transparent screenshot's corner is clear");
      assert.ok(clear.clear > 0.3 * clear.width * clear.height && clear.opaque > 2000, `clear around an opaque tree: ${JSON.stringify(clear)}`);
      log(`screenshots: ${one.width}×${one.height}, ${two.width}×${two.height}, transparent ${Math.round((100 * clear.clear) / (clear.width * clear.height))} % clear`);
      await on(page, "editor", (el) => el.setAttribute("tool", "orbit"));
      assert.equal((await stats("editor")).tool, "orbit");
      const refused = await on(page, "viewer", (el) => {
        try {
          el.setTool("draw");
          return null;
        } catch (e) {
          return String(e.message);
        }
      });
      assert.match(refused ?? "", /viewer only orbits/);
      const glb = await on(page, "editor", (el) => {
        const b = el.exportGlb("instanced-quantized");
        return [b.length, String.fromCharCode(...b.slice(0, 4))];
      });
      assert.equal(glb[1], "glTF");

      // The panel's Export: the file goes to the page as an `export` event too.
      const exportButton = await widget("editor", "Export .glb");
      await page.mouse.click(exportButton.x + exportButton.w / 2, exportButton.y + exportButton.h / 2);
      await waitFor("export", 1, "the panel's export is an event");
      const exported = await page.evaluate(() => window.events.find((e) => e.name === "export"));
      assert.equal(exported.id, "editor");
      assert.match(exported.filename, /\.glb$/);
      assert.equal(exported.mime, "model/gltf-binary");

      // Attributes: another example in the viewer; an unknown one is an `error` event
      // and keeps the drawing.
      const minimal = JSON.parse(await on(page, "viewer", (el) => { el.setAttribute("example", "minimal"); return JSON.stringify(el.stats()); }));
      assert.ok(minimal.strokes < oak.strokes, `the viewer opened the minimal example (${minimal.strokes} strokes)`);
      await on(page, "editor", (el) => el.setAttribute("example", "maple"));
      await waitFor("error", 1, "an unknown example is an error");
      ev = await events();
      const error = ev.find((e) => e.name === "error");
      assert.equal(error.id, "editor");
      assert.equal(error.code, "load");
      assert.match(error.message, /maple/);
      assert.equal((await stats("editor")).strokes, oak.strokes + 1, "the drawing is kept");

      // Species: the pine example draws its needles green; the oak loaded as a red oak
      // draws its leaves in autumn reds, not green.
      const example = async (name) => JSON.parse(await (await page.request.get(`${base}/examples/${name}.json`)).text());
      const [pineDoc, oakDoc] = [await example("pine"), await example("oak")];
      await on(page, "viewer", (el) => el.setAttribute("example", "pine"));
      await until("viewer", (s) => s.strokes === pineDoc.strokes.length && s.triangles > 0, "the viewer opened the pine");
      await page.waitForTimeout(1500);
      const pine = await measure(page, await shootView(viewerView, `widget-${backend}-viewer-pine.png`));
      assert.ok(pine.leaf > 2000 && pine.red < pine.leaf / 10, `the pine's needles are green (${JSON.stringify(pine)})`);
      const redOak = JSON.stringify({ ...oakDoc, settings: { ...oakDoc.settings, species: "red_oak" } });
      await on(page, "viewer", (el, json) => el.load(json), redOak);
      await until("viewer", (s) => s.strokes === oakDoc.strokes.length && s.triangles > 0, "the viewer opened the red oak");
      await page.waitForTimeout(1500);
      const autumn = await measure(page, await shootView(viewerView, `widget-${backend}-viewer-red-oak.png`));
      assert.ok(autumn.red > 2000 && autumn.leaf < autumn.red / 4, `the red oak's leaves are red (${JSON.stringify(autumn)})`);
      log(`species: pine ${JSON.stringify(pine)}, red oak ${JSON.stringify(autumn)}`);

      // A document's URL in the viewer; one that is not there is an `error` event that
      // keeps the drawing.
      await on(page, "viewer", (el) => el.setAttribute("src", "./examples/side-view.json"));
      const sideView = JSON.parse(await (await page.request.get(`${base}/examples/side-view.json`)).text());
      await until("viewer", (s) => s.strokes === sideView.strokes.length && s.triangles > 0, "the viewer opened src");
      await on(page, "viewer", (el) => el.setAttribute("src", "./examples/no-such-tree.json"));
      await waitFor("error", 2, "a missing src is an error");
      const missing = (await events()).filter((e) => e.name === "error")[1];
      assert.deepEqual([missing.id, missing.code], ["viewer", "load"]);
      assert.match(missing.message, /no-such-tree\.json: 404/);
      assert.equal((await stats("viewer")).strokes, sideView.strokes.length, "the viewer kept its drawing");
      await on(page, "viewer", (el) => el.removeAttribute("src"));

      // Off the page, the element lets its app go; put back, it mounts again (from its
      // attributes) and the viewer was never disturbed.
      await on(page, "editor", (el) => {
        window.removed = el;
        el.remove();
      });
      assert.deepEqual(
        await page.evaluate(() => [window.removed.shadowRoot.querySelector("canvas"), window.removed.handle]),
        [null, null],
      );
      assert.equal(await page.evaluate(() => document.getElementById("viewer").handle !== null), true);
      await page.evaluate(() => {
        const el = document.createElement("tree-sketch");
        el.id = "editor";
        el.setAttribute("example", "minimal");
        el.style.height = "520px";
        document.querySelector("main").prepend(el);
      });
      await waitFor("ready", 3, "the new element is ready");
      const again = await until("editor", (s) => s.strokes === minimal.strokes && s.triangles > 0, "mounted again");
      assert.equal(again.tool, "draw");
      assert.equal((await stats("viewer")).strokes, sideView.strokes.length, "the viewer was not disturbed");

      // Mounted and taken off 20 times: the page's memory and elements stop growing,
      // and the other element's GPU context lives on (a browser drops its oldest WebGL
      // context once a page holds 16).
      const cycle = () =>
        page.evaluate(async () => {
          const { wasmMemoryBytes } = await import("./treesketch.js");
          const el = document.getElementById("viewer");
          const readies = window.events.filter((e) => e.name === "ready").length;
          el.remove();
          document.querySelector("main").append(el);
          while (window.events.filter((e) => e.name === "ready").length === readies) {
            await new Promise((r) => setTimeout(r, 20));
          }
          const canvases = [...document.querySelectorAll("tree-sketch")].map((t) => t.shadowRoot.querySelectorAll("canvas").length);
          return { memory: await wasmMemoryBytes(), canvases, inputs: document.querySelectorAll("input").length };
        });
      const cycles = [];
      for (let i = 0; i < 20; i++) cycles.push(await cycle());
      log(`20 mounts: wasm memory ${cycles.map((c) => (c.memory / 2 ** 20).toFixed(0)).join(" ")} MiB`);
      for (const c of cycles) assert.deepEqual(c.canvases, [1, 1]);
      assert.equal(cycles[19].inputs, cycles[4].inputs, "no elements left behind");
      const grown = cycles[19].memory - cycles[4].memory;
      assert.ok(grown <= 8 * 2 ** 20, `memory grew ${grown} bytes over the last 15 mounts`);
      const still = await stats("editor");
      assert.equal(still.gpuErrors, 0, "the editor's GPU context lives on");
      await on(page, "editor", (el) => el.setTool("orbit"));
      await until("editor", (s) => s.frames > still.frames, "the editor still draws");
      await page.waitForTimeout(1000);
      const editorAfter = await measure(page, await shootView(await widget("editor", "view"), `widget-${backend}-editor-after-mounts.png`));
      assert.ok(editorAfter.leaf > 2000 && editorAfter.bark > 100, `the editor's canvas still shows its tree (${JSON.stringify(editorAfter)})`);

      // A document dropped on the editor opens in it; a file that is not one is refused
      // with a message and the drawing stays.
      const drop = (name, type, text) =>
        on(page, "editor", (el, [name, type, text]) => {
          const dt = new DataTransfer();
          dt.items.add(new File([text], name, { type }));
          const canvas = el.shadowRoot.querySelector("canvas");
          for (const kind of ["dragenter", "dragover", "drop"]) {
            canvas.dispatchEvent(new DragEvent(kind, { dataTransfer: dt, bubbles: true, cancelable: true, composed: true }));
          }
        }, [name, type, text]);
      await drop("side-view.json", "application/json", JSON.stringify(sideView));
      await until("editor", (s) => s.strokes === sideView.strokes.length && s.triangles > 0, "the dropped document opened");
      await drop("tree.glb", "model/gltf-binary", "glTF");
      const refusedDrop = await until("editor", (s) => /could not open tree\.glb/.test(s.status ?? ""), "a dropped .glb is refused");
      assert.match(refusedDrop.status, /only treesketch documents/);
      assert.equal(refusedDrop.strokes, sideView.strokes.length, "the drawing stays");

      // A share link made by the editor opens the same drawing in the app's page; a
      // damaged one says so and leaves the page working.
      const link = await on(page, "editor", (el, base) => el.shareLink(base), `${base}/`);
      assert.match(link, /^http:\/\/127\.0\.0\.1:\d+\/#doc=[A-Za-z0-9_-]+$/);
      const shared = await context.newPage();
      await shared.goto(link);
      await shared.waitForFunction(
        (n) => window.treesketch && JSON.parse(window.treesketch.stats()).strokes === n,
        sideView.strokes.length,
        { timeout: 120_000 },
      );
      const sharedDoc = JSON.parse(await shared.evaluate(() => window.treesketch.save()));
      assert.deepEqual(sharedDoc.strokes, JSON.parse(await on(page, "editor", (el) => el.save())).strokes, "the link carries the strokes");
      // (Another query, so the page loads again rather than only moving to the fragment.)
      await shared.goto(`${base}/?example=minimal#doc=not*base64`);
      await shared.waitForSelector("#link-error", { timeout: 120_000 });
      assert.match(await shared.textContent("#link-error"), /could not be opened: .*character 3/);
      await shared.close();
      log(`a share link of ${link.length} characters opened the drawing`);

      assert.deepEqual(await page.evaluate(() => window.violations), [], "nothing broke the page's policy");
      assert.deepEqual(errors, [], "no page errors");
    } finally {
      await close();
    }
  });
}
