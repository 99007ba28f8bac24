// A small static file server for the built app (dist/), bound to 127.0.0.1.
// usage: node scripts/serve.mjs DIR PORT
//
// Pages go out with a strict Content-Security-Policy (`CSP` below).
//
// Text and the .wasm are sent compressed when the browser accepts it: Brotli (quality 5,
// under a second for the 8.5 MB .wasm, then kept) or else gzip, each file compressed once
// per version (path, size and modification time) and kept in memory. The .wasm goes out
// as `application/wasm`, so the module's `init()` compiles it while it downloads
// (`WebAssembly.instantiateStreaming`, which takes a compressed response: the browser
// decodes it first).
import { createServer } from "node:http";
import { readFile, stat } from "node:fs/promises";
import { extname, join, normalize, resolve } from "node:path";
import { brotliCompress, gzip, constants } from "node:zlib";
import { promisify } from "node:util";

const types = {
  ".html": "text/html; charset=utf-8",
  ".js": "text/javascript; charset=utf-8",
  ".mjs": "text/javascript; charset=utf-8",
  ".wasm": "application/wasm",
  ".json": "application/json",
  ".png": "image/png",
  ".glb": "model/gltf-binary",
  ".css": "text/css",
  ".txt": "text/plain; charset=utf-8",
};

/**
 * The policy every page is sent with: scripts only from this origin (no inline script,
 * no `eval`), WebAssembly compiled from them (`'wasm-unsafe-eval'`), no plugins and no
 * `<base>`. The app and the widget run under it, as on a page that is strict.
 */
export const CSP = "script-src 'self' 'wasm-unsafe-eval'; object-src 'none'; base-uri 'none'";

/** Types worth compressing (PNGs already are). */
const compressible = new Set([".html", ".js", ".mjs", ".wasm", ".json", ".glb", ".css", ".txt"]);

const encoders = {
  br: (body) => promisify(brotliCompress)(body, { params: { [constants.BROTLI_PARAM_QUALITY]: 5 } }),
  gzip: (body) => promisify(gzip)(body, { level: 6 }),
};

/** The encoding to send for an `accept-encoding` header: `br`, `gzip` or `null`. */
export function negotiate(accept) {
  const offered = new Map();
  for (const part of (accept ?? "").split(",")) {
    const [name, ...params] = part.trim().toLowerCase().split(";");
    const q = params.map((p) => p.trim()).find((p) => p.startsWith("q="));
    offered.set(name, q ? Number(q.slice(2)) : 1);
  }
  for (const enc of ["br", "gzip"]) {
    const q = offered.get(enc) ?? offered.get("*") ?? 0;
    if (q > 0) return enc;
  }
  return null;
}

/** Serves `dir` on 127.0.0.1:`port` (0 picks a free port); resolves to the server. */
export function start(dir, port) {
  const root = resolve(dir);
  // (path, size, mtime, encoding) → the compressed body, or the promise of it.
  const cache = new Map();
  const server = createServer(async (req, res) => {
    try {
      const url = new URL(req.url, "http://127.0.0.1");
      let path = normalize(join(root, decodeURIComponent(url.pathname)));
      if (!path.startsWith(root)) throw new Error("outside root");
      let info = await stat(path);
      if (info.isDirectory()) {
        path = join(path, "index.html");
        info = await stat(path);
      }
      const ext = extname(path);
      const headers = { "content-type": types[ext] ?? "application/octet-stream", "cache-control": "no-cache" };
      if (ext === ".html") headers["content-security-policy"] = CSP;
      const enc = compressible.has(ext) && info.size > 1024 ? negotiate(req.headers["accept-encoding"]) : null;
      let body;
      if (enc) {
        const key = `${path}\0${info.size}\0${info.mtimeMs}\0${enc}`;
        if (!cache.has(key)) {
          for (const k of cache.keys()) if (k.startsWith(`${path}\0`) && k.endsWith(`\0${enc}`)) cache.delete(k);
          const made = readFile(path).then(encoders[enc]);
          made.catch(() => cache.delete(key));
          cache.set(key, made);
        }
        body = await cache.get(key);
        headers["content-encoding"] = enc;
      } else {
        body = await readFile(path);
      }
      if (compressible.has(ext)) headers.vary = "accept-encoding";
      headers["content-length"] = body.length;
      res.writeHead(200, headers);
      res.end(req.method === "HEAD" ? undefined : body);
    } catch {
      res.writeHead(404, { "content-type": "text/plain" });
      res.end("not found");
    }
  });
  return new Promise((ok, fail) => {
    server.once("error", fail);
    server.listen(port, "127.0.0.1", () => ok(server));
  });
}

if (import.meta.url === `file://${process.argv[1]}`) {
  const server = await start(process.argv[2] ?? "dist", Number(process.argv[3] ?? 8080));
  console.log(`treesketch is served at http://127.0.0.1:${server.address().port}/`);
}
