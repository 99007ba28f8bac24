// Helpers for the end-to-end tests: the served app in headless Chromium, driven with
// real pointer events, and its screenshots measured in the page.
import assert from "node:assert/strict";
import { existsSync, mkdirSync, writeFileSync } from "node:fs";
import { join, resolve } from "node:path";
import { chromium } from "playwright-core";
import { start } from "../../scripts/serve.mjs";

export const repo = resolve(import.meta.dirname, "../..");
export const dist = join(repo, "dist");
export const out = join(repo, "target", "e2e");
mkdirSync(out, { recursive: true });

export const BASE_FLAGS = [
  "--no-sandbox", "--disable-quic", "--no-first-run", "--disable-background-networking",
  "--disable-component-update", "--disable-sync",
];
export const BACKENDS = {
  WebGPU: ["--enable-unsafe-webgpu", "--enable-features=Vulkan", "--use-vulkan=swiftshader", "--use-angle=swiftshader"],
  WebGL2: [],
};

/**
 * Serves `root` (the built app by default) on a free port and launches headless
 * Chromium (`$CHROMIUM`, else Debian's) with `backend`'s flags; playwright gives every
 * launch a new empty profile directory. Returns the server, the browser, the served
 * origin (`http://127.0.0.1:PORT`, no trailing slash) and `close`, which closes both.
 * The server is closed when the browser cannot start. Fails first when the app is not
 * built.
 */
export async function launch(backend, root = dist) {
  assert.ok(existsSync(join(dist, "index.html")), "dist/ is built (scripts/build-web.sh)");
  const server = await start(root, 0);
  const base = `http://127.0.0.1:${server.address().port}`;
  let browser;
  try {
    browser = await chromium.launch({
      executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
      args: [...BASE_FLAGS, ...BACKENDS[backend]],
    });
  } catch (e) {
    server.close();
    throw e;
  }
  const close = async () => {
    await browser.close();
    server.close();
  };
  return { server, browser, base, close };
}

/**
 * Measures screenshots in the page (decoding PNGs there is fast; shipping pixels to
 * node is not): the number of bark-coloured pixels in `png`, and, given `previous`, the
 * fraction of pixels that changed by more than 30 in any channel.
 */
export async function measure(page, png, previous) {
  return page.evaluate(async ([b64, prev64]) => {
    const pixels = async (b) => {
      const bytes = Uint8Array.from(atob(b), (c) => c.charCodeAt(0));
      const bmp = await createImageBitmap(new Blob([bytes], { type: "image/png" }));
      const c = new OffscreenCanvas(bmp.width, bmp.height);
      const g = c.getContext("2d", { willReadFrequently: true });
      g.drawImage(bmp, 0, 0);
      return g.getImageData(0, 0, bmp.width, bmp.height).data;
    };
    const a = await pixels(b64);
    let bark = 0;
    let leaf = 0;
    let red = 0;
    for (let i = 0; i < a.length; i += 4) {
      const [r, g, b] = [a[i], a[i + 1], a[i + 2]];
      // brown: redder than blue, green between, not sky or grass
      if (r > b + 20 && g > b && g < r && r < 200) bark++;
      // leaf green: clearly greener than both (the ground's grey-green is not)
      if (g > 30 && g > r * 1.2 && g > b * 1.3) leaf++;
      // autumn red and orange: far redder than both (brown bark is not)
      if (r > 60 && r > g * 1.6 && r > b * 1.6) red++;
    }
    let changed = null;
    if (prev64) {
      const p = await pixels(prev64);
      let n = 0;
      for (let i = 0; i < a.length; i += 4) {
        const d = Math.max(Math.abs(a[i] - p[i]), Math.abs(a[i + 1] - p[i + 1]), Math.abs(a[i + 2] - p[i + 2]));
        if (d > 30) n++;
      }
      changed = n / (a.length / 4);
    }
    return { bark, leaf, red, changed };
  }, [png.toString("base64"), previous ? previous.toString("base64") : null]);
}

export const t0 = Date.now();
export const log = (msg) => console.log(`  [${((Date.now() - t0) / 1000).toFixed(1)} s] ${msg}`);

export async function stats(page) {
  return JSON.parse(await page.evaluate(() => window.treesketch.stats()));
}

/** Polls the stats until `pred` holds, for up to a minute, and returns the last stats:
 * frames are drawn on demand, a software-rendered frame of a dense crown can take
 * seconds, and a click is handled on the next frame. */
export async function until(page, pred) {
  let s;
  const deadline = Date.now() + 60_000;
  do {
    s = await stats(page);
    if (pred(s)) return s;
    await page.waitForTimeout(100);
  } while (Date.now() < deadline);
  return s;
}

export async function rect(page, name) {
  const r = await page.evaluate((n) => window.treesketch.widgetRect(n), name);
  assert.ok(r, `widget ${name} has a rectangle`);
  const box = await page.locator("canvas").boundingBox();
  return { x: box.x + r[0], y: box.y + r[1], w: r[2], h: r[3], cx: box.x + r[0] + r[2] / 2, cy: box.y + r[1] + r[3] / 2 };
}

/** Clicks a widget and waits until the app has drawn the frame that handled the click.
 * The UI reads its input once a frame, and two clicks that arrive within one frame (a
 * software-rendered frame of a dense crown takes seconds on a loaded machine) would be
 * read as one, the first lost. The frame running when the click arrives may not see it,
 * so this waits for two more frames, or 3 s when the app goes idle after one. */
export async function click(page, name) {
  const r = await rect(page, name);
  const frames = async () => {
    try {
      return (await stats(page)).frames;
    } catch {
      return null; // the app is gone (a test that crashes it): nothing to wait for
    }
  };
  const before = await frames();
  await page.mouse.click(r.cx, r.cy);
  await page.waitForTimeout(150);
  if (before === null) return;
  const start = Date.now();
  for (;;) {
    const now = await frames();
    if (now === null || now >= before + 2) return;
    if (now >= before + 1 && Date.now() - start > 3000) return;
    if (Date.now() - start > 60_000) return;
    await page.waitForTimeout(50);
  }
}

/** Draws a stroke through `points` (view-relative pixels) with real mouse events. */
export async function draw(page, view, points, button = "left") {
  await page.mouse.move(view.x + points[0][0], view.y + points[0][1]);
  await page.mouse.down({ button });
  for (let i = 1; i < points.length; i++) {
    await page.mouse.move(view.x + points[i][0], view.y + points[i][1], { steps: 6 });
  }
  await page.mouse.up({ button });
  await page.waitForTimeout(200);
}

export async function shoot(page, view, file) {
  const png = await page.screenshot({ clip: { x: view.x, y: view.y, width: view.w, height: view.h } });
  if (file) writeFileSync(join(out, file), png);
  return png;
}
