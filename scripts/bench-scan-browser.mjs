// A laser scan in the browser, timed as a person waits on it: the built app (dist/) in
// headless Chromium, a synthetic scan of about a million points (a 10 m tree: a trunk,
// eight limbs and 24 branches, points all round their bark with 5 mm of noise, as a
// binary PLY of 12 MB) opened through the widget API, one trace stroke drawn over its
// trunk with real pointer events, then the view orbited with its points drawn.
//
// Prints, in milliseconds: the open (read, placed, indexed and traced automatically, one
// call on the page's thread), of it the build by stage (the automatic trace is `grow`,
// the twigs `passes`) and the rest (reading, placing, indexing); the first frame after
// (the points uploaded); the trace stroke's build by stage; and the main thread's
// animation-frame callbacks and the intervals between frames while orbiting (the GPU's
// own time is in another process on WebGPU, so the intervals are the honest figure).
// Not part of the tests: timings belong in benchmarks.
// usage: node scripts/bench-scan-browser.mjs [WebGPU|WebGL2] [POINTS]   (after scripts/build-web.sh)
import { join, resolve } from "node:path";
import { chromium } from "playwright-core";
import { start } from "./serve.mjs";

const repo = resolve(import.meta.dirname, "..");
const backend = process.argv[2] ?? "WebGPU";
const target = Number(process.argv[3] ?? 1_000_000);
const FLAGS = {
  WebGPU: ["--enable-unsafe-webgpu", "--enable-features=Vulkan", "--use-vulkan=swiftshader", "--use-angle=swiftshader"],
  WebGL2: [],
};

/** The scan as binary PLY bytes, z up, and its trunk (world, y up) for the stroke. */
function scanPly(n) {
  let seed = 3;
  const rand = () => {
    seed = (seed * 1103515245 + 12345) % 2147483648;
    return seed / 2147483648;
  };
  const tubes = [[[0, 0, 0], [0, 8, 0], 0.25]];
  for (let k = 0; k < 8; k++) {
    const a = k * 2.4;
    const h = 3 + k * 0.6;
    const end = [Math.cos(a) * 3, h + 2.5, Math.sin(a) * 3];
    tubes.push([[0, h, 0], end, 0.09]);
    for (let j = 0; j < 3; j++) {
      const t = 0.4 + 0.2 * j;
      const base = [end[0] * t, h + 2.5 * t, end[2] * t];
      tubes.push([base, [base[0] + Math.cos(a + 1 + j) * 1.2, base[1] + 1, base[2] + Math.sin(a + 1 + j) * 1.2], 0.035]);
    }
  }
  const len = ([a, b]) => Math.hypot(b[0] - a[0], b[1] - a[1], b[2] - a[2]);
  const area = tubes.reduce((s, t) => s + 2 * Math.PI * t[2] * len(t), 0);
  const out = [];
  for (const [a, b, r] of tubes) {
    const L = len([a, b]);
    const ax = [0, 1, 2].map((i) => (b[i] - a[i]) / L);
    let u = Math.abs(ax[2]) < 0.9 ? [ax[1], -ax[0], 0] : [1, 0, 0];
    const ul = Math.hypot(...u);
    u = u.map((x) => x / ul);
    const w = [ax[1] * u[2] - ax[2] * u[1], ax[2] * u[0] - ax[0] * u[2], ax[0] * u[1] - ax[1] * u[0]];
    const count = Math.round(((2 * Math.PI * r * L) / area) * n);
    for (let i = 0; i < count; i++) {
      const t = rand();
      const th = rand() * 2 * Math.PI;
      const rr = r + (rand() - 0.5) * 0.01;
      const p = [0, 1, 2].map((k) => a[k] + (b[k] - a[k]) * t + (u[k] * Math.cos(th) + w[k] * Math.sin(th)) * rr);
      out.push(p[0], -p[2], p[1]);
    }
  }
  const header = new TextEncoder().encode(
    `ply\nformat binary_little_endian 1.0\nelement vertex ${out.length / 3}\nproperty float x\nproperty float y\nproperty float z\nend_header\n`,
  );
  const bytes = new Uint8Array(header.length + out.length * 4);
  bytes.set(header);
  bytes.set(new Uint8Array(Float32Array.from(out).buffer), header.length);
  return { bytes, points: out.length / 3 };
}

const scan = scanPly(target);
const server = await start(join(repo, "dist"), 0);
const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
  args: ["--no-sandbox", "--disable-quic", "--no-first-run", ...FLAGS[backend]],
});
try {
  const page = await browser.newPage({ viewport: { width: 1200, height: 800 } });
  await page.goto(`http://127.0.0.1:${server.address().port}/`);
  const stats = async () => JSON.parse(await page.evaluate(() => window.treesketch.stats()));
  const until = async (pred) => {
    for (let i = 0; i < 1200; i++) {
      const s = await stats();
      if (pred(s)) return s;
      await page.waitForTimeout(100);
    }
    throw new Error("timed out waiting for the app");
  };
  await page.waitForFunction(() => window.treesketch && JSON.parse(window.treesketch.stats()).frames > 0, null, {
    timeout: 120_000,
  });
  await page.evaluate(() => window.treesketch.load('{"strokes":[]}'));
  await page.waitForTimeout(1000);
  // The bytes reach the page as base64 (the transfer is not timed), then the open is.
  const b64 = Buffer.from(scan.bytes).toString("base64");
  const opened = await page.evaluate(async (b) => {
    const bytes = Uint8Array.from(atob(b), (c) => c.charCodeAt(0));
    const frames = JSON.parse(window.treesketch.stats()).frames;
    const t = performance.now();
    window.treesketch.openScan("bench.ply", bytes);
    const open = performance.now() - t;
    // The next drawn frame uploads the points.
    await new Promise((resolve) => {
      const wait = () => (JSON.parse(window.treesketch.stats()).frames > frames ? resolve() : requestAnimationFrame(wait));
      requestAnimationFrame(wait);
    });
    return { open, shown: performance.now() - t };
  }, b64);
  const s = await until((x) => x.scan?.points > 0);
  const build = s.buildMs;
  const r = (x) => (x === undefined || x === null ? null : Number(x.toFixed(1)));
  const result = {
    backend,
    points: s.scan.points,
    branches: s.branches,
    triangles: s.triangles,
    open_ms: r(opened.open),
    open_build_ms: r(build),
    open_build_stages_ms: Object.fromEntries(Object.entries(s.stages).map(([k, v]) => [k, r(v)])),
    open_read_place_index_ms: r(opened.open - build),
    open_to_first_frame_ms: r(opened.shown),
  };
  // One trace stroke up the trunk, with real pointer events.
  const box = await page.locator("canvas").boundingBox();
  const at = async (y) => {
    const q = await page.evaluate((yy) => window.treesketch.project(0, yy, 0), y);
    return [box.x + q[0], box.y + q[1]];
  };
  const first = await at(0.3);
  await page.mouse.move(...first);
  await page.mouse.down();
  for (let i = 1; i <= 10; i++) await page.mouse.move(...(await at(0.3 + 0.7 * i)));
  await page.mouse.up();
  const traced = await until((x) => x.strokes === 1 && x.scan?.traceStrokes === 1);
  result.stroke_build_ms = r(traced.buildMs);
  result.stroke_build_stages_ms = Object.fromEntries(Object.entries(traced.stages).map(([k, v]) => [k, r(v)]));
  result.stroke_skipped = traced.scan.skipped;
  // Orbiting with the points drawn: the main thread's frame callbacks, and the
  // intervals between frames.
  const orbitTool = await page.evaluate(() => window.treesketch.widgetRect("tool:orbit"));
  await page.mouse.click(box.x + orbitTool[0] + orbitTool[2] / 2, box.y + orbitTool[1] + orbitTool[3] / 2);
  await page.waitForTimeout(1000);
  const view = await page.evaluate(() => window.treesketch.widgetRect("view"));
  const [cx, cy] = [box.x + view[0] + view[2] / 2, box.y + view[1] + view[3] / 2];
  await browser.startTracing(page, { categories: ["devtools.timeline"] });
  await page.evaluate(() => {
    window.rafTimes = [];
    const tick = (t) => {
      window.rafTimes.push(t);
      if (window.rafTimes.length < 1000) requestAnimationFrame(tick);
    };
    requestAnimationFrame(tick);
  });
  await page.mouse.move(cx, cy);
  await page.mouse.down();
  for (let i = 1; i <= 30; i++) {
    await page.mouse.move(cx - 5 * i, cy);
    await page.waitForTimeout(50);
  }
  await page.mouse.up();
  const rafs = await page.evaluate(() => window.rafTimes.slice());
  const trace = JSON.parse((await browser.stopTracing()).toString("utf8"));
  const events = trace.traceEvents ?? trace;
  const main = events.find((e) => e.name === "thread_name" && e.args?.name === "CrRendererMain");
  const frames = events
    .filter((e) => main && e.pid === main.pid && e.tid === main.tid && e.ph === "X" && e.name === "FireAnimationFrame")
    .map((e) => e.dur / 1000)
    .sort((a, b) => a - b);
  const gaps = rafs.slice(1).map((t, i) => t - rafs[i]).sort((a, b) => a - b);
  const q = (xs, p) => xs[Math.min(xs.length - 1, Math.floor(p * xs.length))];
  result.orbit_frame_callback_ms = { count: frames.length, median: r(q(frames, 0.5)), p90: r(q(frames, 0.9)) };
  result.orbit_frame_interval_ms = { count: gaps.length, median: r(q(gaps, 0.5)), p90: r(q(gaps, 0.9)) };
  console.log(JSON.stringify(result));
} finally {
  await browser.close();
  server.close();
}
