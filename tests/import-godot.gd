# Checks every .glb in a Godot project after Godot's own glTF importer has imported it
# (run tests/import-godot.sh, which makes the project and runs the import): each mesh
# node became a MeshInstance with the file's triangle count, world-space bounds and unit
# normals, with the materials "bark" and "leaf" carrying their albedo textures (the leaf
# alpha-scissored). Files that require an extension Godot 3's importer does not
# implement are reported and skipped (it loads them regardless of the requirement).
#
# usage: godot3-server --path PROJECT -s tests/import-godot.gd
extends SceneTree

var problems = []


func u32(b, at):
	return b[at] | (b[at + 1] << 8) | (b[at + 2] << 16) | (b[at + 3] << 24)


func glb_json(path):
	var f = File.new()
	if f.open(path, File.READ) != OK:
		return null
	var b = f.get_buffer(f.get_len())
	f.close()
	if b.size() < 20 or b.subarray(0, 3).get_string_from_ascii() != "glTF":
		return null
	var n = u32(b, 12)
	return JSON.parse(b.subarray(20, 20 + n - 1).get_string_from_utf8()).result


func expected(doc):
	var out = {}
	var comp_max = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0}
	for node in doc["nodes"]:
		if not node.has("mesh"):
			continue
		var prim = doc["meshes"][int(node["mesh"])]["primitives"][0]
		var acc = doc["accessors"][int(prim["attributes"]["POSITION"])]
		var t = node.get("translation", [0, 0, 0])
		var s = node.get("scale", [1, 1, 1])
		var lo = Vector3()
		var hi = Vector3()
		for k in range(3):
			var a = float(acc["min"][k])
			var z = float(acc["max"][k])
			if acc.get("normalized", false):
				a = max(a / comp_max[int(acc["componentType"])], -1.0)
				z = max(z / comp_max[int(acc["componentType"])], -1.0)
			lo[k] = t[k] + s[k] * a
			hi[k] = t[k] + s[k] * z
		var tris = int(doc["accessors"][int(prim["indices"])]["count"]) / 3
		out[node["name"]] = [tris, lo, hi]
	return out


func find_meshes(node, out):
	if node is MeshInstance:
		out[node.name] = node
	for c in node.get_children():
		find_meshes(c, out)


func check(path):
	var doc = glb_json(path)
	if doc == null:
		return ["not a readable .glb"]
	if doc.has("extensionsRequired"):
		return "skip"
	var scene = load(path)
	if scene == null:
		return ["Godot did not import it"]
	var root = scene.instance()
	get_root().add_child(root)
	var meshes = {}
	find_meshes(root, meshes)
	var want = expected(doc)
	var out = []
	if meshes.size() != want.size():
		out.append("%d MeshInstances for %d mesh nodes" % [meshes.size(), want.size()])
	for name in want:
		if not meshes.has(name):
			out.append("no MeshInstance %s" % name)
			continue
		var mi = meshes[name]
		var m = mi.mesh
		var tris = 0
		for s in range(m.get_surface_count()):
			var arrays = m.surface_get_arrays(s)
			tris += arrays[Mesh.ARRAY_INDEX].size() / 3
			var n = arrays[Mesh.ARRAY_NORMAL]
			for i in range(0, n.size(), max(1, n.size() / 50)):
				if abs(n[i].length() - 1.0) > 0.02:
					out.append("%s: normal %d has length %f" % [name, i, n[i].length()])
					break
			var mat = m.surface_get_material(s)
			if mat == null:
				out.append("%s: surface %d has no material" % [name, s])
			else:
				if mat.albedo_texture == null:
					out.append("%s: material %s has no albedo texture" % [name, mat.resource_name])
				if mat.resource_name == "leaf" and not mat.params_use_alpha_scissor:
					out.append("leaf: not alpha-scissored")
		if tris != want[name][0]:
			out.append("%s: %d triangles, the file has %d" % [name, tris, want[name][0]])
		var box = mi.global_transform.xform(m.get_aabb())
		var lo = want[name][1]
		var hi = want[name][2]
		var tol = 1e-3 * max(1.0, max(lo.abs().max_axis(), hi.abs().max_axis()))
		if (box.position - lo).length() > tol or (box.end - hi).length() > tol:
			out.append("%s: bounds %s..%s, expected %s..%s" % [name, box.position, box.end, lo, hi])
	var names = []
	for mi in meshes.values():
		for s in range(mi.mesh.get_surface_count()):
			var mat = mi.mesh.surface_get_material(s)
			if mat:
				names.append(mat.resource_name)
	if not "bark" in names:
		out.append("no material named bark (found %s)" % [names])
	if want.has("leaves") and not "leaf" in names:
		out.append("no material named leaf (found %s)" % [names])
	root.queue_free()
	return out


func _init():
	var dir = Directory.new()
	var files = []
	if dir.open("res://") == OK:
		dir.list_dir_begin(true, true)
		var f = dir.get_next()
		while f != "":
			if f.ends_with(".glb"):
				files.append(f)
			f = dir.get_next()
	files.sort()
	var bad = 0
	var skipped = 0
	for f in files:
		var r = check("res://" + f)
		if typeof(r) == TYPE_STRING:
			skipped += 1
			print("skip %s: requires %s, which Godot %s's importer does not implement" % [f, glb_json("res://" + f)["extensionsRequired"], Engine.get_version_info()["string"]])
		elif r.size() > 0:
			bad += 1
			print("FAIL %s" % f)
			for p in r:
				print("     %s" % p)
		else:
			print("ok   %s" % f)
	print("import-godot: %d files, %d failures, %d skipped for a required extension" % [files.size(), bad, skipped])
	if files.size() == skipped:
		print("import-godot: no file was imported")
	if files.size() == skipped or bad > 0:
		OS.exit_code = 1
	quit()
