# Imports every exported .glb with Blender's own glTF importer (headless) and checks
# what an artist would see: mesh objects for the branches and the leaves, materials
# named "bark" and "leaf" with their image textures packed, triangle counts and
# world-space bounds matching the file's accessors. Files that require an extension
# this Blender's importer does not have must be refused with an error naming it.
#
# usage: blender -b --factory-startup --python tests/import-blender.py -- DIR_OR_FILE...
# Exits non-zero if any file fails, if none was given, or if every one was refused.

import json
import os
import struct
import sys

import bpy
import numpy

# Debian 12's Blender 3.4 glTF add-on still uses `numpy.bool`, which Debian 12's NumPy
# 1.24 no longer has; restore the alias (it was `bool` itself) so the add-on can run.
if not hasattr(numpy, "bool"):
    numpy.bool = bool

args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []


def glb_json(path):
    with open(path, "rb") as f:
        data = f.read()
    if data[:4] != b"glTF":
        raise ValueError("not a .glb")
    n = struct.unpack_from("<I", data, 12)[0]
    return json.loads(data[20:20 + n])


def collect(paths):
    files = []
    for p in paths:
        if os.path.isdir(p):
            files += [os.path.join(p, f) for f in sorted(os.listdir(p)) if f.endswith(".glb")]
        else:
            files.append(p)
    return files


def expected(doc):
    """Triangles and world bounds per mesh node, from the file's accessors."""
    out = {}
    for node in doc["nodes"]:
        if "mesh" not in node:
            continue
        prim = doc["meshes"][node["mesh"]]["primitives"][0]
        acc = doc["accessors"][prim["attributes"]["POSITION"]]
        comp_max = {5120: 127, 5121: 255, 5122: 32767, 5123: 65535}
        norm = (lambda v: max(v / comp_max[acc["componentType"]], -1.0)) if acc.get("normalized") else (lambda v: v)
        t = node.get("translation", [0, 0, 0])
        s = node.get("scale", [1, 1, 1])
        lo = [t[k] + s[k] * norm(acc["min"][k]) for k in range(3)]
        hi = [t[k] + s[k] * norm(acc["max"][k]) for k in range(3)]
        tris = doc["accessors"][prim["indices"]]["count"] // 3
        out[node["name"]] = (tris, lo, hi)
    return out


def check(path):
    doc = glb_json(path)
    problems = []
    bpy.ops.wm.read_factory_settings(use_empty=True)
    try:
        result = bpy.ops.import_scene.gltf(filepath=path)
    except RuntimeError as e:
        msg = str(e)
        required = doc.get("extensionsRequired", [])
        if required and any(ext in msg for ext in required):
            return None, f"refused: requires {', '.join(required)} (not in Blender {bpy.app.version_string}'s importer)"
        return [f"import failed: {msg.strip().splitlines()[-1] if msg.strip() else msg}"], None
    if result != {"FINISHED"}:
        return [f"import returned {result}"], None
    want = expected(doc)
    meshes = {o.name: o for o in bpy.data.objects if o.type == "MESH"}
    if len(meshes) != len(want):
        problems.append(f"{len(meshes)} mesh objects for {len(want)} mesh nodes")
    depsgraph = bpy.context.evaluated_depsgraph_get()
    for name, (tris, lo, hi) in want.items():
        obj = meshes.get(name)
        if obj is None:
            problems.append(f"no object {name}")
            continue
        me = obj.evaluated_get(depsgraph).to_mesh()
        me.calc_loop_triangles()
        if len(me.loop_triangles) != tris:
            problems.append(f"{name}: {len(me.loop_triangles)} triangles, the file has {tris}")
        # Blender is Z up: glTF (x, y, z) comes in as (x, -z, y).
        world = [obj.matrix_world @ v.co for v in me.vertices]
        got_lo = [min(p[k] for p in world) for k in range(3)]
        got_hi = [max(p[k] for p in world) for k in range(3)]
        want_lo = [lo[0], -hi[2], lo[1]]
        want_hi = [hi[0], -lo[2], hi[1]]
        tol = 1e-3 * max(1.0, *[abs(v) for v in want_lo + want_hi])
        if any(abs(a - b) > tol for a, b in zip(got_lo + got_hi, want_lo + want_hi)):
            problems.append(f"{name}: bounds {got_lo} {got_hi}, expected {want_lo} {want_hi}")
        obj.evaluated_get(depsgraph).to_mesh_clear()
    mats = {m.name: m for m in bpy.data.materials}
    wanted = ["bark"] + (["leaf"] if "leaves" in want else [])
    for name in wanted:
        if name not in mats:
            problems.append(f"no material named {name} (found {sorted(mats)})")
    for jm in doc.get("materials", []):
        m = mats.get(jm["name"])
        if m is None:
            problems.append(f"material {jm['name']} missing")
            continue
        images = [n.image for n in m.node_tree.nodes if n.type == "TEX_IMAGE" and n.image]
        if not images:
            problems.append(f"material {jm['name']}: no image texture")
        for img in images:
            if not img.packed_file or img.size[0] == 0:
                problems.append(f"material {jm['name']}: image {img.name} not packed or empty")
        if jm.get("alphaMode") == "MASK" and m.blend_method not in ("CLIP", "HASHED"):
            problems.append(f"material {jm['name']}: blend {m.blend_method}, expected alpha clip")
    tris = sum(t for t, _, _ in want.values())
    return problems, f"{len(meshes)} meshes, {tris} triangles, materials {sorted(mats)}"


files = collect(args)
if not files:
    print("import-blender: no .glb files given")
    sys.exit(2)
bad = 0
refused = 0
for f in files:
    problems, info = check(f)
    if problems is None:
        refused += 1
        print(f"skip {f}: {info}")
    elif problems:
        bad += 1
        print(f"FAIL {f}")
        for p in problems:
            print(f"     {p}")
    else:
        print(f"ok   {f}: {info}")
print(f"import-blender: {len(files)} files, {bad} failures, {refused} refused for a required extension")
if refused == len(files):
    print("import-blender: no file was imported")
sys.exit(1 if bad or refused == len(files) else 0)
