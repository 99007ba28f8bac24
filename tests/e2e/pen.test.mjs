// Pen input, as a person with a tablet draws: pen strokes sent through the DevTools
// protocol (pointer type "pen", with a pressure), so the page gets the pointer events a
// tablet's pen gives. The same trunk drawn hard and drawn lightly: the pressure (and the
// pen's tilt) is kept in the document and the hard one is visibly thicker; a mouse
// stroke keeps no pressure and lies between the two. A palm touching the screen while
// the pen draws is ignored, and a finger draws once the pen is up. A fast stroke in a
// slow frame keeps every position the browser coalesced into one event, each with its
// own pressure. One backend: the capture does not depend on it (the radius is the
// core's, tested natively).
//
// usage: node --test tests/e2e/pen.test.mjs   (after scripts/build-web.sh)
import { test } from "node:test";
import assert from "node:assert/strict";
import { click, draw, launch, log, measure, rect, shoot, stats, until } from "./lib.mjs";

test("pen pressure is recorded and sets a drawn branch's radius", { timeout: 300_000 }, async () => {
  const { browser, base, close } = await launch("WebGPU");
  try {
    const page = await browser.newPage({ viewport: { width: 1200, height: 800 } });
    const errors = [];
    page.on("pageerror", (e) => errors.push(String(e)));
    await page.goto(`${base}/`);
    await page.waitForFunction(() => window.treesketch && JSON.parse(window.treesketch.stats()).frames > 0, null, { timeout: 60_000 });
    const view = await rect(page, "view");
    const cdp = await page.context().newCDPSession(page);
    const send = (type, [x, y], extra) =>
      cdp.send("Input.dispatchMouseEvent", { type, x: view.x + x, y: view.y + y, pointerType: "pen", ...extra });
    // A pen stroke through `points` at `force`, tilted `tilt` (degrees, x and y), six
    // moves per segment.
    const pen = async (points, force, [tiltX, tiltY] = [0, 0]) => {
      await send("mouseMoved", points[0], { buttons: 0, force: 0, tiltX, tiltY });
      await send("mousePressed", points[0], { button: "left", buttons: 1, clickCount: 1, force, tiltX, tiltY });
      for (let i = 1; i < points.length; i++) {
        const [a, b] = [points[i - 1], points[i]];
        for (let k = 1; k <= 6; k++) {
          const p = [a[0] + ((b[0] - a[0]) * k) / 6, a[1] + ((b[1] - a[1]) * k) / 6];
          await send("mouseMoved", p, { button: "left", buttons: 1, force, tiltX, tiltY });
        }
      }
      await send("mouseReleased", points.at(-1), { button: "left", buttons: 0, clickCount: 1, force: 0, tiltX, tiltY });
      await page.waitForTimeout(200);
    };
    const cx = view.w / 2;
    const trunk = [[cx, view.h * 0.9], [cx - 2, view.h * 0.6], [cx + 2, view.h * 0.35], [cx, view.h * 0.15]];
    // Draws the trunk on an empty drawing with `how`; the saved stroke and the bark pixels.
    const once = async (name, how) => {
      await click(page, "New");
      await until(page, (x) => x.strokes === 0);
      await how();
      const s = await until(page, (x) => x.strokes === 1);
      assert.equal(s.strokes, 1, `${name}: one stroke recorded: ${JSON.stringify(s)}`);
      await page.waitForTimeout(300);
      const shot = await measure(page, await shoot(page, view, `pen-${name}.png`));
      const stroke = JSON.parse(await page.evaluate(() => window.treesketch.save())).strokes[0];
      return { stroke, bark: shot.bark };
    };
    const firm = await once("firm", () => pen(trunk, 0.95, [30, -15]));
    const light = await once("light", () => pen(trunk, 0.1));
    const mouse = await once("mouse", () => draw(page, view, trunk));
    log(`bark pixels: firm ${firm.bark}, mouse ${mouse.bark}, light ${light.bark}`);
    for (const [name, r, want] of [["firm", firm, 0.95], ["light", light, 0.1]]) {
      const p = r.stroke.pressure;
      assert.ok(Array.isArray(p), `${name}: the pen stroke keeps its pressure: ${JSON.stringify(r.stroke).slice(0, 300)}`);
      assert.equal(p.length, r.stroke.points.length, `${name}: one pressure per point`);
      assert.ok(p.every((v) => Math.abs(v - want) < 0.02), `${name}: pressure ${want} along the stroke: ${JSON.stringify(p)}`);
    }
    assert.equal(mouse.stroke.pressure, undefined, "a mouse stroke keeps no pressure");
    // The pen's tilt is kept too, a pair per point.
    const tilt = firm.stroke.tilt;
    assert.ok(Array.isArray(tilt) && tilt.length === firm.stroke.points.length, `the firm stroke keeps its tilt: ${JSON.stringify(tilt)}`);
    assert.ok(tilt.every(([x, y]) => x === 30 && y === -15), `tilt 30°, -15° along the stroke: ${JSON.stringify(tilt)}`);
    assert.equal(mouse.stroke.tilt, undefined, "a mouse stroke keeps no tilt");
    assert.ok(firm.bark > 1.2 * light.bark, `the firm trunk is thicker: ${firm.bark} against ${light.bark} bark pixels`);
    assert.ok(light.bark < mouse.bark && mouse.bark < firm.bark, `the mouse's trunk lies between: ${light.bark} < ${mouse.bark} < ${firm.bark}`);
    const s = await stats(page);
    assert.equal(s.strokes, 1);

    // A palm resting on the screen while the pen draws: its touch, landing and sliding
    // at the lower right of the view, neither draws nor moves the view.
    const touch = (type, points) =>
      cdp.send("Input.dispatchTouchEvent", {
        type,
        touchPoints: points.map(([x, y], id) => ({ x: view.x + x, y: view.y + y, id, radiusX: 20, radiusY: 20, force: 0.5 })),
      });
    const palmAt = (k) => [view.w * 0.85 - 3 * k, view.h * 0.8 + 2 * k];
    await click(page, "New");
    await until(page, (x) => x.strokes === 0);
    await send("mouseMoved", trunk[0], { buttons: 0, force: 0 });
    await send("mousePressed", trunk[0], { button: "left", buttons: 1, clickCount: 1, force: 0.6 });
    await touch("touchStart", [palmAt(0)]);
    let k = 0;
    for (let i = 1; i < trunk.length; i++) {
      const [a, b] = [trunk[i - 1], trunk[i]];
      for (let j = 1; j <= 6; j++) {
        await send("mouseMoved", [a[0] + ((b[0] - a[0]) * j) / 6, a[1] + ((b[1] - a[1]) * j) / 6], { button: "left", buttons: 1, force: 0.6 });
        await touch("touchMove", [palmAt(++k)]);
      }
    }
    await touch("touchEnd", []);
    await send("mouseReleased", trunk.at(-1), { button: "left", buttons: 0, clickCount: 1, force: 0 });
    const palmed = await until(page, (x) => x.strokes === 1);
    const drawn = JSON.parse(await page.evaluate(() => window.treesketch.save())).strokes;
    assert.equal(drawn.length, 1, `the palm drew nothing: ${JSON.stringify(palmed)}`);
    const xs = drawn[0].points.map((p) => p[0]);
    const mid = drawn[0].points[0][0];
    assert.ok(xs.every((x) => Math.abs(x - mid) < 20), `the pen's stroke has no point of the palm: ${JSON.stringify(drawn[0].points)}`);
    assert.deepEqual(drawn[0].camera, firm.stroke.camera, "the palm did not orbit, pan or zoom the view");
    // With the pen up, a finger draws again.
    await touch("touchStart", [[cx + 120, view.h * 0.5]]);
    for (let j = 1; j <= 8; j++) await touch("touchMove", [[cx + 120 - 8 * j, view.h * 0.5 - 12 * j]]);
    await touch("touchEnd", []);
    await until(page, (x) => x.strokes === 2);
    log("a palm under the pen is ignored; a finger alone draws");

    // A fast stroke in a slow frame: while the page is busy the browser coalesces the
    // pen's moves into one event, and the stroke still keeps every one of them, each
    // with its own pressure.
    await page.evaluate(() => window.treesketch.load('{"strokes":[]}'));
    await until(page, (x) => x.strokes === 0);
    await page.evaluate(() => {
      window.mostCoalesced = 0;
      document.addEventListener("pointermove", (e) => {
        window.mostCoalesced = Math.max(window.mostCoalesced, e.getCoalescedEvents().length);
      }, true);
    });
    const from = [cx - 150, view.h * 0.8];
    const at = (i) => [from[0] + 7 * i, from[1] - 12 * i];
    await send("mouseMoved", from, { buttons: 0, force: 0 });
    await send("mousePressed", from, { button: "left", buttons: 1, clickCount: 1, force: 0.2 });
    await page.waitForTimeout(100);
    const busy = page.evaluate(() => {
      const t = performance.now();
      while (performance.now() - t < 600) { /* a slow frame */ }
    });
    await new Promise((r) => setTimeout(r, 50));
    const moves = [];
    for (let i = 1; i <= 40; i++) moves.push(send("mouseMoved", at(i), { button: "left", buttons: 1, force: 0.2 + 0.015 * i }));
    await busy;
    await Promise.all(moves);
    await page.waitForTimeout(100);
    await send("mouseReleased", at(40), { button: "left", buttons: 0, clickCount: 1, force: 0 });
    await until(page, (x) => x.strokes === 1);
    const most = await page.evaluate(() => window.mostCoalesced);
    assert.ok(most >= 10, `the browser coalesced the moves (at most ${most} in one event)`);
    const fast = JSON.parse(await page.evaluate(() => window.treesketch.save())).strokes[0];
    log(`a fast stroke in a slow frame: ${fast.points.length} points from 41 positions, at most ${most} coalesced in one event`);
    assert.ok(fast.points.length >= 40, `every coalesced position is kept: ${JSON.stringify(fast.points)}`);
    const fp = fast.pressure;
    assert.ok(Array.isArray(fp) && fp.length === fast.points.length, `one pressure per point: ${JSON.stringify(fp)}`);
    assert.ok(fp.every((v, i) => i === 0 || v >= fp[i - 1] - 1e-6) && fp.at(-1) - fp[0] > 0.5,
      `each point keeps its own pressure, 0.2 rising to 0.8: ${JSON.stringify(fp)}`);
    assert.deepEqual(errors, [], "no page errors");
  } finally {
    await close();
  }
});
