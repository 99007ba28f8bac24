// Validates .glb files with the Khronos glTF validator (npm gltf-validator).
// usage: node tests/validate-gltf.mjs [--expect LIST] FILE_OR_DIR...
//   --expect LIST: a file naming, one per line, every .glb the inputs must hold (the
//   files the tests promise to export); a missing one or one not on the list fails.
// Exits non-zero if any file has an error or a warning, if no file was given, or if the
// files are not those promised.
import { readFileSync, readdirSync, statSync } from "node:fs";
import { basename, join } from "node:path";
import validator from "gltf-validator";

export async function validateBytes(bytes, name) {
  const report = await validator.validateBytes(new Uint8Array(bytes), {
    maxIssues: 100,
    externalResourceFunction: () => Promise.reject(new Error("external resources are not allowed")),
  });
  const { numErrors, numWarnings, messages } = report.issues;
  return { name, numErrors, numWarnings, messages, info: report.info };
}

/** The .glb files of `paths`: files as given, directories' .glb files sorted by name. */
export function collect(paths) {
  const files = [];
  for (const p of paths) {
    if (statSync(p).isDirectory()) {
      for (const f of readdirSync(p).sort()) if (f.endsWith(".glb")) files.push(join(p, f));
    } else files.push(p);
  }
  return files;
}

if (import.meta.url === `file://${process.argv[1]}`) {
  const args = process.argv.slice(2);
  const at = args.indexOf("--expect");
  const promised = at < 0 ? null : readFileSync(args.splice(at, 2)[1], "utf8").split("\n").map((l) => l.trim()).filter((l) => l && !l.startsWith("#"));
  const files = collect(args);
  if (files.length === 0) {
    console.error("validate-gltf: no .glb files given");
    process.exit(2);
  }
  if (promised) {
    const names = new Set(files.map((f) => basename(f)));
    const missing = promised.filter((n) => !names.has(n));
    const extra = [...names].filter((n) => !promised.includes(n));
    for (const n of missing) console.log(`FAIL ${n}: promised, not exported`);
    for (const n of extra) console.log(`FAIL ${n}: exported, not on the list of promised files`);
    if (missing.length || extra.length) {
      console.log(`validate-gltf: ${promised.length} files promised, ${names.size} found, ${missing.length} missing, ${extra.length} not promised`);
      process.exit(1);
    }
    console.log(`validate-gltf: all ${promised.length} promised files are here`);
  }
  let bad = 0;
  for (const f of files) {
    const r = await validateBytes(readFileSync(f), f);
    const ok = r.numErrors === 0 && r.numWarnings === 0;
    console.log(`${ok ? "ok  " : "FAIL"} ${f}: ${r.numErrors} errors, ${r.numWarnings} warnings, ${r.info?.totalTriangleCount ?? "?"} triangles`);
    for (const m of r.messages.filter((m) => m.severity <= 1)) console.log(`     ${m.code} ${m.pointer ?? ""}: ${m.message}`);
    if (!ok) bad++;
  }
  console.log(`validate-gltf: ${files.length - bad} passed, ${bad} failed`);
  process.exit(bad === 0 ? 0 : 1);
}
