"""VTK's own readers on taut's vtu/pvd/ply output, against the OBJ frames (tests/io/test_formats.sh).

    python3 check_vtk.py DIR FRAMES DT SCENE_JSON [BAD_FRAME BLOWUP_DIR]

Needs Debian's python3-vtk9. Prints "FAIL: ..." per problem and exits 1 if there was any.
"""
import math
import os
import sys

import json

from vtkmodules.vtkCommonDataModel import VTK_LINE, VTK_TETRA, VTK_TRIANGLE
from vtkmodules.vtkIOGeometry import vtkOBJReader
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


# --- 3 x 3 algebra (no numpy on the test machine) ---
def sub(a, b):
    return [a[k] - b[k] for k in range(3)]


def cols(u, v, w):
    """The 3 x 3 matrix (row-major lists) with columns u, v, w."""
    return [[u[i], v[i], w[i]] for i in range(3)]


def matmul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(len(b))) for j in range(len(b[0]))] for i in range(len(a))]


def transpose(a):
    return [list(r) for r in zip(*a)]


def det3(a):
    return (a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]))


def inv3(a):
    d = det3(a)
    c = [[a[(j + 1) % 3][(i + 1) % 3] * a[(j + 2) % 3][(i + 2) % 3] - a[(j + 1) % 3][(i + 2) % 3] * a[(j + 2) % 3][(i + 1) % 3]
          for j in range(3)] for i in range(3)]
    return [[c[i][j] / d for j in range(3)] for i in range(3)]


def frob(a):
    return math.sqrt(sum(q * q for r in a for q in r))


def von_mises(s):
    """sqrt(3/2 dev(s):dev(s)) of a symmetric 3 x 3 tensor."""
    return math.sqrt(0.5 * ((s[0][0] - s[1][1]) ** 2 + (s[1][1] - s[2][2]) ** 2 + (s[2][2] - s[0][0]) ** 2)
                     + 3 * (s[0][1] ** 2 + s[1][2] ** 2 + s[0][2] ** 2))


def tet_F(x0, x, t):
    a, b, c, d = t
    Dm = cols(sub(x0[b], x0[a]), sub(x0[c], x0[a]), sub(x0[d], x0[a]))
    Ds = cols(sub(x[b], x[a]), sub(x[c], x[a]), sub(x[d], x[a]))
    return matmul(Ds, inv3(Dm))


def triangle_green_norm(x0, x, t):
    """|E| of the 2 x 2 Green strain from the metrics: C ~ G0^-1 G, |E|^2 = (tr C^2 - 2 tr C + 2) / 4."""
    def metric(y):
        e1, e2 = sub(y[t[1]], y[t[0]]), sub(y[t[2]], y[t[0]])
        dot = lambda u, v: sum(u[k] * v[k] for k in range(3))
        return [[dot(e1, e1), dot(e1, e2)], [dot(e1, e2), dot(e2, e2)]]
    g0, g = metric(x0), metric(x)
    d = g0[0][0] * g0[1][1] - g0[0][1] * g0[1][0]
    g0i = [[g0[1][1] / d, -g0[0][1] / d], [-g0[1][0] / d, g0[0][0] / d]]
    c = matmul(g0i, g)
    tr, tr2 = c[0][0] + c[1][1], c[0][0] ** 2 + 2 * c[0][1] * c[1][0] + c[1][1] ** 2
    return 0.5 * math.sqrt(max(0.0, tr2 - 2 * tr + 2))


def membrane(x0, x, t, young, poisson):
    """Plane-stress StVK membrane (src/elements/membrane.hpp) from the metrics, M = G0^-1 G
    (similar to C = F^T F): psi = mu |E|^2 + lambda/2 tr(E)^2 with lambda = Y nu / (1 - nu^2), and
    the von Mises stress of tau / J, tau = F S F^T, S = mu C + (lambda tr E - mu) I, so
    tr tau = tr(S C) and |tau|^2 = tr(S C S C) are traces of powers of M; J = sqrt(det M)."""
    def metric(y):
        e1, e2 = sub(y[t[1]], y[t[0]]), sub(y[t[2]], y[t[0]])
        dot = lambda u, v: sum(u[k] * v[k] for k in range(3))
        return [[dot(e1, e1), dot(e1, e2)], [dot(e1, e2), dot(e2, e2)]]
    g0, g = metric(x0), metric(x)
    d = g0[0][0] * g0[1][1] - g0[0][1] * g0[1][0]
    M = matmul([[g0[1][1] / d, -g0[0][1] / d], [-g0[1][0] / d, g0[0][0] / d]], g)
    M2 = matmul(M, M)
    M3, M4 = matmul(M2, M), matmul(M2, M2)
    tr = lambda a: a[0][0] + a[1][1]
    mu = young / (2 * (1 + poisson))
    lam = young * poisson / (1 - poisson * poisson)
    trE, E2 = (tr(M) - 2) / 2, (tr(M2) - 2 * tr(M) + 2) / 4
    psi = mu * E2 + 0.5 * lam * trE * trE
    b = lam * trE - mu
    tr_tau = mu * tr(M2) + b * tr(M)
    tau2 = mu * mu * tr(M4) + 2 * mu * b * tr(M3) + b * b * tr(M2)
    J = math.sqrt(M[0][0] * M[1][1] - M[0][1] * M[1][0])
    return psi, math.sqrt(max(0.0, 1.5 * (tau2 - tr_tau * tr_tau / 3))) / J, mu


def neo_hookean(F, young, poisson):
    """Stable neo-Hookean (src/elements/tet.hpp) with the model's lambda = lambda_Lame + mu
    (docs/scene-format.md): psi and the von Mises stress of sigma = P F^T / J, where
    P F^T = mu F F^T + lambda (J - gamma) J I, so sigma_vm = mu vm(F F^T) / J."""
    mu = young / (2 * (1 + poisson))
    lam = young * poisson / ((1 + poisson) * (1 - 2 * poisson)) + mu
    gamma = 1 + mu / lam
    J = det3(F)
    psi = 0.5 * mu * (frob(F) ** 2 - 3) + 0.5 * lam * (J - gamma) ** 2 - mu * mu / (2 * lam)
    return psi, mu * von_mises(matmul(F, transpose(F))) / J, mu


POINT_ARRAYS = {"velocity": 3, "displacement": 3, "mass": 1}
CELL_ARRAYS = {"object_id": 1, "J": 1, "strain": 1, "strain_energy_density": 1, "von_mises": 1}


def check_run(d, frames, dt, scene):
    series = read_pvd(os.path.join(d, "frames.pvd"))
    if [f for _, f in series] != ["frame_%04d.vtu" % k for k in range(frames + 1)]:
        fail("frames.pvd lists %r, expected frame_0000.vtu .. frame_%04d.vtu" % ([f for _, f in series], frames))
    for k, (t, _) in enumerate(series):
        if not close(t, k * dt, 1e-12, 1e-15):
            fail("frames.pvd: frame %d has timestep %r, expected %r" % (k, t, k * dt))
    objects = scene["objects"]
    solids = [i for i, o in enumerate(objects) if o["type"] == "box"]
    if not solids:
        fail("the scene has no solid: the tetrahedra would go unchecked")
    x0, _, _ = read_obj(os.path.join(d, "frame_0000.obj"))
    ranges = obj_ranges(os.path.join(d, "frame_0000.obj"))
    prev = None
    peak_vm, peak_dJ, peak_membrane = 0.0, 0.0, 0.0
    for k in range(frames + 1):
        name = "frame_%04d" % k
        x, tris, segs = read_obj(os.path.join(d, name + ".obj"))
        g = read_vtu(os.path.join(d, name + ".vtu"))
        where = name + ".vtu"
        n, nc = g.GetNumberOfPoints(), g.GetNumberOfCells()
        if n != len(x):
            fail("%s: %d points, the OBJ has %d vertices" % (where, n, len(x)))
            continue
        # Points are doubles: exactly the OBJ's 17-digit numbers.
        for i in range(len(x)):
            if g.GetPoint(i) != x[i]:
                fail("%s: point %d is %r, the OBJ says %r" % (where, i, g.GetPoint(i), x[i]))
                break
        cd, pd = g.GetCellData(), g.GetPointData()
        bad = False
        for arrays, data, count in ((POINT_ARRAYS, pd, n), (CELL_ARRAYS, cd, nc)):
            for a, comps in arrays.items():
                arr = data.GetArray(a)
                if arr is None or arr.GetNumberOfComponents() != comps or arr.GetNumberOfTuples() != count:
                    fail("%s: array %s missing or not %d x %d (got %s)" % (where, a, count, comps,
                         arr and (arr.GetNumberOfTuples(), arr.GetNumberOfComponents())))
                    bad = True
        if bad:
            continue
        # Cells, object by object (the OBJ `o` order): a solid's tetrahedra, whose boundary is
        # its OBJ surface; a cloth's triangles; a rope's segments.
        cells = [(g.GetCellType(c), tuple(g.GetCell(c).GetPointIds().GetId(j)
                                          for j in range(g.GetCell(c).GetNumberOfPoints())))
                 for c in range(nc)]
        ids = [cd.GetArray("object_id").GetValue(c) for c in range(nc)]
        if ids != sorted(ids):
            fail("%s: cells are not grouped object by object (object_id %r)" % (where, ids))
        expected_kinds = []
        for oi, o in enumerate(objects):
            mine = [cells[c] for c in range(nc) if ids[c] == oi]
            first, count, o_tris, o_segs = ranges[oi]
            o_tris = [t for t in tris if first <= t[0] < first + count]
            o_segs = [s for s in segs if first <= s[0] < first + count]
            if o["type"] == "box":
                cx, cy, cz = o["cells"]
                tets = [v for ty, v in mine if ty == VTK_TETRA]
                if len(tets) != len(mine) or len(tets) != 5 * cx * cy * cz:
                    fail("%s: object %s has %d cells, %d of them VTK_TETRA; a %d x %d x %d box is %d tetrahedra"
                         % (where, o["name"], len(mine), len(tets), cx, cy, cz, 5 * cx * cy * cz))
                used = sorted({i for t in tets for i in t})
                if used != list(range(first, first + count)):
                    fail("%s: the tetrahedra of %s use %d of its %d points" % (where, o["name"], len(used), count))
                faces = {}
                for t in tets:
                    for f in ((t[1], t[2], t[3]), (t[0], t[2], t[3]), (t[0], t[1], t[3]), (t[0], t[1], t[2])):
                        faces[tuple(sorted(f))] = faces.get(tuple(sorted(f)), 0) + 1
                boundary = sorted(f for f, m in faces.items() if m == 1)
                if boundary != sorted(tuple(sorted(t)) for t in o_tris):
                    fail("%s: the boundary of %s's tetrahedra (%d faces) is not its OBJ surface (%d triangles)"
                         % (where, o["name"], len(boundary), len(o_tris)))
                expected_kinds += [("tet", t, oi) for t in tets]
            else:
                want = [(VTK_TRIANGLE, t) for t in o_tris] + [(VTK_LINE, s) for s in o_segs]
                if mine != want:
                    fail("%s: cells of %s differ from its OBJ faces and segments (first: %r vs %r)"
                         % (where, o["name"], mine[:1], want[:1]))
                expected_kinds += [("tri", t, oi) for t in o_tris] + [("seg", s, oi) for s in o_segs]
        if len(expected_kinds) != nc:
            fail("%s: %d cells, the objects account for %d" % (where, nc, len(expected_kinds)))
            continue
        # Per-cell fields against their definitions (docs/formats.md), from the OBJ frames and
        # the scene's material: J, strain; for the (neo-Hookean) solid psi and von Mises.
        J, strain = cd.GetArray("J"), cd.GetArray("strain")
        psi, vm = cd.GetArray("strain_energy_density"), cd.GetArray("von_mises")
        reported = 0
        for c, (kind, v, oi) in enumerate(expected_kinds):
            o = objects[oi]
            if kind == "tet":
                F = tet_F(x0, x, v)
                m = o["material"]
                w_psi, w_vm, mu = neo_hookean(F, m["young"], m["poisson"])
                C = matmul(transpose(F), F)
                w = {"J": det3(F), "strain": 0.5 * frob([[C[i][j] - (i == j) for j in range(3)] for i in range(3)]),
                     "strain_energy_density": w_psi, "von_mises": w_vm}
                scale = {"J": 1.0, "strain": 1.0, "strain_energy_density": mu, "von_mises": mu}
                peak_vm = max(peak_vm, vm.GetValue(c) / mu)
                peak_dJ = max(peak_dJ, abs(J.GetValue(c) - 1))
            elif kind == "tri":
                w = {"J": area(x, v) / area(x0, v), "strain": triangle_green_norm(x0, x, v),
                     "strain_energy_density": 0.0, "von_mises": 0.0}  # spring cloth: no continuum law
                scale = {"J": 1.0, "strain": 1.0, "strain_energy_density": 1.0, "von_mises": 1.0}
                m = o["material"]
                if m.get("stretch") == "membrane":
                    w_psi, w_vm, mu = membrane(x0, x, v, m["young"], m["poisson"])
                    w.update({"strain_energy_density": w_psi, "von_mises": w_vm})
                    scale.update({"strain_energy_density": mu, "von_mises": mu})
                    peak_membrane = max(peak_membrane, vm.GetValue(c) / mu)
            else:
                w = {"J": dist(x, v) / dist(x0, v), "strain": dist(x, v) / dist(x0, v) - 1,
                     "strain_energy_density": 0.0, "von_mises": 0.0}
                scale = {"J": 1.0, "strain": 1.0, "strain_energy_density": 1.0, "von_mises": 1.0}
            if k == 0:  # the rest state: J = 1, no strain, no energy, no stress
                w = {"J": 1.0, "strain": 0.0, "strain_energy_density": 0.0, "von_mises": 0.0}
            for a, arr in (("J", J), ("strain", strain), ("strain_energy_density", psi), ("von_mises", vm)):
                # Python recomputes from the 17-digit OBJ: the same doubles, other round-off
                # (~1e-15 relative per operation, amplified by the conditioning of Dm^-1).
                if not close(arr.GetValue(c), w[a], 1e-9, 1e-12 * scale[a]) and reported < 3:
                    fail("%s: %s of cell %d (%s of %s) is %r, expected %r"
                         % (where, a, c, kind, o["name"], arr.GetValue(c), w[a]))
                    reported += 1
        # displacement = x - rest position, exactly the difference of the doubles.
        disp = pd.GetArray("displacement")
        for i in range(n):
            if disp.GetTuple3(i) != tuple(x[i][j] - x0[i][j] for j in range(3)):
                fail("%s: displacement of point %d is %r, x - x0 from the OBJ frames is %r"
                     % (where, i, disp.GetTuple3(i), tuple(x[i][j] - x0[i][j] for j in range(3))))
                break
        # One substep per frame: velocity = (x_k - x_(k-1)) / dt.
        vel = pd.GetArray("velocity")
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
        # The OBJ through vtkOBJReader (ParaView's OBJ reader; float32 points): every vertex,
        # every triangle, every rope segment as a two-point line.
        r = vtkOBJReader()
        r.SetFileName(os.path.join(d, name + ".obj"))
        r.Update()
        p = r.GetOutput()
        lines = p.GetLines()
        got = (p.GetNumberOfPoints(), p.GetNumberOfPolys(), p.GetNumberOfLines(),
               lines.GetNumberOfConnectivityIds() if lines else 0)
        if got != (len(x), len(tris), len(segs), 2 * len(segs)):
            fail("%s.obj: vtkOBJReader sees %d points, %d polygons, %d lines of %d ids; expected %d, %d, %d of %d"
                 % ((name,) + got + (len(x), len(tris), len(segs), 2 * len(segs))))
        else:
            for i in range(len(x)):
                if not all(close(p.GetPoint(i)[j], x[i][j], 1e-6, 1e-30) for j in range(3)):
                    fail("%s.obj: vtkOBJReader point %d is %r, the file says %r" % (name, i, p.GetPoint(i), x[i]))
                    break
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
    # The solid must really deform, or the checks of J and von Mises above would prove nothing.
    if peak_vm < 1e-3 or peak_dJ < 1e-5:
        fail("the solid barely deforms (max von_mises / mu %g, max |J - 1| %g): the check would not see a wrong stress"
             % (peak_vm, peak_dJ))
    if any(o["type"] == "cloth" and o["material"].get("stretch") == "membrane" for o in objects) and peak_membrane < 1e-4:
        fail("the membrane barely stretches (max von_mises / mu %g): the check would not see a wrong stress" % peak_membrane)
    return peak_vm, peak_dJ


def obj_ranges(path):
    """(first vertex, vertex count, -, -) of each `o` group of an OBJ frame, in order."""
    out, nv = [], 0
    for line in open(path):
        w = line.split()
        if not w:
            continue
        if w[0] == "o":
            out.append([nv, 0, None, None])
        elif w[0] == "v":
            nv += 1
            out[-1][1] += 1
    return out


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
    d, frames, dt, scene = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), json.load(open(sys.argv[4]))
    peak_vm, peak_dJ = check_run(d, frames, dt, scene)
    if len(sys.argv) > 6 and sys.argv[5]:
        check_stopped_run(sys.argv[6], int(sys.argv[5]))
    if errors:
        sys.exit(1)
    print("vtk check: ok (%d frames of vtu, pvd, obj and ply; tetrahedra, triangles, segments; solid up to "
          "von_mises/mu %.3g, |J - 1| %.3g%s)"
          % (frames + 1, peak_vm, peak_dJ, ", stopped run" if len(sys.argv) > 6 and sys.argv[5] else ""))


main()
