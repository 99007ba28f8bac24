// The app's file server (scripts/serve.mjs): compressed responses where the browser
// accepts them (Brotli, else gzip), the same bytes once decoded, the .wasm as
// application/wasm so that it compiles while it downloads, pages under a strict
// Content-Security-Policy, and nothing outside its folder.
import { test } from "node:test";
import assert from "node:assert/strict";
import { request } from "node:http";
import { mkdtemp, writeFile, mkdir } from "node:fs/promises";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { brotliDecompressSync, gunzipSync } from "node:zlib";
import { CSP, start, negotiate } from "../../scripts/serve.mjs";

function get(port, path, headers = {}) {
  return new Promise((ok, fail) => {
    const req = request({ host: "127.0.0.1", port, path, headers }, (res) => {
      const chunks = [];
      res.on("data", (c) => chunks.push(c));
      res.on("end", () => ok({ status: res.statusCode, headers: res.headers, body: Buffer.concat(chunks) }));
    });
    req.on("error", fail);
    req.end();
  });
}

test("negotiates Brotli, then gzip, then nothing", () => {
  assert.equal(negotiate("gzip, deflate, br, zstd"), "br");
  assert.equal(negotiate("gzip, br;q=0"), "gzip");
  assert.equal(negotiate("identity"), null);
  assert.equal(negotiate(undefined), null);
  assert.equal(negotiate("*"), "br");
  assert.equal(negotiate("*, br;q=0, gzip;q=0"), null);
});

test("serves compressed files that decode to the same bytes", async () => {
  const dir = await mkdtemp(join(tmpdir(), "serve-"));
  await mkdir(join(dir, "pkg"));
  // Incompressible-looking but large: a pseudo-random .wasm, and a repetitive script.
  const wasm = Buffer.alloc(200_000);
  let x = 1;
  for (let i = 0; i < wasm.length; i++) wasm[i] = (x = (x * 1103515245 + 12345) >>> 0) >>> 24 & 0x0f;
  const script = Buffer.from("export const a = 1;\n".repeat(5000));
  await writeFile(join(dir, "pkg", "app_bg.wasm"), wasm);
  await writeFile(join(dir, "index.html"), "<!doctype html><title>t</title>");
  await writeFile(join(dir, "app.js"), script);
  const server = await start(dir, 0);
  const port = server.address().port;
  try {
    const br = await get(port, "/pkg/app_bg.wasm", { "accept-encoding": "gzip, deflate, br" });
    assert.equal(br.status, 200);
    assert.equal(br.headers["content-type"], "application/wasm");
    assert.equal(br.headers["content-encoding"], "br");
    assert.equal(br.headers.vary, "accept-encoding");
    assert.ok(br.body.length < wasm.length * 0.7, `${br.body.length} of ${wasm.length}`);
    assert.deepEqual(brotliDecompressSync(br.body), wasm);
    const gz = await get(port, "/app.js", { "accept-encoding": "gzip" });
    assert.equal(gz.headers["content-encoding"], "gzip");
    assert.ok(gz.body.length < script.length / 20);
    assert.deepEqual(gunzipSync(gz.body), script);
    // Asked again: the kept body, byte for byte.
    assert.deepEqual((await get(port, "/pkg/app_bg.wasm", { "accept-encoding": "br" })).body, br.body);
    const plain = await get(port, "/pkg/app_bg.wasm");
    assert.equal(plain.headers["content-encoding"], undefined);
    assert.deepEqual(plain.body, wasm);
    // A small file goes as it is; the folder's page is its index.html.
    const page = await get(port, "/", { "accept-encoding": "br" });
    assert.equal(page.status, 200);
    assert.equal(page.headers["content-encoding"], undefined);
    assert.match(page.body.toString(), /<title>t<\/title>/);
    // Pages carry the strict policy; scripts need none.
    assert.equal(page.headers["content-security-policy"], CSP);
    assert.match(CSP, /script-src 'self' 'wasm-unsafe-eval'/);
    assert.doesNotMatch(CSP, /unsafe-inline|'unsafe-eval'/);
    assert.equal(gz.headers["content-security-policy"], undefined);
    // A changed file is compressed again.
    const script2 = Buffer.from("export const b = 2;\n".repeat(6000));
    await writeFile(join(dir, "app.js"), script2);
    assert.deepEqual(gunzipSync((await get(port, "/app.js", { "accept-encoding": "gzip" })).body), script2);
    assert.equal((await get(port, "/../../etc/passwd")).status, 404);
    assert.equal((await get(port, "/%2e%2e/%2e%2e/etc/passwd")).status, 404);
    assert.equal((await get(port, "/missing.js")).status, 404);
  } finally {
    server.close();
  }
});
