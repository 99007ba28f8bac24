// Imports .glb files with three.js's GLTFLoader under node, as a web viewer would, and
// checks that what treesketch wrote comes through: every mesh node as a three.js Mesh,
// materials named bark / leaf with their textures (bark: colour and normal map; leaf:
// colour with alpha, alphaTest 0.5, double-sided), KHR_texture_transform offsets and
// scales on the textures, attribute and triangle counts as the file's accessors give
// them, and the world-space bounds of every mesh (node transforms and quantized
// attributes applied) against the accessors' min/max.
//
// The only stand-in is image decoding: node has no createImageBitmap, so the one given
// here decodes the PNG far enough to prove it intact (signature, every chunk's CRC,
// IHDR, the IDAT stream inflated to exactly the size the header promises, IEND) and
// returns its size. Any warning or error three.js logs while parsing fails the file.
//
// Before the files, three broken copies of the first one (BIN chunk truncated, one byte
// of an embedded PNG flipped, material "bark" renamed) must each fail, so a checker
// that lets everything through cannot pass.
//
// usage: node tests/import-three.mjs FILE_OR_DIR...
// Exits non-zero if any file fails, if a broken copy passes, or if no file was given.
import { readFileSync } from "node:fs";
import { collect } from "./validate-gltf.mjs";
import { crc32, inflateSync } from "node:zlib";
import { Box3, DoubleSide } from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";

// GLTFLoader reads URL from `self`, as in a browser or worker.
globalThis.self ??= globalThis;

/** Decodes a PNG far enough to prove it intact; returns { width, height, channels }. */
export function checkPng(bytes) {
  const sig = [0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a];
  if (bytes.length < 8 || sig.some((b, i) => bytes[i] !== b)) throw new Error("not a PNG signature");
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  let at = 8;
  let header = null;
  const idat = [];
  let ended = false;
  while (at + 12 <= bytes.length && !ended) {
    const len = view.getUint32(at);
    if (at + 12 + len > bytes.length) throw new Error("PNG chunk runs past the end");
    const type = String.fromCharCode(...bytes.subarray(at + 4, at + 8));
    const data = bytes.subarray(at + 8, at + 8 + len);
    if ((crc32(bytes.subarray(at + 4, at + 8 + len)) >>> 0) !== view.getUint32(at + 8 + len)) {
      throw new Error(`PNG chunk ${type}: CRC mismatch`);
    }
    if (type === "IHDR") {
      const d = new DataView(data.buffer, data.byteOffset, data.byteLength);
      header = { width: d.getUint32(0), height: d.getUint32(4), depth: data[8], color: data[9] };
    } else if (type === "IDAT") idat.push(data);
    else if (type === "IEND") ended = true;
    at += 12 + len;
  }
  if (!header || !ended || idat.length === 0) throw new Error("PNG lacks IHDR, IDAT or IEND");
  const channels = { 0: 1, 2: 3, 3: 1, 4: 2, 6: 4 }[header.color];
  if (!channels || header.depth !== 8) throw new Error(`PNG colour type ${header.color}, depth ${header.depth}`);
  const raw = inflateSync(Buffer.concat(idat));
  const rowBytes = 1 + header.width * channels;
  if (raw.length !== header.height * rowBytes) {
    throw new Error(`PNG data is ${raw.length} bytes, the header needs ${header.height * rowBytes}`);
  }
  for (let y = 0; y < header.height; y++) {
    if (raw[y * rowBytes] > 4) throw new Error(`PNG row ${y}: filter ${raw[y * rowBytes]}`);
  }
  return { width: header.width, height: header.height, channels };
}

globalThis.createImageBitmap = async (blob) => {
  const info = checkPng(new Uint8Array(await blob.arrayBuffer()));
  return { ...info, close() {} };
};

/** The JSON chunk of a .glb, and the BIN chunk's length. */
function glbJson(bytes) {
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  if (bytes.length < 20 || view.getUint32(0, true) !== 0x46546c67) throw new Error("not a .glb");
  const jsonLen = view.getUint32(12, true);
  return JSON.parse(new TextDecoder().decode(bytes.subarray(20, 20 + jsonLen)));
}

const COMPONENT_MAX = { 5120: 127, 5121: 255, 5122: 32767, 5123: 65535 };

/** Expected world-space bounds of a node's mesh from its POSITION accessor and transform. */
function expectedBounds(json, node) {
  const prim = json.meshes[node.mesh].primitives[0];
  const a = json.accessors[prim.attributes.POSITION];
  const norm = (v) => (a.normalized ? Math.max(v / COMPONENT_MAX[a.componentType], -1) : v);
  const t = node.translation ?? [0, 0, 0];
  const s = node.scale ?? [1, 1, 1];
  const lo = a.min.map((v, k) => t[k] + s[k] * norm(v));
  const hi = a.max.map((v, k) => t[k] + s[k] * norm(v));
  return { lo, hi };
}

/** Parses one .glb with GLTFLoader and returns a list of problems (empty when it passes). */
export async function importGlb(bytes) {
  const problems = [];
  const json = glbJson(bytes);
  const logged = [];
  const { warn, error } = console;
  console.warn = (...a) => logged.push(a.map(String).join(" "));
  console.error = (...a) => logged.push(a.map(String).join(" "));
  let gltf;
  try {
    const buffer = bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength);
    gltf = await new GLTFLoader().parseAsync(buffer, "");
  } finally {
    console.warn = warn;
    console.error = error;
  }
  for (const m of logged) problems.push(`three.js logged: ${m}`);

  gltf.scene.updateMatrixWorld(true);
  const meshes = new Map();
  gltf.scene.traverse((o) => {
    if (o.isMesh) meshes.set(o.name, o);
  });
  const meshNodes = json.nodes.filter((n) => n.mesh !== undefined);
  if (meshNodes.length === 0) problems.push("the file has no mesh nodes");
  if (meshes.size !== meshNodes.length) problems.push(`${meshes.size} three.js meshes for ${meshNodes.length} mesh nodes`);
  let triangles = 0;
  for (const node of meshNodes) {
    const mesh = meshes.get(node.name);
    if (!mesh) {
      problems.push(`node ${node.name}: no three.js mesh`);
      continue;
    }
    const prim = json.meshes[node.mesh].primitives[0];
    const g = mesh.geometry;
    const count = json.accessors[prim.attributes.POSITION].count;
    for (const [semantic, attr] of [
      ["POSITION", "position"],
      ["NORMAL", "normal"],
      ["TEXCOORD_0", "uv"],
      ["TANGENT", "tangent"],
    ]) {
      const want = prim.attributes[semantic] !== undefined ? count : undefined;
      const got = g.attributes[attr]?.count;
      if (got !== want) problems.push(`${node.name}: ${attr} has ${got} elements, expected ${want}`);
    }
    const indexCount = json.accessors[prim.indices].count;
    if (g.index?.count !== indexCount) problems.push(`${node.name}: ${g.index?.count} indices, expected ${indexCount}`);
    triangles += (g.index?.count ?? 0) / 3;

    // Bounds in world space: node transforms and dequantization applied by three.js.
    const box = new Box3().setFromObject(mesh);
    const got = [box.min.toArray(), box.max.toArray()];
    const instancing = node.extensions?.EXT_mesh_gpu_instancing;
    if (instancing) {
      // One shared template drawn at every instance: three.js must have made an
      // InstancedMesh with one matrix per instance, and the instanced bounds must hold
      // every instance's origin and stay within the template's reach of them.
      const tr = json.accessors[instancing.attributes.TRANSLATION];
      const sc = json.accessors[instancing.attributes.SCALE];
      if (!mesh.isInstancedMesh || mesh.count !== tr.count) {
        problems.push(`${node.name}: ${mesh.isInstancedMesh ? mesh.count : "no"} instances, the file has ${tr.count}`);
      }
      const { lo, hi } = expectedBounds(json, { ...node, translation: undefined, scale: undefined });
      // the farthest a template point can be from the instance origin, rotated and scaled
      const corner = Math.hypot(...lo.map((v, k) => Math.max(Math.abs(v), Math.abs(hi[k]))));
      const reach = corner * Math.max(...(sc?.max ?? [1, 1, 1]));
      const tol = 1e-4 * Math.max(1, ...tr.max.map(Math.abs), ...tr.min.map(Math.abs));
      for (let k = 0; k < 3; k++) {
        const inside = got[0][k] <= tr.min[k] + tol && got[1][k] >= tr.max[k] - tol;
        const near = got[0][k] >= tr.min[k] - reach - tol && got[1][k] <= tr.max[k] + reach + tol;
        if (!inside || !near) {
          problems.push(`${node.name}: instanced bounds ${JSON.stringify(got)} do not fit translations ${JSON.stringify([tr.min, tr.max])} ± ${reach}`);
          break;
        }
      }
    } else {
      const { lo, hi } = expectedBounds(json, node);
      const tol = 1e-4 * Math.max(1, ...hi.map(Math.abs), ...lo.map(Math.abs));
      if ([lo, hi].some((e, i) => e.some((v, k) => Math.abs(v - got[i][k]) > tol))) {
        problems.push(`${node.name}: bounds ${JSON.stringify(got)}, expected ${JSON.stringify([lo, hi])}`);
      }
    }

    // Materials and textures.
    const mat = mesh.material;
    const jmat = json.materials[prim.material];
    if (mat.name !== jmat.name) problems.push(`${node.name}: material ${mat.name}, file says ${jmat.name}`);
    const textures = [];
    if (mat.name === "bark") {
      textures.push(["map", jmat.pbrMetallicRoughness?.baseColorTexture, 3], ["normalMap", jmat.normalTexture, 3]);
      if (mat.side === DoubleSide || mat.alphaTest !== 0) problems.push("bark: should be opaque and one-sided");
    } else if (mat.name === "leaf") {
      textures.push(["map", jmat.pbrMetallicRoughness?.baseColorTexture, 4]);
      if (mat.alphaTest !== 0.5 || mat.side !== DoubleSide) {
        problems.push(`leaf: alphaTest ${mat.alphaTest}, side ${mat.side}; expected 0.5 and double-sided`);
      }
    } else problems.push(`${node.name}: material ${mat.name} is neither bark nor leaf`);
    for (const [slot, info, channels] of textures) {
      const tex = mat[slot];
      if (!tex || !info) {
        problems.push(`${mat.name}: no ${slot}`);
        continue;
      }
      if (!(tex.image?.width > 0) || tex.image.channels !== channels) {
        problems.push(`${mat.name}.${slot}: image ${JSON.stringify(tex.image)}, expected ${channels} channels`);
      }
      const tt = info.extensions?.KHR_texture_transform;
      const offset = tt?.offset ?? [0, 0];
      const scale = tt?.scale ?? [1, 1];
      const near = (a, b) => a.every((v, k) => Math.abs(v - b[k]) <= 1e-6 * Math.max(1, Math.abs(b[k])));
      if (!near(tex.offset.toArray(), offset) || !near(tex.repeat.toArray(), scale)) {
        problems.push(`${mat.name}.${slot}: offset/repeat ${tex.offset.toArray()}/${tex.repeat.toArray()}, file says ${offset}/${scale}`);
      }
    }
  }
  const fileTriangles = meshNodes.reduce((n, node) => n + json.accessors[json.meshes[node.mesh].primitives[0].indices].count / 3, 0);
  if (triangles !== fileTriangles) problems.push(`${triangles} triangles, the file has ${fileTriangles}`);
  return { problems, triangles, meshes: meshes.size };
}

/** Broken copies of a good file, each of which must fail. */
function brokenCopies(bytes) {
  const json = glbJson(bytes);
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  const binStart = 20 + view.getUint32(12, true) + 8;
  const truncated = bytes.slice(0, binStart + Math.floor((bytes.length - binStart) / 2));
  const png = bytes.slice();
  const image = json.bufferViews[json.images[0].bufferView];
  png[binStart + (image.byteOffset ?? 0) + Math.floor(image.byteLength / 2)] ^= 0xff;
  const renamed = bytes.slice();
  const text = new TextDecoder().decode(renamed.subarray(20, binStart - 8)).replace('"name":"bark"', '"name":"bork"');
  renamed.set(new TextEncoder().encode(text), 20);
  return [
    ["BIN chunk truncated", truncated],
    ["embedded PNG corrupted", png],
    ["material bark renamed", renamed],
  ];
}

async function fails(bytes) {
  try {
    return (await importGlb(bytes)).problems.length > 0;
  } catch {
    return true;
  }
}

if (import.meta.url === `file://${process.argv[1]}`) {
  const files = collect(process.argv.slice(2));
  if (files.length === 0) {
    console.error("import-three: no .glb files given");
    process.exit(2);
  }
  let bad = 0;
  for (const [what, copy] of brokenCopies(new Uint8Array(readFileSync(files[0])))) {
    const ok = await fails(copy);
    console.log(`${ok ? "ok  " : "FAIL"} broken copy of ${files[0]} (${what}) ${ok ? "is rejected" : "passed"}`);
    if (!ok) bad++;
  }
  for (const f of files) {
    let r;
    try {
      r = await importGlb(new Uint8Array(readFileSync(f)));
    } catch (e) {
      r = { problems: [`GLTFLoader failed: ${e?.message ?? e}`], triangles: 0, meshes: 0 };
    }
    const ok = r.problems.length === 0;
    console.log(`${ok ? "ok  " : "FAIL"} ${f}: ${r.meshes} meshes, ${r.triangles} triangles`);
    for (const p of r.problems.slice(0, 20)) console.log(`     ${p}`);
    if (!ok) bad++;
  }
  console.log(`import-three: ${files.length} files, ${bad} failures`);
  process.exit(bad === 0 ? 0 : 1);
}
