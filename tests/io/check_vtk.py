"""VTK's own readers on taut's vtu/pvd/ply output, against the OBJ frames (tests/io/test_formats.sh).

    python3 check_vtk.py DIR FRAMES DT [BAD_FRAME BLOWUP_DIR]

Needs Debian's python3-vtk9. Prints "FAIL: ..." per problem and exits 1 if there was any.
"""
import math
import os
import sys

from vtkmodules.vtkCommonDataModel import VTK_LINE, VTK_TRIANGLE
from vtkmodules.vtkIOPLY import vtkPLYReader
from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader
from vtkmodules.vtkIOXMLParser import vtkXMLDataParser

errors = []


def fail(msg):
    errors.append(msg)
    print("FAIL: [vtk] " + msg, file=sys.stderr)


def read_obj(path):
    """Vertices, triangles and rope segments of a taut OBJ frame (0-based indices)."""
    v, tris, segs = [], [], []
    for line in open(path):
        w = line.split()
        if not w:
            continue
        if w[0] == "v":
            v.append(tuple(float(x) for x in w[1:4]))
        elif w[0] == "f":
            tris.append(tuple(int(x) - 1 for x in w[1:4]))
        elif w[0] == "l":
            ids = [int(x) - 1 for x in w[1:]]
            segs += list(zip(ids, ids[1:]))
    return v, tris, segs


def read_vtu(path):
    r = vtkXMLUnstructuredGridReader()
    r.SetFileName(path)
    r.Update()
    if r.GetErrorCode() != 0:
        fail("%s: vtkXMLUnstructuredGridReader error code %d" % (path, r.GetErrorCode()))
    return r.GetOutput()


def read_pvd(path):
    """(timestep, file) of every DataSet of a .pvd, parsed by VTK's XML parser."""
    p = vtkXMLDataParser()
    p.SetFileName(path)
    if not p.Parse():
        fail("%s: vtkXMLDataParser cannot parse it" % path)
        return []
    root = p.GetRootElement()
    if root.GetName() != "VTKFile" or root.GetAttribute("type") != "Collection":
        fail("%s: root is <%s type=%r>, expected <VTKFile type=\"Collection\">"
             % (path, root.GetName(), root.GetAttribute("type")))
        return []
    coll = root.FindNestedElementWithName("Collection")
    out = []
    for i in range(coll.GetNumberOfNestedElements()):
        e = coll.GetNestedElement(i)
        if e.GetName() == "DataSet":
            out.append((float(e.GetAttribute("timestep")), e.GetAttribute("file")))
    return out


def close(a, b, rel, absolute=0.0):
    return abs(a - b) <= rel * abs(b) + absolute


def area(x, t):
    a, b, c = (x[i] for i in t)
    u = [b[k] - a[k] for k in range(3)]
    w = [c[k] - a[k] for k in range(3)]
    n = [u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]]
    return 0.5 * math.sqrt(sum(q * q for q in n))


def dist(x, s):
    return math.sqrt(sum((x[s[1]][k] - x[s[0]][k]) ** 2 for k in range(3)))


def check_run(d, frames, dt):
    series = read_pvd(os.path.join(d, "frames.pvd"))
    if [f for _, f in series] != ["frame_%04d.vtu" % k for k in range(frames + 1)]:
        fail("frames.pvd lists %r, expected frame_0000.vtu .. frame_%04d.vtu" % ([f for _, f in series], frames))
    for k, (t, _) in enumerate(series):
        if not close(t, k * dt, 1e-12, 1e-15):
            fail("frames.pvd: frame %d has timestep %r, expected %r" % (k, t, k * dt))
    x0, tris, segs = read_obj(os.path.join(d, "frame_0000.obj"))
    prev = None
    for k in range(frames + 1):
        name = "frame_%04d" % k
        x, tris_k, segs_k = read_obj(os.path.join(d, name + ".obj"))
        g = read_vtu(os.path.join(d, name + ".vtu"))
        where = name + ".vtu"
        if g.GetNumberOfPoints() != len(x) or g.GetNumberOfCells() != len(tris) + len(segs):
            fail("%s: %d points, %d cells; the OBJ has %d vertices, %d triangles + %d segments"
                 % (where, g.GetNumberOfPoints(), g.GetNumberOfCells(), len(x), len(tris), len(segs)))
            continue
        # Points are doubles: exactly the OBJ's 17-digit numbers.
        for i in range(len(x)):
            if g.GetPoint(i) != x[i]:
                fail("%s: point %d is %r, the OBJ says %r" % (where, i, g.GetPoint(i), x[i]))
                break
        # Cells: the OBJ's triangles, then its rope segments, with their types.
        cells = [(g.GetCellType(c), tuple(g.GetCell(c).GetPointIds().GetId(j)
                                          for j in range(g.GetCell(c).GetNumberOfPoints())))
                 for c in range(g.GetNumberOfCells())]
        expected = [(VTK_TRIANGLE, t) for t in tris_k] + [(VTK_LINE, s) for s in segs_k]
        if cells != expected:
            fail("%s: cells differ from the OBJ's faces and segments (first: %r vs %r)" % (where, cells[:1], expected[:1]))
        cd, pd = g.GetCellData(), g.GetPointData()
        obj_id, strain, vel = cd.GetArray("object_id"), cd.GetArray("strain"), pd.GetArray("velocity")
        if obj_id is None or strain is None or vel is None or vel.GetNumberOfComponents() != 3:
            fail("%s: missing cell data object_id/strain or point data velocity (3 components)" % where)
            continue
        ids = [obj_id.GetValue(c) for c in range(len(cells))]
        if ids != [0] * len(tris) + [1] * len(segs):
            fail("%s: object_id is %r, expected 0 for the cloth's triangles and 1 for the rope's segments" % (where, ids))
        # strain = area/rest_area - 1 (triangles), length/rest_length - 1 (segments), from the OBJ.
        want = [area(x, t) / area(x0, t) - 1 for t in tris] + [dist(x, s) / dist(x0, s) - 1 for s in segs]
        for c, w in enumerate(want):
            if not close(strain.GetValue(c), w, 1e-9, 1e-12):
                fail("%s: strain of cell %d is %r, the OBJ frames give %r" % (where, c, strain.GetValue(c), w))
                break
        if k > 0 and max(abs(w) for w in want[len(tris):]) == 0:
            fail("%s: every segment strain is exactly 0: the check would not see a wrong value" % where)
        # One substep per frame: velocity = (x_k - x_(k-1)) / dt.
        if prev is not None:
            moved = 0
            for i in range(len(x)):
                fd = tuple((x[i][j] - prev[i][j]) / dt for j in range(3))
                v = vel.GetTuple3(i)
                moved += any(q != 0 for q in v)
                if not all(close(v[j], fd[j], 1e-7, 1e-9) for j in range(3)):
                    fail("%s: velocity of point %d is %r, (x_k - x_(k-1))/dt from the OBJ frames is %r" % (where, i, v, fd))
                    break
            if moved == 0:
                fail("%s: every velocity is zero" % where)
        time = g.GetFieldData().GetArray("TimeValue")
        if time is None or not close(time.GetValue(0), k * dt, 1e-12, 1e-15):
            fail("%s: FieldData TimeValue is %r, expected %r" % (where, time and time.GetValue(0), k * dt))
        # PLY through VTK's reader (which stores float32 points): counts and positions.
        r = vtkPLYReader()
        r.SetFileName(os.path.join(d, name + ".ply"))
        r.Update()
        p = r.GetOutput()
        if p.GetNumberOfPoints() != len(x) or p.GetNumberOfPolys() != len(tris):
            fail("%s.ply: vtkPLYReader sees %d points, %d polygons; expected %d, %d"
                 % (name, p.GetNumberOfPoints(), p.GetNumberOfPolys(), len(x), len(tris)))
        else:
            for i in range(len(x)):
                if not all(close(p.GetPoint(i)[j], x[i][j], 1e-6, 1e-30) for j in range(3)):
                    fail("%s.ply: point %d is %r, the OBJ says %r" % (name, i, p.GetPoint(i), x[i]))
                    break
        prev = x


def check_stopped_run(d, bad):
    """A run that failed at frame `bad` leaves frames.pvd listing exactly frames 0..bad-1."""
    series = read_pvd(os.path.join(d, "frames.pvd"))
    files = [f for _, f in series]
    if files != ["frame_%04d.vtu" % k for k in range(bad)]:
        fail("%s/frames.pvd after exit 1 at frame %d lists %r" % (d, bad, files))
    for f in files:
        g = read_vtu(os.path.join(d, f))
        if g.GetNumberOfPoints() != 4 or g.GetNumberOfCells() != 2:
            fail("%s/%s: %d points, %d cells, expected 4, 2" % (d, f, g.GetNumberOfPoints(), g.GetNumberOfCells()))
    # The point cache: a consistent header and exactly `bad` samples of 4 points.
    raw = open(os.path.join(d, "frames.pc2"), "rb").read()
    import struct
    sig, version, points, start, rate, samples = struct.unpack("<12siiffi", raw[:32])
    if (sig, version, points, samples) != (b"POINTCACHE2\0", 1, 4, bad) or len(raw) != 32 + bad * 4 * 12:
        fail("%s/frames.pc2 after exit 1 at frame %d: header %r, %d bytes"
             % (d, bad, (sig, version, points, start, rate, samples), len(raw)))


def main():
    d, frames, dt = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
    check_run(d, frames, dt)
    if len(sys.argv) > 5 and sys.argv[4]:
        check_stopped_run(sys.argv[5], int(sys.argv[4]))
    if errors:
        sys.exit(1)
    print("vtk check: ok (%d frames of vtu, pvd and ply%s)"
          % (frames + 1, ", stopped run" if len(sys.argv) > 5 and sys.argv[4] else ""))


main()
