// Tracing a laser scan in the app, as a person does: open a scan of a small tree (a
// trunk and two limbs, points on their bark with a little range noise) through the
// panel's "Open scan…" file picker, see its points drawn coloured by depth and the tree
// traced automatically, draw three trace strokes with real pointer events over the
// trunk and the two limbs, see the traced tree, export it and validate the .glb. The
// traced tree has the scan's height and trunk radius. After a reload the trace document
// keeps its strokes and asks for the scan again; a dropped scan opens too. Screenshots go
// to target/e2e/.
//
// usage: node --test tests/e2e/scan.test.mjs   (after scripts/build-web.sh)
import { test } from "node:test";
import assert from "node:assert/strict";
import { validateBytes } from "../validate-gltf.mjs";
import { BACKENDS, click, launch, log, measure, rect, shoot, stats, until } from "./lib.mjs";

/** The scan: rings of points around three tubes, z up, at georeferenced-like offsets. */
function treeScan() {
  const tubes = [
    // [from, to, radius], world metres (y up) before placement
    [[0, 0, 0], [0, 4, 0], 0.15],
    [[0, 2, 0], [1.6, 3.4, 0], 0.06],
    [[0, 2.8, 0], [-1.4, 3.9, 0], 0.05],
  ];
  let seed = 7;
  const noise = () => {
    seed = (seed * 1103515245 + 12345) % 2147483648;
    return (seed / 2147483648 - 0.5) * 0.01; // ±5 mm
  };
  const points = [];
  for (const [a, b, r] of tubes) {
    const axis = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    const len = Math.hypot(...axis);
    const d = axis.map((v) => v / len);
    // Two directions across the axis.
    const s = Math.abs(d[2]) < 0.9 ? [d[1], -d[0], 0] : [1, 0, 0];
    const sl = Math.hypot(...s);
    const u = s.map((v) => v / sl);
    const w = [d[1] * u[2] - d[2] * u[1], d[2] * u[0] - d[0] * u[2], d[0] * u[1] - d[1] * u[0]];
    const rings = Math.round(len / 0.02);
    for (let i = 0; i <= rings; i++) {
      const c = a.map((v, k) => v + axis[k] * (i / rings));
      const around = r > 0.1 ? 24 : 12;
      for (let k = 0; k < around; k++) {
        const t = (k / around) * 2 * Math.PI + i * 0.3;
        const rr = r + noise();
        points.push(c.map((v, j) => v + (u[j] * Math.cos(t) + w[j] * Math.sin(t)) * rr));
      }
    }
  }
  // In the file: z up, x and y far from the origin.
  const text = points.map(([x, y, z]) => `${(x + 512300).toFixed(4)} ${(-z + 6543200).toFixed(4)} ${(y + 87).toFixed(4)}`).join("\n");
  // Where the app places it: the horizontal bounding box's centre at x = z = 0, the
  // lowest point at y = 0 (docs/FORMAT.md).
  const lo = [0, 1, 2].map((k) => Math.min(...points.map((p) => p[k])));
  const hi = [0, 1, 2].map((k) => Math.max(...points.map((p) => p[k])));
  const place = ([x, y, z]) => [x - (lo[0] + hi[0]) / 2, y - lo[1], z - (lo[2] + hi[2]) / 2];
  return { text, count: points.length, tubes, place, height: hi[1] - lo[1] };
}

for (const backend of Object.keys(BACKENDS)) {
  test(`open a scan, trace three strokes over it and export on ${backend}`, { timeout: 600_000 }, async () => {
    const { browser, base, close } = await launch(backend);
    try {
      const page = await browser.newPage({ viewport: { width: 1200, height: 800 } });
      const errors = [];
      page.on("pageerror", (e) => errors.push(String(e)));
      await page.goto(`${base}/`);
      await page.waitForFunction(() => window.treesketch && JSON.parse(window.treesketch.stats()).frames > 0, null, { timeout: 60_000 });
      const scan = treeScan();
      const view = await rect(page, "view");

      // Open it through the panel's file picker.
      const chooser = page.waitForEvent("filechooser", { timeout: 30_000 });
      await click(page, "Open scan…");
      await (await chooser).setFiles({ name: "tree.xyz", mimeType: "text/plain", buffer: Buffer.from(scan.text) });
      let s = await until(page, (x) => x.scan?.points === scan.count && x.triangles > 0);
      assert.equal(s.scan?.points, scan.count, `the scan opened: ${JSON.stringify(s)}`);
      assert.equal(s.strokes, 0, "a new trace document");
      assert.equal(s.tool, "trace", "the trace tool is picked");
      assert.ok(s.scan.shown && s.branches >= 3 && s.triangles > 1000, `traced automatically: ${JSON.stringify(s)}`);
      await page.waitForTimeout(300);
      const autoPng = await shoot(page, view, `scan-${backend}-auto.png`);
      const auto = await measure(page, autoPng);
      // The points alone, the tree hidden: what a person traces over.
      await click(page, "scan:tree");
      s = await until(page, (x) => x.scan?.treeShown === false);
      await page.waitForTimeout(300);
      const points = await measure(page, await shoot(page, view, `scan-${backend}-points.png`), autoPng);
      assert.ok(points.changed > 0.01 && points.leaf < 100, `the tree is hidden, the points stay: ${JSON.stringify(points)}`);
      await click(page, "scan:tree");
      await until(page, (x) => x.scan?.treeShown === true);
      log(`scan opened and traced automatically (${backend}): ${s.branches} branches, ${JSON.stringify(auto)}`);

      const canvas = await page.locator("canvas").boundingBox();
      const screen = async (p) => {
        const q = await page.evaluate(([x, y, z]) => window.treesketch.project(x, y, z), scan.place(p));
        assert.ok(q, `${p} is in the view`);
        return [canvas.x + q[0], canvas.y + q[1]];
      };
      // Three strokes with real pointer events: up the trunk, out along each limb.
      const along = async ([a, b], from = 0.03, to = 0.97) => {
        const pts = [];
        for (let i = 0; i <= 8; i++) {
          const t = from + ((to - from) * i) / 8;
          pts.push(await screen(a.map((v, k) => v + (b[k] - v) * t)));
        }
        return pts;
      };
      for (const [i, tube] of scan.tubes.entries()) {
        const pts = await along(tube, i === 0 ? 0.02 : 0.08);
        await page.mouse.move(...pts[0]);
        await page.mouse.down();
        for (const p of pts.slice(1)) await page.mouse.move(...p);
        await page.mouse.up();
        const done = await until(page, (x) => x.strokes === i + 1);
        log(`trace stroke ${i + 1} (${backend}): built in ${done.buildMs.toFixed(0)} ms (${JSON.stringify(done.stages)})`);
      }
      s = await until(page, (x) => x.strokes === 3 && x.scan?.traceStrokes === 3 && x.triangles > 0);
      assert.equal(s.scan?.traceStrokes, 3, `three trace strokes: ${JSON.stringify(s)}`);
      assert.equal(s.scan.skipped, 0, `every stroke found its branch: ${JSON.stringify(s.scan)}`);
      assert.equal(s.error, null, `the trace built: ${s.error}`);
      assert.ok(s.branches >= 3 && s.twigs > 0, `the traced tree has its branches and twigs: ${JSON.stringify(s)}`);
      // True to the scan: its height within 5 %, its trunk radius within 25 %.
      assert.ok(Math.abs(s.scan.height / scan.height - 1) < 0.05, `height ${s.scan.height} against the scan's ${scan.height}`);
      assert.ok(Math.abs(s.scan.trunkRadius / 0.15 - 1) < 0.25, `trunk radius ${s.scan.trunkRadius} against 0.15`);
      await page.waitForTimeout(300);
      const tracedPng = await shoot(page, view, `scan-${backend}-traced.png`);
      const traced = await measure(page, tracedPng);
      assert.ok(traced.bark > 300, `the traced tree is drawn: ${JSON.stringify(traced)}`);
      assert.ok(traced.leaf > 300, `with leaves on its twigs: ${JSON.stringify(traced)}`);
      // With the points hidden, the tree is still there, and the points' pixels change.
      await click(page, "scan:points");
      s = await until(page, (x) => x.scan?.shown === false);
      await page.waitForTimeout(300);
      const bare = await measure(page, await shoot(page, view, `scan-${backend}-tree-only.png`), tracedPng);
      assert.ok(bare.bark > 300, `the tree without its points: ${JSON.stringify(bare)}`);
      assert.ok(bare.changed > 0.002, `the points were drawn: ${(bare.changed * 100).toFixed(2)} % of the view changed`);
      log(`three strokes traced (${backend}): ${JSON.stringify(s.scan)}, ${s.branches} branches`);

      // The export: a valid .glb.
      const glb = Buffer.from(await page.evaluate(() => {
        const bytes = window.treesketch.exportGlb("plain");
        let text = "";
        for (let i = 0; i < bytes.length; i += 0x8000) text += String.fromCharCode(...bytes.subarray(i, i + 0x8000));
        return btoa(text);
      }), "base64");
      const report = await validateBytes(glb, "traced.glb");
      assert.equal(report.numErrors, 0, `the traced tree's .glb is valid: ${JSON.stringify(report.messages.slice(0, 5))}`);
      assert.equal(report.numWarnings, 0, JSON.stringify(report.messages.slice(0, 5)));
      assert.ok(report.info.materialCount >= 2, `bark and leaf materials: ${JSON.stringify(report.info)}`);
      log(`exported (${backend}): ${glb.length} bytes, valid`);

      // After a reload the drawing is kept; the scan is not stored, so it asks for it.
      await page.reload();
      await page.waitForFunction(() => window.treesketch && JSON.parse(window.treesketch.stats()).frames > 0, null, { timeout: 60_000 });
      s = await until(page, (x) => x.strokes === 3);
      assert.equal(s.strokes, 3, "the trace strokes survive a reload");
      assert.match(s.error ?? "", /tree\.xyz/, `it names the scan to open again: ${s.error}`);
      // Dropped on the view, the scan opens again as a new trace document (undo keeps
      // the strokes one step away).
      await page.evaluate((text) => {
        const dt = new DataTransfer();
        dt.items.add(new File([text], "tree.xyz", { type: "text/plain" }));
        const c = document.querySelector("canvas");
        for (const kind of ["dragenter", "dragover", "drop"]) {
          c.dispatchEvent(new DragEvent(kind, { dataTransfer: dt, bubbles: true, cancelable: true }));
        }
      }, scan.text);
      s = await until(page, (x) => x.scan?.points === scan.count && x.strokes === 0 && x.triangles > 0);
      assert.equal(s.scan?.points, scan.count, `the dropped scan opened: ${JSON.stringify(s)}`);
      await page.evaluate(() => window.treesketch.undo());
      s = await until(page, (x) => x.strokes === 3 && x.triangles > 0);
      assert.equal(s.strokes, 3, "undo brings the trace strokes back");
      assert.ok(s.triangles > 0 && s.error === null, `and they trace over the scan held again: ${JSON.stringify(s)}`);
      assert.deepEqual(errors, [], "no page errors");
    } finally {
      await close();
    }
  });
}
