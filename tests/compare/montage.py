"""Renders trees (.glb) side by side into one labelled PNG, in Blender's Cycles on the CPU.

usage: blender -b --factory-startup --python tests/compare/montage.py -- \\
           [--samples N] [--tile WxH] [--columns N] [--coverage coverage.json] \\
           OUT.png FILE.glb|FILE.xyz|FILE.ply...

Every tree gets the same scene: a neutral grey ground plane under it, a sun lamp at a
fixed elevation and azimuth, and a plain sky-gradient world. The camera looks at the
front (along glTF's -Z, Blender's +Y) from a slight elevation, with a perspective lens
placed so that the tree's bounding box fills the tile to the same margin, whatever the
tree's size. Leaves are alpha-tested at their material's alphaCutoff, as a glTF viewer
draws them (Blender's importer only sets the cutoff for Eevee).

Tiles are laid out in rows; a new row starts where the files' folder changes (e.g.
ours/ then eztree/). Each tile is labelled with its folder and file name and, with
--coverage (the JSON that tests/compare/check.mjs writes), its leaf-coverage means.
The composition is done in NumPy; the PNG is written with zlib. Exits non-zero on error.

A point cloud (.xyz text, x y z per line, or a binary little-endian PLY of float x y z,
z up) is drawn as small spheres coloured by their depth from the camera (near: warm,
far: cool), placed as treesketch places a scan (its horizontal box centred, its lowest
point on the ground), so that it lines up with the tree traced from it.
"""

import json
import math
import os
import struct
import sys
import tempfile
import time
import warnings
import zlib

import bpy
import numpy as np
from mathutils import Vector

# Debian 12's Blender 3.4 glTF add-on still uses `numpy.bool`, which NumPy 1.24 no longer
# has; restore the alias (it was `bool` itself) so the add-on can run.
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    if not hasattr(np, "bool"):
        np.bool = bool

# ------------------------------------------------------------------ scene constants

SUN_ELEVATION_DEG = 40.0  # above the horizon
SUN_AZIMUTH_DEG = -35.0  # from the camera's view direction, negative: light from the left
SUN_STRENGTH = 3.5
SUN_ANGLE_DEG = 2.0  # angular diameter: slightly soft shadows
SKY_HORIZON = (0.78, 0.80, 0.83)
SKY_ZENITH = (0.36, 0.50, 0.74)
SKY_STRENGTH = 0.9
GROUND_COLOR = (0.42, 0.42, 0.40)
CAMERA_ELEVATION_DEG = 8.0
CAMERA_LENS_MM = 50.0
FILL = 0.86  # the bounding box spans this fraction of the tile's width or height
LABEL_HEIGHT = 40
BACKGROUND = (255, 255, 255)
GROUP_NAMES = {"ours": "ours", "eztree": "EZ-Tree"}
CLOUD_POINT_RADIUS = 0.012  # metres: a scan's points drawn as spheres this size

# ------------------------------------------------------------------ a 5x7 pixel font

FONT = {
    "A": ["01110", "10001", "10001", "11111", "10001", "10001", "10001"],
    "B": ["11110", "10001", "10001", "11110", "10001", "10001", "11110"],
    "C": ["01110", "10001", "10000", "10000", "10000", "10001", "01110"],
    "D": ["11110", "10001", "10001", "10001", "10001", "10001", "11110"],
    "E": ["11111", "10000", "10000", "11110", "10000", "10000", "11111"],
    "F": ["11111", "10000", "10000", "11110", "10000", "10000", "10000"],
    "G": ["01110", "10001", "10000", "10111", "10001", "10001", "01111"],
    "H": ["10001", "10001", "10001", "11111", "10001", "10001", "10001"],
    "I": ["01110", "00100", "00100", "00100", "00100", "00100", "01110"],
    "J": ["00111", "00010", "00010", "00010", "00010", "10010", "01100"],
    "K": ["10001", "10010", "10100", "11000", "10100", "10010", "10001"],
    "L": ["10000", "10000", "10000", "10000", "10000", "10000", "11111"],
    "M": ["10001", "11011", "10101", "10101", "10001", "10001", "10001"],
    "N": ["10001", "10001", "11001", "10101", "10011", "10001", "10001"],
    "O": ["01110", "10001", "10001", "10001", "10001", "10001", "01110"],
    "P": ["11110", "10001", "10001", "11110", "10000", "10000", "10000"],
    "Q": ["01110", "10001", "10001", "10001", "10101", "10010", "01101"],
    "R": ["11110", "10001", "10001", "11110", "10100", "10010", "10001"],
    "S": ["01111", "10000", "10000", "01110", "00001", "00001", "11110"],
    "T": ["11111", "00100", "00100", "00100", "00100", "00100", "00100"],
    "U": ["10001", "10001", "10001", "10001", "10001", "10001", "01110"],
    "V": ["10001", "10001", "10001", "10001", "10001", "01010", "00100"],
    "W": ["10001", "10001", "10001", "10101", "10101", "10101", "01010"],
    "X": ["10001", "10001", "01010", "00100", "01010", "10001", "10001"],
    "Y": ["10001", "10001", "01010", "00100", "00100", "00100", "00100"],
    "Z": ["11111", "00001", "00010", "00100", "01000", "10000", "11111"],
    "0": ["01110", "10001", "10011", "10101", "11001", "10001", "01110"],
    "1": ["00100", "01100", "00100", "00100", "00100", "00100", "01110"],
    "2": ["01110", "10001", "00001", "00010", "00100", "01000", "11111"],
    "3": ["11111", "00010", "00100", "00010", "00001", "10001", "01110"],
    "4": ["00010", "00110", "01010", "10010", "11111", "00010", "00010"],
    "5": ["11111", "10000", "11110", "00001", "00001", "10001", "01110"],
    "6": ["00110", "01000", "10000", "11110", "10001", "10001", "01110"],
    "7": ["11111", "00001", "00010", "00100", "01000", "01000", "01000"],
    "8": ["01110", "10001", "10001", "01110", "10001", "10001", "01110"],
    "9": ["01110", "10001", "10001", "01111", "00001", "00010", "01100"],
    " ": ["00000"] * 7,
    "-": ["00000", "00000", "00000", "11111", "00000", "00000", "00000"],
    ":": ["00000", "01100", "01100", "00000", "01100", "01100", "00000"],
    ".": ["00000", "00000", "00000", "00000", "00000", "01100", "01100"],
    ",": ["00000", "00000", "00000", "00000", "01100", "00100", "01000"],
    "/": ["00000", "00001", "00010", "00100", "01000", "10000", "00000"],
    "(": ["00010", "00100", "01000", "01000", "01000", "00100", "00010"],
    ")": ["01000", "00100", "00010", "00010", "00010", "00100", "01000"],
    "=": ["00000", "00000", "11111", "00000", "11111", "00000", "00000"],
    "_": ["00000", "00000", "00000", "00000", "00000", "00000", "11111"],
    "%": ["11000", "11001", "00010", "00100", "01000", "10011", "00011"],
    "?": ["01110", "10001", "00001", "00010", "00100", "00000", "00100"],
}


def draw_text(canvas, x, y, text, scale=2, color=(40, 40, 40)):
    """Draws text (upper-cased) into an HxWx3 uint8 array, top-left corner at (x, y)."""
    h, w, _ = canvas.shape
    for ch in text.upper():
        glyph = FONT.get(ch, FONT["?"])
        for gy, row in enumerate(glyph):
            for gx, bit in enumerate(row):
                if bit == "1":
                    y0, x0 = y + gy * scale, x + gx * scale
                    if 0 <= y0 and y0 + scale <= h and 0 <= x0 and x0 + scale <= w:
                        canvas[y0:y0 + scale, x0:x0 + scale] = color
        x += 6 * scale


def text_width(text, scale=2):
    return len(text) * 6 * scale - scale


# ------------------------------------------------------------------ PNG output


def write_png(path, rgb):
    """Writes an HxWx3 uint8 array as an 8-bit RGB PNG."""
    h, w, _ = rgb.shape
    raw = np.zeros((h, w * 3 + 1), dtype=np.uint8)
    raw[:, 1:] = rgb.reshape(h, w * 3)

    def chunk(kind, data):
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw.tobytes(), 6)) + chunk(b"IEND", b"")
    with open(path, "wb") as f:
        f.write(png)


# ------------------------------------------------------------------ scene


def reset_scene():
    bpy.ops.wm.read_factory_settings(use_empty=True)


def configure_render(width, height, samples):
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    cycles = scene.cycles
    cycles.device = "CPU"
    cycles.samples = samples
    cycles.use_adaptive_sampling = True
    cycles.adaptive_threshold = 0.03
    denoise = bool(getattr(bpy.app.build_options, "openimagedenoise", False))
    cycles.use_denoising = denoise
    if denoise:
        cycles.denoiser = "OPENIMAGEDENOISE"
    cycles.max_bounces = 4
    cycles.diffuse_bounces = 2
    cycles.glossy_bounces = 1
    cycles.transmission_bounces = 0
    cycles.volume_bounces = 0
    cycles.transparent_max_bounces = 64  # alpha-tested leaves stack deep
    cycles.caustics_reflective = False
    cycles.caustics_refractive = False
    cycles.sample_clamp_indirect = 5.0
    scene.render.resolution_x = width
    scene.render.resolution_y = height
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = False
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_mode = "RGB"
    scene.render.image_settings.color_depth = "8"
    scene.view_settings.view_transform = "Filmic"
    scene.view_settings.look = "Medium Contrast"
    return denoise


def sky_world():
    world = bpy.data.worlds.new("sky")
    bpy.context.scene.world = world
    world.use_nodes = True
    nt = world.node_tree
    nt.nodes.clear()
    coord = nt.nodes.new("ShaderNodeTexCoord")
    sep = nt.nodes.new("ShaderNodeSeparateXYZ")
    ramp = nt.nodes.new("ShaderNodeValToRGB")
    bg = nt.nodes.new("ShaderNodeBackground")
    out = nt.nodes.new("ShaderNodeOutputWorld")
    ramp.color_ramp.elements[0].position = 0.0
    ramp.color_ramp.elements[0].color = (*SKY_HORIZON, 1)
    ramp.color_ramp.elements[1].position = 0.35
    ramp.color_ramp.elements[1].color = (*SKY_ZENITH, 1)
    bg.inputs["Strength"].default_value = SKY_STRENGTH
    nt.links.new(coord.outputs["Generated"], sep.inputs[0])
    nt.links.new(sep.outputs["Z"], ramp.inputs["Fac"])
    nt.links.new(ramp.outputs["Color"], bg.inputs["Color"])
    nt.links.new(bg.outputs["Background"], out.inputs["Surface"])


def sun():
    light = bpy.data.lights.new("sun", type="SUN")
    light.energy = SUN_STRENGTH
    light.angle = math.radians(SUN_ANGLE_DEG)
    obj = bpy.data.objects.new("sun", light)
    bpy.context.scene.collection.objects.link(obj)
    el, az = math.radians(SUN_ELEVATION_DEG), math.radians(SUN_AZIMUTH_DEG)
    # Towards the sun: the camera looks along +Y; the sun stands behind the camera, turned by az.
    to_sun = Vector((math.sin(az), -math.cos(az), 0.0)) * math.cos(el) + Vector((0, 0, math.sin(el)))
    obj.rotation_mode = "QUATERNION"
    obj.rotation_quaternion = to_sun.to_track_quat("Z", "Y")


def ground(z, size):
    mesh = bpy.data.meshes.new("ground")
    h = size / 2
    mesh.from_pydata([(-h, -h, z), (h, -h, z), (h, h, z), (-h, h, z)], [], [(0, 1, 2, 3)])
    obj = bpy.data.objects.new("ground", mesh)
    bpy.context.scene.collection.objects.link(obj)
    mat = bpy.data.materials.new("ground")
    mat.use_nodes = True
    bsdf = mat.node_tree.nodes.get("Principled BSDF")
    bsdf.inputs["Base Color"].default_value = (*GROUND_COLOR, 1)
    bsdf.inputs["Roughness"].default_value = 0.9
    bsdf.inputs["Specular"].default_value = 0.2
    mesh.materials.append(mat)


def alpha_clip_for_cycles():
    """Alpha-tested materials: feed Principled BSDF's Alpha through alpha >= cutoff."""
    for mat in bpy.data.materials:
        if not mat.use_nodes or mat.blend_method != "CLIP":
            continue
        nt = mat.node_tree
        for node in list(nt.nodes):
            if node.type != "BSDF_PRINCIPLED":
                continue
            socket = node.inputs["Alpha"]
            if not socket.is_linked:
                socket.default_value = 1.0 if socket.default_value >= mat.alpha_threshold else 0.0
                continue
            src = socket.links[0].from_socket
            test = nt.nodes.new("ShaderNodeMath")
            test.operation = "LESS_THAN"
            test.inputs[1].default_value = mat.alpha_threshold
            inv = nt.nodes.new("ShaderNodeMath")
            inv.operation = "SUBTRACT"
            inv.inputs[0].default_value = 1.0
            nt.links.new(src, test.inputs[0])
            nt.links.new(test.outputs[0], inv.inputs[1])
            nt.links.new(inv.outputs[0], socket)


def tree_bounds():
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for obj in bpy.context.scene.objects:
        if obj.type != "MESH" or len(obj.data.vertices) == 0:
            continue
        co = np.empty(len(obj.data.vertices) * 3)
        obj.data.vertices.foreach_get("co", co)
        co = co.reshape(-1, 3)
        m = np.array(obj.matrix_world)
        world = co @ m[:3, :3].T + m[:3, 3]
        lo = np.minimum(lo, world.min(axis=0))
        hi = np.maximum(hi, world.max(axis=0))
    if not np.all(np.isfinite(lo)):
        raise RuntimeError("the file has no mesh vertices")
    return lo, hi


def camera(lo, hi, width, height):
    """A perspective camera looking at the front from CAMERA_ELEVATION_DEG, placed so the
    bounding box's projection fills FILL of the tile and is centred (lens shift)."""
    cam_data = bpy.data.cameras.new("camera")
    cam_data.lens = CAMERA_LENS_MM
    cam_data.sensor_fit = "AUTO"
    cam_data.sensor_width = 36.0
    cam = bpy.data.objects.new("camera", cam_data)
    bpy.context.scene.collection.objects.link(cam)
    bpy.context.scene.camera = cam

    el = math.radians(CAMERA_ELEVATION_DEG)
    fwd = np.array([0.0, math.cos(el), -math.sin(el)])
    right = np.array([1.0, 0.0, 0.0])
    up = np.cross(right, fwd)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    centre = (lo + hi) / 2
    radius = float(np.linalg.norm(hi - lo)) / 2 or 1.0
    # AUTO sensor fit: the larger image side spans sensor_width.
    half_big = (cam_data.sensor_width / 2) / cam_data.lens
    half_w = half_big * (1 if width >= height else width / height)
    half_h = half_big * (1 if height >= width else height / width)

    def project(d):
        pos = centre - d * fwd
        rel = corners - pos
        depth = rel @ fwd
        return (rel @ right) / depth, (rel @ up) / depth

    def fits(d):
        x, y = project(d)
        return (x.max() - x.min()) <= 2 * FILL * half_w and (y.max() - y.min()) <= 2 * FILL * half_h

    near, far = radius * 1.01, radius * 1.01
    while not fits(far):
        far *= 2
    for _ in range(60):
        mid = (near + far) / 2
        if fits(mid):
            far = mid
        else:
            near = mid
    d = far
    x, y = project(d)
    # Lens shift is in units of the larger image side.
    cam_data.shift_x = float((x.max() + x.min()) / 2) / (2 * half_big)
    cam_data.shift_y = float((y.max() + y.min()) / 2) / (2 * half_big)
    cam_data.clip_start = d * 0.01
    cam_data.clip_end = d * 200
    pos = centre - d * fwd
    cam.location = Vector(pos.tolist())
    cam.rotation_mode = "QUATERNION"
    cam.rotation_quaternion = Vector((-fwd).tolist()).to_track_quat("Z", "Y")
    return d


def read_cloud(path):
    """The points of a .xyz or binary little-endian float PLY, as an (n, 3) array, z up."""
    if path.lower().endswith(".ply"):
        with open(path, "rb") as f:
            data = f.read()
        end = data.index(b"end_header") + len(b"end_header\n")
        header = data[:end].decode("ascii")
        if "binary_little_endian" not in header or "property float x" not in header:
            raise RuntimeError(f"{path}: only binary little-endian PLY of float x y z is drawn")
        n = int(next(line.split()[2] for line in header.splitlines() if line.startswith("element vertex")))
        pts = np.frombuffer(data, dtype="<f4", count=n * 3, offset=end).reshape(n, 3).astype(np.float64)
        # treesketch's own PLYs (the synthetic scans) are Y up: turn them Z up.
        if "comment treesketch" in header:
            pts = np.stack([pts[:, 0], -pts[:, 2], pts[:, 1]], axis=1)
        return pts
    rows = []
    with open(path) as f:
        for line in f:
            parts = line.replace(",", " ").split()
            if len(parts) >= 3:
                try:
                    rows.append([float(v) for v in parts[:3]])
                except ValueError:
                    continue
    return np.array(rows, dtype=np.float64)


def cloud_object(path, radius):
    """The cloud placed as treesketch places a scan: centre of the horizontal box at the
    origin, lowest point at z = 0 (Blender's z is glTF's y)."""
    pts = read_cloud(path)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pts = pts - np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    mesh = bpy.data.meshes.new("cloud")
    mesh.vertices.add(len(pts))
    mesh.vertices.foreach_set("co", pts.astype(np.float32).ravel())
    mesh.update()
    obj = bpy.data.objects.new("cloud", mesh)
    bpy.context.scene.collection.objects.link(obj)

    mat = bpy.data.materials.new("depth")
    mat.use_nodes = True
    nt = mat.node_tree
    bsdf = nt.nodes["Principled BSDF"]
    cam = nt.nodes.new("ShaderNodeCameraData")
    rng = nt.nodes.new("ShaderNodeMapRange")
    ramp = nt.nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].color = (0.85, 0.22, 0.02, 1.0)
    ramp.color_ramp.elements[1].color = (0.03, 0.12, 0.75, 1.0)
    nt.links.new(cam.outputs["View Z Depth"], rng.inputs["Value"])
    nt.links.new(rng.outputs["Result"], ramp.inputs["Fac"])
    nt.links.new(ramp.outputs["Color"], bsdf.inputs["Base Color"])
    # A little of the colour as emission keeps the depth readable in the shade.
    nt.links.new(ramp.outputs["Color"], bsdf.inputs["Emission"])
    bsdf.inputs["Emission Strength"].default_value = 0.4
    bsdf.inputs["Roughness"].default_value = 0.8
    ng = bpy.data.node_groups.new("points", "GeometryNodeTree")
    ng.inputs.new("NodeSocketGeometry", "Geometry")
    ng.outputs.new("NodeSocketGeometry", "Geometry")
    gin = ng.nodes.new("NodeGroupInput")
    gout = ng.nodes.new("NodeGroupOutput")
    to_points = ng.nodes.new("GeometryNodeMeshToPoints")
    to_points.inputs["Radius"].default_value = radius
    set_mat = ng.nodes.new("GeometryNodeSetMaterial")
    set_mat.inputs["Material"].default_value = mat
    ng.links.new(gin.outputs[0], to_points.inputs["Mesh"])
    ng.links.new(to_points.outputs["Points"], set_mat.inputs["Geometry"])
    ng.links.new(set_mat.outputs["Geometry"], gout.inputs[0])
    obj.modifiers.new("points", "NODES").node_group = ng
    return rng


def render_tree(path, width, height, samples, out_png):
    reset_scene()
    denoise = configure_render(width, height, samples)
    depth = None
    if path.lower().endswith((".xyz", ".txt", ".ply")):
        depth = cloud_object(path, CLOUD_POINT_RADIUS)
    else:
        result = bpy.ops.import_scene.gltf(filepath=path)
        if "FINISHED" not in result:
            raise RuntimeError(f"Blender could not import {path}")
        alpha_clip_for_cycles()
    lo, hi = tree_bounds()
    size = float(np.max(hi - lo))
    ground(float(lo[2]), size * 60)
    sky_world()
    sun()
    d = camera(lo, hi, width, height)
    if depth is not None:
        # Near to far over the cloud's depth along the view (Blender's y).
        half = float(hi[1] - lo[1]) / 2
        depth.inputs["From Min"].default_value = d - half
        depth.inputs["From Max"].default_value = d + half
    bpy.context.scene.render.filepath = out_png
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(out_png)
    px = np.array(img.pixels[:], dtype=np.float32).reshape(height, width, img.channels)
    bpy.data.images.remove(img)
    return (np.clip(px[::-1, :, :3], 0, 1) * 255 + 0.5).astype(np.uint8), denoise


# ------------------------------------------------------------------ labels


def coverage_lookup(path):
    """(folder, file name) → the entry of check.mjs's coverage.json."""
    with open(path) as f:
        report = json.load(f)
    table = {}
    for group in ("ours", "eztree"):
        for e in report.get(group, []):
            if "file" in e:
                table[(os.path.basename(os.path.dirname(e["file"])), os.path.basename(e["file"]))] = e
    return table


def labels_for(path, coverage):
    folder = os.path.basename(os.path.dirname(os.path.abspath(path)))
    name = os.path.splitext(os.path.basename(path))[0].replace("-", " ")
    first = f"{GROUP_NAMES.get(folder, folder)}: {name}"
    second = ""
    e = coverage.get((folder, os.path.basename(path))) if coverage else None
    if e and "mean" in e:
        second = f"cover {e['mean']:.2f}  alpha {e['mean_alpha']:.2f}"
    elif e and "error" in e:
        second = "no coverage"
    return first, second


# ------------------------------------------------------------------ main


def parse_args(argv):
    opts = {"samples": 24, "tile": (320, 400), "columns": 6, "coverage": None}
    files = []
    i = 0
    while i < len(argv):
        a = argv[i]
        if a in ("--samples", "--tile", "--columns", "--coverage"):
            if i + 1 >= len(argv):
                raise SystemExit(f"montage: {a} needs a value")
            v = argv[i + 1]
            if a == "--samples":
                opts["samples"] = int(v)
            elif a == "--columns":
                opts["columns"] = int(v)
            elif a == "--tile":
                w, h = v.lower().split("x")
                opts["tile"] = (int(w), int(h))
            else:
                opts["coverage"] = v
            i += 2
        elif a.startswith("--"):
            raise SystemExit(f"montage: unknown option {a}")
        else:
            files.append(a)
            i += 1
    if len(files) < 2:
        raise SystemExit("usage: blender -b --factory-startup --python tests/compare/montage.py -- "
                         "[--samples N] [--tile WxH] [--columns N] [--coverage FILE] OUT.png FILE.glb...")
    out, glbs = files[0], files[1:]
    if not out.lower().endswith(".png"):
        raise SystemExit(f"montage: the output {out} should be a .png")
    for g in glbs:
        if not os.path.isfile(g):
            raise SystemExit(f"montage: no such file {g}")
    return opts, out, glbs


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    opts, out, glbs = parse_args(argv)
    tw, th = opts["tile"]
    coverage = coverage_lookup(opts["coverage"]) if opts["coverage"] else None

    # Layout: rows of `columns` tiles, a new row where the folder changes.
    placements = []
    row, col, prev = 0, 0, None
    for g in glbs:
        folder = os.path.dirname(os.path.abspath(g))
        if prev is not None and (folder != prev or col >= opts["columns"]):
            row, col = row + 1, 0
        placements.append((row, col))
        col += 1
        prev = folder
    rows = row + 1
    cols = max(c for _, c in placements) + 1
    gap = 8
    cell_h = th + LABEL_HEIGHT
    canvas = np.empty((rows * cell_h + (rows + 1) * gap, cols * tw + (cols + 1) * gap, 3), dtype=np.uint8)
    canvas[:] = BACKGROUND

    t_start = time.time()
    denoised = False
    with tempfile.TemporaryDirectory() as tmp:
        for k, (g, (r, c)) in enumerate(zip(glbs, placements)):
            t0 = time.time()
            tile, denoised = render_tree(os.path.abspath(g), tw, th, opts["samples"], os.path.join(tmp, f"tile{k}.png"))
            y0 = gap + r * (cell_h + gap)
            x0 = gap + c * (tw + gap)
            canvas[y0:y0 + th, x0:x0 + tw] = tile
            first, second = labels_for(g, coverage)
            draw_text(canvas, x0 + 4, y0 + th + 6, first[: tw // 12])
            if second:
                draw_text(canvas, x0 + 4, y0 + th + 6 + 18, second[: tw // 12], color=(90, 90, 90))
            print(f"montage: {g}: {time.time() - t0:.1f} s", flush=True)
    write_png(out, canvas)
    total = time.time() - t_start
    print(f"montage: wrote {out} ({canvas.shape[1]}x{canvas.shape[0]}), {len(glbs)} trees, "
          f"{opts['samples']} samples, denoising {'on' if denoised else 'off (no OpenImageDenoise in this Blender)'}, "
          f"{total:.0f} s", flush=True)


try:
    main()
except SystemExit as e:
    if e.code not in (0, None):
        print(e.code if isinstance(e.code, str) else f"montage: exit {e.code}", file=sys.stderr, flush=True)
        sys.exit(1 if isinstance(e.code, str) else e.code)
except Exception as e:  # noqa: BLE001 - any failure must end Blender with an error
    import traceback

    traceback.print_exc()
    print(f"montage: {e}", file=sys.stderr, flush=True)
    sys.exit(1)
