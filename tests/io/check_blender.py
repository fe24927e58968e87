"""Blender reads taut's OBJ frames, point cache and PLY (tests/io/test_formats.sh).

    blender -b --factory-startup --python-exit-code 1 --python check_blender.py -- DIR FRAMES

Imports every OBJ frame split by object, with each OBJ importer this Blender has, and checks
each object's vertex, edge and face counts and its vertices, edges and faces (through the
positions) against the file. Imports DIR/frame_0000.obj keeping the vertex order, adds a Mesh
Cache modifier on DIR/frames.pc2 (what docs/formats.md tells users to do), and at every frame k
compares the evaluated vertex positions with DIR/frame_000k.obj to float precision. Then imports
each frame's PLY with Blender's PLY importer and compares vertices, faces and rope edges.
Prints "blender check: ok ..." on success; raises (exit 1) on the first failure.
"""
import os
import struct
import sys

import bpy

REL = 1e-6  # the cache is float32: 2^-24 relative, checked at 1e-6


def read_obj(path):
    v, faces, segs = [], [], []
    for line in open(path):
        w = line.split()
        if not w:
            continue
        if w[0] == "v":
            v.append(tuple(float(x) for x in w[1:4]))
        elif w[0] == "f":
            faces.append(tuple(int(x) - 1 for x in w[1:4]))
        elif w[0] == "l":
            ids = [int(x) - 1 for x in w[1:]]
            segs += list(zip(ids, ids[1:]))
    return v, faces, segs


def check(ok, msg):
    if not ok:
        raise RuntimeError("blender check: " + msg)


def same_positions(co, x, where):
    check(len(co) == len(x), "%s: %d vertices, expected %d" % (where, len(co), len(x)))
    for i, (a, b) in enumerate(zip(co, x)):
        for j in range(3):
            check(abs(a[j] - b[j]) <= REL * abs(b[j]) + 1e-30,
                  "%s: vertex %d is %r, taut's frame says %r" % (where, i, tuple(a), b))


def import_obj(path):
    before = set(bpy.data.objects)
    if hasattr(bpy.ops.import_scene, "obj"):
        # Blender <= 3.6: the Python importer; split_mode OFF is "Keep Vert Order" in the UI.
        bpy.ops.import_scene.obj(filepath=path, split_mode='OFF', use_split_objects=False,
                                 use_split_groups=False)
    else:
        # Blender 4: the C++ importer, one object for the whole file.
        bpy.ops.wm.obj_import(filepath=path, use_split_objects=False, use_split_groups=False)
    new = [o for o in bpy.data.objects if o not in before]
    check(len(new) == 1, "importing %s made %d objects, expected one" % (path, len(new)))
    return new[0]


def read_obj_objects(path):
    """name -> (vertices, triangles, segments) per `o` group, with object-local 0-based indices."""
    out, order, nv, first = {}, [], 0, 0
    for line in open(path):
        w = line.split()
        if not w:
            continue
        if w[0] == "o":
            order.append(w[1])
            out[w[1]] = ([], [], [])
            first = nv
        elif w[0] == "v":
            out[order[-1]][0].append(tuple(float(x) for x in w[1:4]))
            nv += 1
        elif w[0] == "f":
            out[order[-1]][1].append(tuple(int(x) - 1 - first for x in w[1:4]))
        elif w[0] == "l":
            ids = [int(x) - 1 - first for x in w[1:]]
            out[order[-1]][2].extend(zip(ids, ids[1:]))
    return out, order


def f32(p):
    return tuple(struct.unpack("<3f", struct.pack("<3f", *p)))


def obj_importers():
    """(label, import function) for each OBJ importer of this Blender, splitting by object."""
    found = []
    if hasattr(bpy.ops.import_scene, "obj"):  # the Python importer (Blender <= 3.6)
        found.append(("import_scene.obj", lambda p: bpy.ops.import_scene.obj(filepath=p, split_mode='ON')))
    if hasattr(bpy.ops.wm, "obj_import"):  # the C++ importer (Blender >= 3.2)
        def cxx(p):
            # Blender 3.x's always splits by `o`; 4.x's has the option (default on).
            if "use_split_objects" in bpy.ops.wm.obj_import.get_rna_type().properties:
                bpy.ops.wm.obj_import(filepath=p, use_split_objects=True)
            else:
                bpy.ops.wm.obj_import(filepath=p)
        found.append(("wm.obj_import", cxx))
    return found


def check_split_import(path, label, importer):
    """Each `o` group becomes one Blender object with all its vertices, edges and faces.
    The importers may reorder an object's vertices (first use), so vertices are matched by
    position (float32, what Blender stores) and the topology is compared through them."""
    objects, order = read_obj_objects(path)
    before = set(bpy.data.objects)
    importer(path)
    new = [o for o in bpy.data.objects if o not in before]
    where = "%s via %s" % (os.path.basename(path), label)
    check(len(new) == len(order), "%s: %d objects (%s), the file has %d (%s)"
          % (where, len(new), [o.name for o in new], len(order), order))
    for name in order:
        x, tris, segs = objects[name]
        matches = [o for o in new if o.name == name or o.name.startswith(name + ".") or o.name.startswith(name + "_")]
        check(len(matches) == 1, "%s: no single object for %r among %s" % (where, name, [o.name for o in new]))
        m = matches[0].data
        want_edges = {tuple(sorted(e)) for t in tris for e in ((t[0], t[1]), (t[1], t[2]), (t[0], t[2]))}
        want_edges |= {tuple(sorted(s)) for s in segs}
        got = (len(m.vertices), len(m.edges), len(m.polygons))
        check(got == (len(x), len(want_edges), len(tris)),
              "%s: %s has %d vertices, %d edges, %d faces; the file has %d, %d, %d"
              % ((where, name) + got + (len(x), len(want_edges), len(tris))))
        index = {f32(p): i for i, p in enumerate(x)}
        check(len(index) == len(x), "%s: %s has coincident vertices, positions cannot identify them" % (where, name))
        to_file = []
        for v in m.vertices:
            co = tuple(v.co)
            check(co in index, "%s: %s vertex at %r is none of the file's %s vertices" % (where, name, co, name))
            to_file.append(index[co])
        check(sorted(to_file) == list(range(len(x))), "%s: %s does not have every vertex once" % (where, name))
        edges = {tuple(sorted((to_file[e.vertices[0]], to_file[e.vertices[1]]))) for e in m.edges}
        check(edges == want_edges, "%s: %s edges differ from the file's (%d missing)"
              % (where, name, len(want_edges - edges)))
        faces = sorted(tuple(sorted(to_file[i] for i in f.vertices)) for f in m.polygons)
        check(faces == sorted(tuple(sorted(t)) for t in tris), "%s: %s faces differ from the file's" % (where, name))
    for o in new:
        bpy.data.objects.remove(o)
    return len(order)


def import_ply(path):
    before = set(bpy.data.objects)
    if hasattr(bpy.ops.import_mesh, "ply"):
        bpy.ops.import_mesh.ply(filepath=path)
    else:
        bpy.ops.wm.ply_import(filepath=path)
    new = [o for o in bpy.data.objects if o not in before]
    check(len(new) == 1, "importing %s made %d objects, expected one" % (path, len(new)))
    return new[0]


def main():
    argv = sys.argv[sys.argv.index("--") + 1:]
    d, frames = os.path.abspath(argv[0]), int(argv[1])
    for o in list(bpy.data.objects):
        bpy.data.objects.remove(o)
    scene = bpy.context.scene

    importers = obj_importers()
    check(importers, "this Blender has no OBJ importer")
    for k in range(frames + 1):
        for label, importer in importers:
            n_objects = check_split_import(os.path.join(d, "frame_%04d.obj" % k), label, importer)

    ob = import_obj(os.path.join(d, "frame_0000.obj"))
    x0, faces, segs = read_obj(os.path.join(d, "frame_0000.obj"))
    same_positions([v.co for v in ob.data.vertices], x0, "imported frame_0000.obj")
    mod = ob.modifiers.new("taut", 'MESH_CACHE')
    mod.cache_format = 'PC2'
    mod.filepath = os.path.join(d, "frames.pc2")
    mod.frame_start = 0.0  # Blender frame k shows taut frame k
    moved = False
    for k in range(frames + 1):
        scene.frame_set(k)
        ev = ob.evaluated_get(bpy.context.evaluated_depsgraph_get())
        mesh = ev.to_mesh()
        x, _, _ = read_obj(os.path.join(d, "frame_%04d.obj" % k))
        moved |= x != x0
        same_positions([v.co for v in mesh.vertices], x, "Mesh Cache at frame %d" % k)
        ev.to_mesh_clear()
    check(moved, "no frame differs from frame 0: the check would not see a stuck cache")

    for k in range(frames + 1):
        path = os.path.join(d, "frame_%04d.ply" % k)
        p = import_ply(path)
        x, _, _ = read_obj(os.path.join(d, "frame_%04d.obj" % k))
        m = p.data
        same_positions([v.co for v in m.vertices], x, os.path.basename(path))
        got_faces = sorted(tuple(f.vertices) for f in m.polygons)
        check(got_faces == sorted(faces), "%s: faces differ from the OBJ's" % path)
        edges = {tuple(sorted(e.vertices)) for e in m.edges}
        check(all(tuple(sorted(s)) in edges for s in segs), "%s: rope segments missing from the edges" % path)
        bpy.data.objects.remove(p)
    print("blender check: ok (Blender %s; OBJ frames 0-%d split into %d objects by %s; Mesh Cache PC2 at "
          "frames 0-%d, %d vertices; %d PLY frames)"
          % (bpy.app.version_string, frames, n_objects, " and ".join(l for l, _ in importers), frames, len(x0),
             frames + 1))


main()
