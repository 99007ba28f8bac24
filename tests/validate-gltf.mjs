// Validates .glb files with the Khronos glTF validator (npm gltf-validator).
// usage: node tests/validate-gltf.mjs FILE_OR_DIR...
// Exits non-zero if any file has an error or a warning, or if no file was given.
import { readFileSync, readdirSync, statSync } from "node:fs";
import { join } from "node:path";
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
  const files = collect(process.argv.slice(2));
  if (files.length === 0) {
    console.error("validate-gltf: no .glb files given");
    process.exit(2);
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
