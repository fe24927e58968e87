"""Blender reads taut's point cache and PLY (tests/io/test_formats.sh).

    blender -b --factory-startup --python-exit-code 1 --python check_blender.py -- DIR FRAMES

Imports DIR/frame_0000.obj keeping the vertex order, adds a Mesh Cache modifier on
DIR/frames.pc2 (what docs/formats.md tells users to do), and at every frame k compares the
evaluated vertex positions with DIR/frame_000k.obj to float precision. Then imports each
frame's PLY with Blender's PLY importer and compares vertices, faces and rope edges.
Prints "blender check: ok ..." on success; raises (exit 1) on the first failure.
"""
import os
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
    print("blender check: ok (Blender %s; Mesh Cache PC2 at frames 0-%d, %d vertices; %d PLY frames)"
          % (bpy.app.version_string, frames, len(x0), frames + 1))


main()
