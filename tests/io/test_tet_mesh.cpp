// Tetrahedral mesh input (docs/meshes.md): TetGen and Gmsh readers on small inline files, the
// Gmsh writer's round trip, malformed files, and tetrahedralisation of closed surfaces.
#include <taut/error.hpp>
#include <taut/io.hpp>
#include <taut/model.hpp>
#include <taut/scene.hpp>

#include "fp_traps.hpp"

#include <gmsh.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <string>

namespace taut {
namespace {

namespace fs = std::filesystem;

class TetMeshFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("taut_tet_mesh_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string write(const std::string& name, const std::string& text) const {
    const std::string path = (dir_ / name).string();
    std::ofstream(path, std::ios::binary) << text;
    return path;
  }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }

  fs::path dir_;
};

double signed_volume(const TetMesh& m, const std::array<Index, 4>& t) {
  const Vec3& x0 = m.vertices[t[0]];
  return (m.vertices[t[1]] - x0).dot((m.vertices[t[2]] - x0).cross(m.vertices[t[3]] - x0)) / 6.0;
}

double total_volume(const TetMesh& m) {
  double v = 0;
  for (const auto& t : m.tets) v += signed_volume(m, t);
  return v;
}

void expect_valid(const TetMesh& m) {
  ASSERT_FALSE(m.tets.empty());
  std::vector<bool> used(m.vertices.size(), false);
  for (const auto& t : m.tets) {
    for (Index v : t) {
      ASSERT_GE(v, 0);
      ASSERT_LT(v, static_cast<Index>(m.vertices.size()));
      used[v] = true;
    }
    EXPECT_GT(signed_volume(m, t), 0);
  }
  for (bool u : used) EXPECT_TRUE(u) << "an unused vertex was kept";
}

// The unit cube split into 5 positively oriented tets (corners numbered from 1 as below).
//   1 (0,0,0)  2 (1,0,0)  3 (1,1,0)  4 (0,1,0)  5 (0,0,1)  6 (1,0,1)  7 (1,1,1)  8 (0,1,1)
const char* kCubeNodes[] = {"0 0 0", "1 0 0", "1 1 0", "0 1 0", "0 0 1", "1 0 1", "1 1 1", "0 1 1"};
const int kCubeTets[5][4] = {{1, 2, 4, 5}, {2, 3, 4, 7}, {2, 6, 7, 5}, {4, 7, 8, 5}, {2, 7, 4, 5}};

std::string tetgen_node(int base) {
  std::string s = "# unit cube\n8 3 1 1   # nodes, dim, attributes, markers\n";
  for (int i = 0; i < 8; ++i) s += std::to_string(i + base) + "  " + kCubeNodes[i] + "  0.5 1\n";
  return s;
}

std::string tetgen_ele(int base) {
  std::string s = "5 4 1\n\n";
  for (int t = 0; t < 5; ++t) {
    s += std::to_string(t + base);
    for (int c : kCubeTets[t]) s += " " + std::to_string(c - 1 + base);
    s += " 7  # region 7\n";
  }
  return s;
}

// Gmsh 2.2 with non-contiguous node tags (10, 20, ...), a point, a line and surface triangles.
std::string msh22() {
  std::string s = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$PhysicalNames\n1\n3 1 \"solid\"\n$EndPhysicalNames\n";
  s += "$Nodes\n9\n";
  for (int i = 0; i < 8; ++i) s += std::to_string(10 * (i + 1)) + " " + kCubeNodes[i] + "\n";
  s += "999 5 5 5\n$EndNodes\n$Elements\n8\n";
  s += "1 15 2 0 1 10\n2 1 2 0 1 10 20\n3 2 2 0 1 10 20 30\n";
  for (int t = 0; t < 5; ++t) {
    s += std::to_string(t + 4) + " 4 2 1 1";
    for (int c : kCubeTets[t]) s += " " + std::to_string(10 * c);
    s += "\n";
  }
  s += "$EndElements\n";
  return s;
}

// Gmsh 4.1 as Gmsh writes it: entities, node blocks (one parametric), a triangle block.
std::string msh41() {
  std::string s = "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n";
  s += "$Entities\n0 0 1 1\n1 0 0 0 1 1 0 0 0\n1 0 0 0 1 1 1 0 1 1\n$EndEntities\n";
  s += "$Nodes\n2 8 3 17\n2 1 1 4\n3\n5\n7\n9\n";
  for (int i = 0; i < 4; ++i) s += std::string(kCubeNodes[i]) + " 0.1 0.2\n";
  s += "3 1 0 4\n11\n13\n15\n17\n";
  for (int i = 4; i < 8; ++i) s += std::string(kCubeNodes[i]) + "\n";
  s += "$EndNodes\n$Elements\n2 6 1 106\n2 1 2 1\n1 3 5 7\n3 1 4 5\n";
  const int tag[8] = {3, 5, 7, 9, 11, 13, 15, 17};
  for (int t = 0; t < 5; ++t) {
    s += std::to_string(t + 102);
    for (int c : kCubeTets[t]) s += " " + std::to_string(tag[c - 1]);
    s += "\n";
  }
  s += "$EndElements\n";
  return s;
}

void expect_cube(const TetMesh& m) {
  expect_valid(m);
  EXPECT_EQ(m.vertices.size(), 8u);
  EXPECT_EQ(m.tets.size(), 5u);
  EXPECT_NEAR(total_volume(m), 1.0, 1e-14);
  // Vertices in file order, tets as in the file.
  EXPECT_EQ(m.vertices[6], Vec3(1, 1, 1));
  EXPECT_EQ(m.tets[1], (std::array<Index, 4>{1, 2, 3, 6}));
}

TEST_F(TetMeshFiles, TetgenOneBased) {
  write("cube.node", tetgen_node(1));
  const std::string ele = write("cube.ele", tetgen_ele(1));
  expect_cube(read_tetgen(path("cube.node")));
  expect_cube(read_tetgen(ele));  // either file finds the other
  expect_cube(read_tet_mesh(ele));
}

TEST_F(TetMeshFiles, TetgenZeroBased) {
  write("cube.node", tetgen_node(0));
  write("cube.ele", tetgen_ele(0));
  expect_cube(read_tet_mesh(path("cube.node")));
}

TEST_F(TetMeshFiles, TetgenTenNodeTetsUseTheirCorners) {
  write("q.node", tetgen_node(1) + "");
  // Corners 1..4 of each tet as before; the 6 "edge nodes" reuse existing numbers.
  std::string ele = "5 10 0\n";
  for (int t = 0; t < 5; ++t) {
    ele += std::to_string(t + 1);
    for (int c : kCubeTets[t]) ele += " " + std::to_string(c);
    ele += " 1 2 3 4 5 6\n";
  }
  write("q.ele", ele);
  expect_cube(read_tetgen(path("q.ele")));
}

TEST_F(TetMeshFiles, Gmsh22NonContiguousTags) {
  const TetMesh m = read_gmsh(write("cube.msh", msh22()));
  expect_cube(m);  // node 999 (no tet uses it) and the point/line/triangle are dropped
}

TEST_F(TetMeshFiles, Gmsh41) { expect_cube(read_tet_mesh(write("cube.msh", msh41()))); }

TEST_F(TetMeshFiles, GmshTenNodeTetrahedra) {
  std::string s = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n8\n";
  for (int i = 0; i < 8; ++i) s += std::to_string(i + 1) + " " + kCubeNodes[i] + "\n";
  s += "$EndNodes\n$Elements\n5\n";
  for (int t = 0; t < 5; ++t) {
    s += std::to_string(t + 1) + " 11 0";
    for (int c : kCubeTets[t]) s += " " + std::to_string(c);
    s += " 1 2 3 4 5 6\n";
  }
  s += "$EndElements\n";
  expect_cube(read_gmsh(write("q.msh", s)));
}

TEST_F(TetMeshFiles, WriteGmshRoundTrip) {
  const TetMesh a = read_gmsh(write("cube.msh", msh22()));
  TetMesh b = a;
  b.vertices[6] = Vec3(1.0 + 0.01 / 3.0, 1.0 + 1e-9, 0.1 + 0.2 + 0.7);  // digits that must survive
  write_gmsh(path("out.msh"), b);
  EXPECT_FALSE(fs::exists(path("out.msh.tmp")));
  const TetMesh c = read_gmsh(path("out.msh"));
  ASSERT_EQ(c.vertices.size(), b.vertices.size());
  for (std::size_t v = 0; v < b.vertices.size(); ++v) EXPECT_EQ(c.vertices[v], b.vertices[v]) << v;  // bit-exact
  EXPECT_EQ(c.tets, b.tets);

  write_tetgen(path("out.node"), b);
  const TetMesh d = read_tetgen(path("out.ele"));
  for (std::size_t v = 0; v < b.vertices.size(); ++v) EXPECT_EQ(d.vertices[v], b.vertices[v]) << v;
  EXPECT_EQ(d.tets, b.tets);
}

// Gmsh itself reads what write_gmsh writes.
TEST_F(TetMeshFiles, WriteGmshIsReadByGmsh) {
  write_gmsh(path("out.msh"), read_gmsh(write("cube.msh", msh41())));
  gmsh::initialize(0, nullptr, false);
  gmsh::option::setNumber("General.Terminal", 0);
  std::vector<std::size_t> tags, nodes, ntags;
  std::vector<double> coord, par;
  try {
    gmsh::open(path("out.msh"));
    gmsh::model::mesh::getElementsByType(4, tags, nodes);
    gmsh::model::mesh::getNodes(ntags, coord, par);
  } catch (...) {
    ADD_FAILURE() << "gmsh could not read the file";
  }
  gmsh::finalize();
  EXPECT_EQ(tags.size(), 5u);
  EXPECT_EQ(ntags.size(), 8u);
}

struct BadCase {
  const char* name;
  const char* file;   // file name in the temp dir; the mesh is read from it
  std::string text;
  int line;           // expected line in where()
  const char* what;   // substring of the message
  std::string other = "";       // second file (TetGen pair), written as `other_name`
  const char* other_name = "";
};

std::string cube_msh22_with(const std::string& from, const std::string& to) {
  std::string s = msh22();
  const auto at = s.find(from);
  if (at == std::string::npos) throw std::logic_error("bad test edit: " + from);
  return s.replace(at, from.size(), to);
}

TEST_F(TetMeshFiles, MalformedFilesNameFileLineAndElement) {
  const std::vector<BadCase> cases = {
      // Gmsh: line numbers of msh22(): 8 $Nodes, 9 count, 10..18 nodes (tags 10..80, 999),
      // 19 $EndNodes, 20 $Elements, 21 count, 22..24 point/line/triangle, 25..29 tets 4..8.
      {"node count too large", "a.msh", cube_msh22_with("$Nodes\n9\n", "$Nodes\n12\n"), 19, "declares 12 nodes, found 9"},
      {"negative count", "a.msh", cube_msh22_with("$Nodes\n9\n", "$Nodes\n-3\n"), 9, "bad node count"},
      {"element count too small", "a.msh", cube_msh22_with("$Elements\n8\n", "$Elements\n7\n"), 29, "expected $EndElements"},
      {"missing $EndNodes", "a.msh", cube_msh22_with("$EndNodes\n", ""), 19, "expected $EndNodes, found '$Elements'"},
      {"missing $EndNodes at EOF", "a.msh", "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n1\n1 0 0 0\n", 6,
       "missing $EndNodes"},
      {"out-of-range node", "a.msh", cube_msh22_with("7 4 2 1 1 40 70 80 50", "7 4 2 1 1 40 70 81 50"), 28,
       "element 7: node 81 is not in $Nodes"},
      {"non-finite coordinate", "a.msh", cube_msh22_with("30 1 1 0", "30 1 nan 0"), 12, "not finite"},
      {"overflowing coordinate", "a.msh", cube_msh22_with("30 1 1 0", "30 1 1e999 0"), 12, "not finite"},
      {"bad coordinate", "a.msh", cube_msh22_with("30 1 1 0", "30 1 one 0"), 12, "bad y coordinate"},
      {"inverted element", "a.msh", cube_msh22_with("6 4 2 1 1 20 60 70 50", "6 4 2 1 1 20 70 60 50"), 27,
       "element 6 is inverted"},
      {"zero-volume element", "a.msh", cube_msh22_with("6 4 2 1 1 20 60 70 50", "6 4 2 1 1 20 60 70 30"), 27,
       "element 6 is degenerate"},
      {"repeated node", "a.msh", cube_msh22_with("6 4 2 1 1 20 60 70 50", "6 4 2 1 1 20 60 60 50"), 27,
       "element 6 is degenerate"},
      {"too few nodes", "a.msh", cube_msh22_with("6 4 2 1 1 20 60 70 50", "6 4 2 1 1 20 60 70"), 27,
       "element 6 of type 4 has 3 nodes, expected 4"},
      {"hexahedron", "a.msh", cube_msh22_with("6 4 2 1 1 20 60 70 50", "6 5 2 1 1 10 20 30 40 50 60 70 80"), 27,
       "element 6 is a hexahedron"},
      {"duplicate node tag", "a.msh", cube_msh22_with("20 1 0 0", "10 1 0 0"), 11, "node tag 10 appears twice"},
      {"binary msh", "a.msh", "$MeshFormat\n4.1 1 8\n\x01\x00\x00\x00\n$EndMeshFormat\n", 2, "binary .msh files are not supported"},
      {"msh 4.0", "a.msh", "$MeshFormat\n4 0 8\n$EndMeshFormat\n", 2, "version 4 is not supported"},
      {"not msh", "a.msh", "hello\n", 1, "not a Gmsh .msh file"},
      {"no tets", "a.msh", "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n1\n1 0 0 0\n$EndNodes\n$Elements\n1\n1 15 0 1\n$EndElements\n",
       0, "no tetrahedra"},
      {"4.1 block count", "a.msh", [] {
         std::string s = msh41();
         return s.replace(s.find("$Nodes\n2 8 3 17"), 15, "$Nodes\n2 9 3 17");
       }(), 28, "node blocks hold 8 nodes, the header declares 9"},
      // TetGen
      {"tetgen truncated .node", "t.node", "8 3 0 0\n1 0 0 0\n2 1 0 0\n", 3, "declares 8 nodes, found 2",
       tetgen_ele(1), "t.ele"},
      {"tetgen extra node", "t.node", tetgen_node(1) + "9 2 2 2\n", 11, "more nodes than the header's count 8",
       tetgen_ele(1), "t.ele"},
      {"tetgen bad first index", "t.node", "8 3 0 0\n2 0 0 0\n", 2, "first node is numbered 2", tetgen_ele(1), "t.ele"},
      {"tetgen non-consecutive", "t.node", "3 3 0 0\n1 0 0 0\n2 1 0 0\n4 1 1 1\n", 4, "expected 3, found 4",
       tetgen_ele(1), "t.ele"},
      {"tetgen 2D", "t.node", "8 2 0 0\n", 1, "dimension 2", tetgen_ele(1), "t.ele"},
      {"tetgen out-of-range index (0-based file, 1-based index)", "t.ele", "1 4 0\n0 1 2 3 8\n", 2,
       "element 0: node 8 is out of range (the .node file has nodes 0..7)", tetgen_node(0), "t.node"},
      {"tetgen truncated .ele", "t.ele", "7 4 0\n" + tetgen_ele(1).substr(7), 6, "declares 7 tetrahedra, found 5",
       tetgen_node(1), "t.node"},
      {"tetgen 8-node elements", "t.ele", "5 8 0\n", 1, "must be 4 or 10", tetgen_node(1), "t.node"},
      {"tetgen inverted", "t.ele", "2 4 0\n1 1 2 4 5\n12 2 4 3 7\n", 3, "element 12 is inverted (negative volume)",
       tetgen_node(1), "t.node"},
      {"tetgen zero volume", "t.ele", "1 4 0\n5 1 2 3 4\n", 2, "element 5 is degenerate (zero volume", tetgen_node(1),
       "t.node"},
      {"tetgen nan", "t.node", "8 3 0 0\n1 0 0 0\n2 1 inf 0\n", 3, "not finite", tetgen_ele(1), "t.ele"},
      {"tetgen missing .ele", "t.node", tetgen_node(1), 0, "cannot open"},
  };
  for (const BadCase& c : cases) {
    SCOPED_TRACE(c.name);
    for (const char* stale : {"t.node", "t.ele", "a.msh"}) fs::remove(path(stale));
    const std::string file = write(c.file, c.text);
    if (*c.other_name) write(c.other_name, c.other);
    try {
      read_tet_mesh(file);
      ADD_FAILURE() << "no error";
    } catch (const InputError& e) {
      const std::string expected_where = c.line > 0 ? file + ":" + std::to_string(c.line) : "";
      if (c.line > 0) EXPECT_EQ(e.where(), expected_where) << e.what();
      else EXPECT_NE(e.where().find(dir_.string()), std::string::npos) << e.what();
      EXPECT_NE(e.message().find(c.what), std::string::npos) << e.what();
    }
  }
}

// A file whose every tet is inverted uses the mirrored node order (a negative-scale export):
// read as the same tets reversed, all positive; one more positive tet makes it a broken mesh.
TEST_F(TetMeshFiles, EveryTetInvertedIsTheMirroredOrder) {
  write("t.node", tetgen_node(1));
  const TetMesh m = read_tet_mesh(write("t.ele", "2 4 0\n1 2 1 4 5\n2 2 4 3 7\n"));
  ASSERT_EQ(m.tets.size(), 2u);
  // (2 1 4 5) and (2 4 3 7), 1-based, reversed: (2 4 1 5), (2 3 4 7); node 6 unused.
  EXPECT_EQ(m.tets[0], (std::array<Index, 4>{1, 3, 0, 4}));
  EXPECT_EQ(m.tets[1], (std::array<Index, 4>{1, 2, 3, 5}));
  for (const auto& t : m.tets) {
    const Vec3 &a = m.vertices[t[0]], &b = m.vertices[t[1]], &c = m.vertices[t[2]], &d = m.vertices[t[3]];
    EXPECT_GT((b - a).dot((c - a).cross(d - a)), 0);
  }
  try {
    read_tet_mesh(write("t.ele", "3 4 0\n1 2 1 4 5\n2 2 4 3 7\n3 1 2 4 5\n"));
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(e.message().find("element 1 is inverted"), std::string::npos) << e.what();
    EXPECT_NE(e.message().find("2 of 3 elements are inverted"), std::string::npos) << e.what();
  }
}

TEST_F(TetMeshFiles, Gmsh41InvertedElementNamedByTag) {
  std::string s = msh41();
  // Element 104 is the third tet (2 6 7 5 -> tags 5 13 15 11); swap two nodes.
  const std::string from = "104 5 13 15 11", to = "104 5 15 13 11";
  ASSERT_NE(s.find(from), std::string::npos);
  s.replace(s.find(from), from.size(), to);
  try {
    read_gmsh(write("b.msh", s));
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.where(), path("b.msh") + ":" + std::to_string(37));
    EXPECT_NE(e.message().find("element 104 is inverted"), std::string::npos) << e.what();
  }
}

TEST_F(TetMeshFiles, UnknownExtension) {
  EXPECT_THROW(read_tet_mesh(write("a.vtk", "x")), InputError);
  EXPECT_THROW(read_gmsh(path("missing.msh")), InputError);
}

// ---- tetrahedralize -------------------------------------------------------------------------

// The surface of the box [0,a]x[0,b]x[0,c], outward triangles, each face split in n x n quads.
TriangleMesh box_surface(const Vec3& size, int n) {
  TriangleMesh s;
  std::map<std::array<int, 3>, Index> id;
  auto vertex = [&](std::array<int, 3> g) {
    auto [it, fresh] = id.emplace(g, static_cast<Index>(s.vertices.size()));
    if (fresh) s.vertices.push_back(Vec3(size[0] * g[0] / n, size[1] * g[1] / n, size[2] * g[2] / n));
    return it->second;
  };
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side) {
      const int u = (axis + 1) % 3, v = (axis + 2) % 3;
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
          auto at = [&](int di, int dj) {
            std::array<int, 3> g{};
            g[axis] = side * n;
            g[u] = i + di;
            g[v] = j + dj;
            return vertex(g);
          };
          const Index a = at(0, 0), b = at(1, 0), c = at(1, 1), d = at(0, 1);
          // (u, v, axis) is right-handed: counter-clockwise in (u, v) faces +axis.
          if (side == 1) {
            s.triangles.push_back({a, b, c});
            s.triangles.push_back({a, c, d});
          } else {
            s.triangles.push_back({a, c, b});
            s.triangles.push_back({a, d, c});
          }
        }
    }
  for (std::size_t t = 0; t < s.triangles.size(); ++t) s.triangle_line.push_back(static_cast<int>(t) + 100);
  return s;
}

// An icosphere of radius r: the icosahedron subdivided `levels` times, projected on the sphere.
TriangleMesh icosphere(double r, int levels) {
  TriangleMesh s;
  const double p = (1 + std::sqrt(5.0)) / 2;
  for (auto v : {Vec3(-1, p, 0), Vec3(1, p, 0), Vec3(-1, -p, 0), Vec3(1, -p, 0), Vec3(0, -1, p), Vec3(0, 1, p),
                 Vec3(0, -1, -p), Vec3(0, 1, -p), Vec3(p, 0, -1), Vec3(p, 0, 1), Vec3(-p, 0, -1), Vec3(-p, 0, 1)})
    s.vertices.push_back(v.normalized() * r);
  s.triangles = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                 {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
                 {3, 8, 9},  {4, 9, 5},  {2, 4, 11},  {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<Index, Index>, Index> mid;
    auto midpoint = [&](Index a, Index b) {
      auto [it, fresh] = mid.emplace(std::make_pair(std::min(a, b), std::max(a, b)), static_cast<Index>(s.vertices.size()));
      if (fresh) s.vertices.push_back((s.vertices[a] + s.vertices[b]).normalized() * r);
      return it->second;
    };
    std::vector<std::array<Index, 3>> next;
    for (const auto& t : s.triangles) {
      const Index a = midpoint(t[0], t[1]), b = midpoint(t[1], t[2]), c = midpoint(t[2], t[0]);
      next.push_back({t[0], a, c});
      next.push_back({t[1], b, a});
      next.push_back({t[2], c, b});
      next.push_back({a, b, c});
    }
    s.triangles = next;
  }
  return s;
}

double enclosed_volume(const TriangleMesh& s) {
  double v = 0;
  for (const auto& f : s.triangles) v += s.vertices[f[0]].dot(s.vertices[f[1]].cross(s.vertices[f[2]])) / 6.0;
  return v;
}

double max_edge_length(const TetMesh& m) {
  double longest = 0;
  for (const auto& t : m.tets)
    for (int a = 0; a < 4; ++a)
      for (int b = a + 1; b < 4; ++b) longest = std::max(longest, (m.vertices[t[a]] - m.vertices[t[b]]).norm());
  return longest;
}

TEST(Tetrahedralize, BoxVolumeIsExactAndEdgesRespectMaxEdge) {
  const taut_test::FpTrapsOff third_party_fp;  // gmsh's GMRES (gmm) divides by zero
  const TriangleMesh s = box_surface(Vec3(1.0, 0.5, 0.25), 1);  // 12 triangles
  ASSERT_NEAR(enclosed_volume(s), 0.125, 1e-15);
  const double h = 0.1;
  const TetMesh m = tetrahedralize(s, h, "box.obj");
  expect_valid(m);
  EXPECT_NEAR(total_volume(m), 0.125, 0.125 * 1e-6);
  EXPECT_LE(max_edge_length(m), 1.2 * h);
  EXPECT_GE(max_edge_length(m), 0.7 * h);  // and not needlessly fine
  EXPECT_GT(m.tets.size(), 100u);
  // Deterministic: the same surface gives the same mesh.
  const TetMesh again = tetrahedralize(s, h, "box.obj");
  EXPECT_EQ(again.tets, m.tets);
  EXPECT_EQ(again.vertices, m.vertices);
}

TEST(Tetrahedralize, IcosphereVolumeAndWriteReadBack) {
  const taut_test::FpTrapsOff third_party_fp;  // gmsh's GMRES (gmm) divides by zero
  const TriangleMesh s = icosphere(1.0, 3);  // 1280 triangles
  const double surface_volume = enclosed_volume(s);
  const double h = 0.25;
  const TetMesh m = tetrahedralize(s, h, "sphere.obj");
  expect_valid(m);
  // Gmsh remeshes the faceted input; the new triangles cut its curve by about h^2/(8r), so
  // the volume is a little smaller (the sphere's own volume is 4.19, the faceted one's 4.15).
  EXPECT_NEAR(total_volume(m), surface_volume, 0.02 * surface_volume);
  EXPECT_LE(total_volume(m), surface_volume);
  EXPECT_LE(max_edge_length(m), 1.2 * h);
  const std::string path = (fs::temp_directory_path() / "taut_tetrahedralize_sphere.msh").string();
  write_gmsh(path, m);
  const TetMesh back = read_gmsh(path);
  fs::remove(path);
  EXPECT_EQ(back.tets, m.tets);
  EXPECT_EQ(back.vertices, m.vertices);
}

// keep_surface: the icosphere's own 1280 triangles bound the tets, so the tets fill exactly the
// faceted volume (not the remeshed one's, 1 % less), every surface vertex is a node at its own
// position, and the tets' boundary faces are the surface's triangles; the interior is meshed
// (more nodes than the surface's), the same mesh on a second call. The same through a scene's
// "tetrahedralize" block.
TEST(Tetrahedralize, KeepSurfaceBoundsTheTetsByTheSurfacesOwnTriangles) {
  const taut_test::FpTrapsOff third_party_fp;  // gmsh's GMRES (gmm) divides by zero
  const TriangleMesh s = icosphere(1.0, 3);
  const double surface_volume = enclosed_volume(s);
  const TetMesh m = tetrahedralize(s, 0.25, "sphere.obj", true);
  expect_valid(m);
  EXPECT_NEAR(total_volume(m), surface_volume, 1e-12 * surface_volume);
  EXPECT_GT(m.vertices.size(), s.vertices.size());
  std::map<std::array<double, 3>, Index> node;
  for (std::size_t v = 0; v < m.vertices.size(); ++v) node[{m.vertices[v][0], m.vertices[v][1], m.vertices[v][2]}] = Index(v);
  std::vector<Index> of(s.vertices.size(), -1);
  for (std::size_t v = 0; v < s.vertices.size(); ++v) {
    const auto it = node.find({s.vertices[v][0], s.vertices[v][1], s.vertices[v][2]});
    ASSERT_NE(it, node.end()) << "surface vertex " << v << " is not a node";
    of[v] = it->second;
  }
  // The tets' faces used once are the boundary: the surface's triangles, corner for corner.
  std::map<std::array<Index, 3>, int> faces;
  for (const auto& t : m.tets)
    for (int k = 0; k < 4; ++k) {
      std::array<Index, 3> f{t[(k + 1) % 4], t[(k + 2) % 4], t[(k + 3) % 4]};
      std::sort(f.begin(), f.end());
      ++faces[f];
    }
  std::set<std::array<Index, 3>> boundary, surface;
  for (const auto& [f, n] : faces)
    if (n == 1) boundary.insert(f);
  for (const auto& t : s.triangles) {
    std::array<Index, 3> f{of[t[0]], of[t[1]], of[t[2]]};
    std::sort(f.begin(), f.end());
    surface.insert(f);
  }
  EXPECT_EQ(boundary, surface);
  // Through a scene: a mesh object's "tetrahedralize": {"max_edge", "keep_surface": true}.
  const fs::path dir = fs::temp_directory_path() / "taut_keep_surface";
  fs::create_directories(dir);
  {
    std::ofstream f(dir / "sphere.obj");
    f.precision(17);
    for (const Vec3& x : s.vertices) f << "v " << x[0] << " " << x[1] << " " << x[2] << "\n";
    for (const auto& t : s.triangles) f << "f " << t[0] + 1 << " " << t[1] + 1 << " " << t[2] + 1 << "\n";
  }
  const Model model = build_model(parse_scene(R"({"name": "k", "objects": [{"type": "mesh", "file": "sphere.obj",
      "tetrahedralize": {"max_edge": 0.25, "keep_surface": true}}]})", "k.json", dir.string()), &tetrahedralize);
  const TetMesh again = tetrahedralize(s, 0.25, "sphere.obj", true);
  EXPECT_EQ(again.tets, m.tets);
  EXPECT_EQ(again.vertices, m.vertices);
  EXPECT_EQ(model.rest_position, m.vertices);
  EXPECT_EQ(model.objects[0].tetrahedra.size(), m.tets.size());
  fs::remove_all(dir);
}

TEST(Tetrahedralize, OpenSurfaceIsNamed) {
  const taut_test::FpTrapsOff third_party_fp;  // gmsh's GMRES (gmm) divides by zero
  TriangleMesh s = box_surface(Vec3(1, 1, 1), 1);
  s.triangles.erase(s.triangles.begin() + 10, s.triangles.begin() + 12);  // drop one face
  s.triangle_line.resize(10);
  try {
    tetrahedralize(s, 0.2, "open.obj");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.where().rfind("open.obj:", 0), 0u) << e.what();
    EXPECT_NE(e.message().find("surface is not closed: edge ("), std::string::npos) << e.what();
    EXPECT_NE(e.message().find("has 1 triangle"), std::string::npos) << e.what();
    EXPECT_NE(e.message().find("4 open edges in all"), std::string::npos) << e.what();
  }
}

// A closed surface given face by face (every triangle its own corners, as STL conversions write)
// is tetrahedralised as the welded one: its volume, its corners; with a face missing it is open.
TEST(Tetrahedralize, AnUnweldedClosedSurfaceIsJoined) {
  const taut_test::FpTrapsOff third_party_fp;  // gmsh's GMRES (gmm) divides by zero
  const TriangleMesh welded = box_surface(Vec3(1.0, 0.5, 0.25), 1);
  TriangleMesh s;
  for (const auto& f : welded.triangles) {
    const Index k = static_cast<Index>(s.vertices.size());
    for (Index v : f) s.vertices.push_back(welded.vertices[v]);
    s.triangles.push_back({k, k + 1, k + 2});
  }
  s.triangle_line = welded.triangle_line;
  const TetMesh m = tetrahedralize(s, 0.2, "soup.obj");
  expect_valid(m);
  EXPECT_NEAR(total_volume(m), 0.125, 0.125 * 1e-6);
  for (const Vec3& corner : welded.vertices)
    EXPECT_TRUE(std::any_of(m.vertices.begin(), m.vertices.end(), [&](const Vec3& x) { return x == corner; }));
  s.triangles.pop_back();
  s.triangle_line.pop_back();
  try {
    tetrahedralize(s, 0.2, "soup.obj");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(e.message().find("surface is not closed"), std::string::npos) << e.what();
  }
}

// A closed surface with a zero-area cap (one face split at the midpoint of an edge, the cap
// closing the cut) is re-triangulated (without_zero_area) and meshed: the box's volume (the
// midpoint lies inside a flat side, which Gmsh remeshes).
TEST(Tetrahedralize, AZeroAreaFaceIsRetriangulatedAway) {
  const taut_test::FpTrapsOff third_party_fp;  // gmsh's GMRES (gmm) divides by zero
  TriangleMesh s = box_surface(Vec3(1.0, 0.5, 0.25), 1);
  const auto f = s.triangles[0];
  const Index mid = static_cast<Index>(s.vertices.size());
  s.vertices.push_back((s.vertices[f[0]] + s.vertices[f[1]]) / 2);
  s.triangles[0] = {f[0], mid, f[2]};
  s.triangles.push_back({mid, f[1], f[2]});
  s.triangles.push_back({f[0], f[1], mid});  // the cap
  s.triangle_line.resize(s.triangles.size(), 0);
  const TetMesh m = tetrahedralize(s, 0.2, "cap.obj");
  expect_valid(m);
  EXPECT_NEAR(total_volume(m), 0.125, 0.125 * 1e-6);
}

TEST(Tetrahedralize, SurfaceProblemsAreNamed) {
  const taut_test::FpTrapsOff third_party_fp;  // gmsh's GMRES (gmm) divides by zero
  auto message = [](const TriangleMesh& s, double max_edge = 0.2) {
    try {
      tetrahedralize(s, max_edge, "s.obj");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  TriangleMesh flipped = box_surface(Vec3(1, 1, 1), 1);
  std::swap(flipped.triangles[3][1], flipped.triangles[3][2]);
  EXPECT_NE(message(flipped).find("not consistently oriented"), std::string::npos) << message(flipped);

  TriangleMesh two = box_surface(Vec3(1, 1, 1), 1);
  const TriangleMesh other = box_surface(Vec3(1, 1, 1), 1);
  for (auto t : other.triangles) {
    for (Index& v : t) v += static_cast<Index>(two.vertices.size());
    two.triangles.push_back(t);
  }
  for (const Vec3& x : other.vertices) two.vertices.push_back(x + Vec3(3, 0, 0));
  EXPECT_NE(message(two).find("2 separate closed parts"), std::string::npos) << message(two);

  // A corner pushed through the opposite faces: closed and oriented, but self-intersecting.
  TriangleMesh crossed = box_surface(Vec3(1, 1, 1), 2);
  for (Vec3& x : crossed.vertices)
    if (x == Vec3(1, 1, 1)) x = Vec3(-0.5, -0.4, -0.3);
  EXPECT_NE(message(crossed).find("surface intersects itself"), std::string::npos) << message(crossed);

  // A valid but distorted cube whose remeshed patches collide when coarse: Gmsh 4.8.4 reports
  // overlapping facets at max_edge 0.6 (and meshes it at 0.2), and with its own 12 triangles
  // kept as the boundary (the fallback) it makes no tetrahedra. Both errors become one
  // InputError, and Gmsh stays usable afterwards.
  TriangleMesh folded;
  folded.vertices = {Vec3(0, 0, 0),  Vec3(1, 0, 0), Vec3(-0.547, 0.094, -0.671),  Vec3(0, 1, 0),
                     Vec3(0, 0, 1),  Vec3(1, 0, 1), Vec3(-0.236, -0.547, -0.112), Vec3(-0.626, 2.422, 0.262)};
  for (const auto& q : {std::array<Index, 4>{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4}, {1, 2, 6, 5}, {2, 3, 7, 6}, {3, 0, 4, 7}}) {
    folded.triangles.push_back({q[0], q[1], q[2]});
    folded.triangles.push_back({q[0], q[2], q[3]});
  }
  const std::string gmsh_error = message(folded, 0.6);
  EXPECT_NE(gmsh_error.find("s.obj: Gmsh could not tetrahedralise the surface: "), std::string::npos) << gmsh_error;
  EXPECT_NE(gmsh_error.find("; with the surface's own triangles kept: it made no tetrahedra"), std::string::npos) << gmsh_error;
  EXPECT_NE(gmsh_error.find("a smaller max_edge may help"), std::string::npos) << gmsh_error;
  EXPECT_EQ(message(folded, 0.2), "no error");
  EXPECT_NE(message(box_surface(Vec3(1, 1, 1), 1)).find("no error"), std::string::npos);
  try {
    tetrahedralize(box_surface(Vec3(1, 1, 1), 1), 1e-5, "s.obj");
    ADD_FAILURE() << "no error for a tiny max_edge";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("use a larger max_edge"), std::string::npos) << e.what();
  }
  EXPECT_THROW(tetrahedralize(box_surface(Vec3(1, 1, 1), 1), 0.0, "s.obj"), InputError);
  EXPECT_THROW(tetrahedralize(box_surface(Vec3(1, 1, 1), 1), std::nan(""), "s.obj"), InputError);
}

}  // namespace
}  // namespace taut
