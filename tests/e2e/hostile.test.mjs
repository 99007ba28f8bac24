// End to end: the hostile corpus (tests/hostile/, its large cases written by make.py)
// through the wasm API in headless Chromium (on WebGPU, then on WebGL2 with its smaller
// buffer limits), as a page that embeds treesketch
// would hand it documents: each case is fetched, opened with `handle.load`, and then
// either built (triangles, no error) or refused (load throws, or the build's error is
// shown with the drawing kept), as expect.json says, the refusal within a second; the
// app keeps answering after every case. L-system files (.ls) are the command line's
// input only and are skipped here.
//
// usage: node --test tests/e2e/   (after scripts/build-web.sh)
import { test } from "node:test";
import assert from "node:assert/strict";
import { execFileSync } from "node:child_process";
import { readFileSync } from "node:fs";
import { join } from "node:path";
import { launch, log, repo } from "./lib.mjs";

const small = join(repo, "tests", "hostile");
const large = join(repo, "target", "hostile");

for (const backend of ["WebGPU", "WebGL2"]) test(`every hostile case is built or refused through the wasm API on ${backend}`, { timeout: 900_000 }, async () => {
  execFileSync("python3", [join(small, "make.py"), large], { stdio: "inherit" });
  // One origin for the app and the corpus: the repository served whole.
  const { browser, base, close } = await launch(backend, repo);
  try {
    const page = await browser.newPage({ viewport: { width: 1000, height: 700 } });
    const errors = [];
    page.on("pageerror", (e) => errors.push(String(e)));
    await page.goto(`${base}/dist/`);
    await page.waitForFunction(() => window.treesketch && JSON.parse(window.treesketch.stats()).frames > 0, null, {
      timeout: 60_000,
    });
    assert.equal(JSON.parse(await page.evaluate(() => window.treesketch.stats())).backend, backend);
    const failures = [];
    let [built, refused, slowest, slowestName] = [0, 0, 0, ""];
    for (const [dir, url] of [[small, `${base}/tests/hostile/`], [large, `${base}/target/hostile/`]]) {
      const expect = JSON.parse(readFileSync(join(dir, "expect.json"), "utf8"));
      for (const [name, either] of Object.entries(expect)) {
        const expected = either.wasm ?? either;
        if (name.endsWith(".ls")) continue;
        const r = await page.evaluate(async (href) => {
          const bytes = new Uint8Array(await (await fetch(href)).arrayBuffer());
          // As a page hands over a file's text: invalid UTF-8 becomes U+FFFD.
          const text = new TextDecoder().decode(bytes);
          const before = JSON.parse(window.treesketch.stats());
          const t0 = performance.now();
          let thrown = null;
          try {
            window.treesketch.load(text);
          } catch (e) {
            thrown = String(e?.message ?? e);
          }
          const ms = performance.now() - t0;
          const s = JSON.parse(window.treesketch.stats());
          return { ms, thrown, s, before };
        }, url + name);
        const outcome = r.thrown === null && r.s.error === null && r.s.triangles > 0 ? "built" : "refused";
        // A document without strokes opens as an empty drawing: nothing to build, and no
        // error to show.
        const message = r.thrown ?? r.s.error ?? (r.s.strokes === 0 ? "an empty drawing" : "");
        if (outcome !== expected) failures.push(`${name}: ${outcome}, expected ${expected}: ${message}`);
        if (outcome === "refused") {
          refused++;
          if (!message) failures.push(`${name}: refused without a message`);
          if (message.includes("\n")) failures.push(`${name}: the message is not one line: ${message}`);
          if (r.ms > 1000) failures.push(`${name}: refused after ${r.ms.toFixed(0)} ms, over 1 s`);
          if (r.ms > slowest) [slowest, slowestName] = [r.ms, name];
          if (r.thrown !== null && r.s.strokes !== r.before.strokes) failures.push(`${name}: a refused document changed the drawing`);
        } else {
          built++;
        }
        log(`${name}: ${outcome} in ${r.ms.toFixed(0)} ms ${message.slice(0, 100)}`);
      }
    }
    log(`wasm on ${backend}: ${built + refused} documents, ${refused} refused, ${built} built; slowest refusal ${slowest.toFixed(0)} ms (${slowestName})`);
    assert.ok(built + refused >= 40, "at least 40 documents");
    assert.deepEqual(failures, []);
    assert.deepEqual(errors, [], "no uncaught page errors");
  } finally {
    await close();
  }
});
