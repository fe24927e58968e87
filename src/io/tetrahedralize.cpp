// A closed triangle surface tetrahedralised with Gmsh (its C API, libgmsh loaded at first use;
// docs/meshes.md).
// The surface is checked first (closed, manifold, consistently oriented, one piece, no
// self-intersections), so the common mistakes get a message naming the edge or the triangles;
// anything Gmsh still rejects becomes an InputError with Gmsh's own message.
#include <taut/error.hpp>
#include <taut/io.hpp>

#include "model/mesh_topology.hpp"

#include <dlfcn.h>
extern "C" {
#include <gmshc.h>
}

#include <algorithm>
#include <clocale>
#include <cmath>
#include <cstdio>
#include <map>
#include <mutex>
#include <numeric>
#include <unordered_map>
#include <string>
#include <type_traits>

namespace taut {

namespace {

// More than this many tets (estimated from the enclosed volume) is a size mistake, not a mesh.
constexpr double kMaxEstimatedTets = 2e7;
// Gmsh's Mesh.MeshSizeMax is a target size: its 3D Delaunay meshes have edges up to about twice
// it. Asking for max_edge / 2 makes max_edge the longest edge (within ~10%, median ~0.65 x
// max_edge; measured on cubes and spheres, docs/meshes.md).
constexpr double kGmshSizePerMaxEdge = 0.5;
// Mean tet volume of such meshes is about 0.027 max_edge^3; the estimate rounds it down.
constexpr double kTetVolumePerMaxEdgeCubed = 0.02;

std::string vertex_name(Index v) { return std::to_string(v + 1); }  // OBJ numbers vertices from 1

std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

class SurfaceCheck {
 public:
  SurfaceCheck(const TriangleMesh& s, const std::string& where) : s_(s), where_(where) {}

  std::string at(std::size_t t) const {
    return t < s_.triangle_line.size() ? where_ + ":" + std::to_string(s_.triangle_line[t]) : where_;
  }

  std::string tri_name(std::size_t t) const {
    const auto& f = s_.triangles[t];
    std::string n = "triangle (" + vertex_name(f[0]) + ", " + vertex_name(f[1]) + ", " + vertex_name(f[2]) + ")";
    if (t < s_.triangle_line.size()) n += " on line " + std::to_string(s_.triangle_line[t]);
    return n;
  }

  // Every edge in exactly two triangles that traverse it in opposite directions.
  void edges() const {
    struct Use { std::size_t tri; bool forward; };
    std::map<std::pair<Index, Index>, std::vector<Use>> uses;
    for (std::size_t t = 0; t < s_.triangles.size(); ++t)
      for (int k = 0; k < 3; ++k) {
        const Index a = s_.triangles[t][k], b = s_.triangles[t][(k + 1) % 3];
        uses[{std::min(a, b), std::max(a, b)}].push_back({t, a < b});
      }
    // The first problem in triangle order, so the message does not depend on the map order.
    std::size_t open_edges = 0, best_tri = s_.triangles.size();
    std::string best_what;
    for (const auto& [edge, u] : uses) {
      std::string what;
      const std::string e = "edge (" + vertex_name(edge.first) + ", " + vertex_name(edge.second) + ")";
      if (u.size() == 1) {
        ++open_edges;
        what = "surface is not closed: " + e + " has 1 triangle (" + tri_name(u[0].tri) + "); close the hole";
      } else if (u.size() > 2) {
        what = "surface is not manifold: " + e + " has " + std::to_string(u.size()) + " triangles";
      } else if (u[0].forward == u[1].forward) {
        what = "surface is not consistently oriented: " + tri_name(u[0].tri) + " and " + tri_name(u[1].tri) +
               " traverse " + e + " in the same direction; flip one of them";
      } else {
        continue;
      }
      const std::size_t t = std::min_element(u.begin(), u.end(), [](const Use& a, const Use& b) { return a.tri < b.tri; })->tri;
      if (t < best_tri) { best_tri = t; best_what = what; }
    }
    if (best_tri < s_.triangles.size()) {
      if (open_edges > 1 && best_what.rfind("surface is not closed", 0) == 0)
        best_what += " (" + std::to_string(open_edges) + " open edges in all)";
      throw InputError(at(best_tri), best_what);
    }
  }

  void degenerate_triangles(double scale) const {
    for (std::size_t t = 0; t < s_.triangles.size(); ++t) {
      const auto& f = s_.triangles[t];
      const Vec3 n = (s_.vertices[f[1]] - s_.vertices[f[0]]).cross(s_.vertices[f[2]] - s_.vertices[f[0]]);
      if (!(n.norm() > 1e-14 * scale * scale))
        throw InputError(at(t), tri_name(t) + " has zero area (its vertices are collinear or coincide)");
    }
  }

  // One connected piece (by shared edges).
  void connected() const {
    const std::size_t n = s_.triangles.size();
    std::vector<std::size_t> parent(n);
    std::iota(parent.begin(), parent.end(), 0);
    auto find = [&](std::size_t x) {
      while (parent[x] != x) x = parent[x] = parent[parent[x]];
      return x;
    };
    std::map<std::pair<Index, Index>, std::size_t> first;
    for (std::size_t t = 0; t < n; ++t)
      for (int k = 0; k < 3; ++k) {
        const Index a = s_.triangles[t][k], b = s_.triangles[t][(k + 1) % 3];
        auto [it, fresh] = first.emplace(std::make_pair(std::min(a, b), std::max(a, b)), t);
        if (!fresh) parent[find(t)] = find(it->second);
      }
    std::size_t pieces = 0, second = 0;
    for (std::size_t t = 0; t < n; ++t)
      if (find(t) == t && pieces++ == 1) second = t;
    if (pieces > 1)
      throw InputError(at(second), "surface has " + std::to_string(pieces) + " separate closed parts (" + tri_name(second) +
                                       " is not connected to " + tri_name(0) + "); tetrahedralise one closed surface at a time");
  }

  // Pairs of triangles that cross each other, found through a uniform grid. Triangles sharing
  // an edge are not tested (they could only overlap coplanar, folded back).
  void self_intersections(const Vec3& lo, const Vec3& hi) const {
    const std::size_t n = s_.triangles.size();
    const Vec3 size = (hi - lo).cwiseMax(Vec3::Constant(1e-300));
    const double cells_per_axis = std::clamp(std::cbrt(static_cast<double>(n)), 1.0, 128.0);
    const double cell = size.maxCoeff() / cells_per_axis;
    std::array<int, 3> dims{};
    for (int k = 0; k < 3; ++k) dims[k] = std::max(1, static_cast<int>(std::ceil(size[k] / cell)));
    auto cell_of = [&](const Vec3& x, int k) {
      return std::clamp(static_cast<int>((x[k] - lo[k]) / cell), 0, dims[k] - 1);
    };
    std::unordered_map<long long, std::vector<std::size_t>> grid;
    std::vector<std::array<int, 6>> range(n);
    for (std::size_t t = 0; t < n; ++t) {
      const auto& f = s_.triangles[t];
      Vec3 a = s_.vertices[f[0]], b = a;
      for (int c = 1; c < 3; ++c) { a = a.cwiseMin(s_.vertices[f[c]]); b = b.cwiseMax(s_.vertices[f[c]]); }
      for (int k = 0; k < 3; ++k) { range[t][k] = cell_of(a, k); range[t][3 + k] = cell_of(b, k); }
      for (int i = range[t][0]; i <= range[t][3]; ++i)
        for (int j = range[t][1]; j <= range[t][4]; ++j)
          for (int l = range[t][2]; l <= range[t][5]; ++l)
            grid[(static_cast<long long>(i) * dims[1] + j) * dims[2] + l].push_back(t);
    }
    std::vector<std::size_t> seen(n, n);
    for (std::size_t t = 0; t < n; ++t) {
      for (int i = range[t][0]; i <= range[t][3]; ++i)
        for (int j = range[t][1]; j <= range[t][4]; ++j)
          for (int l = range[t][2]; l <= range[t][5]; ++l) {
            const auto it = grid.find((static_cast<long long>(i) * dims[1] + j) * dims[2] + l);
            for (std::size_t u : it->second) {
              if (u <= t || seen[u] == t) continue;
              seen[u] = t;
              if (!triangles_cross(t, u)) continue;
              throw InputError(at(t), "surface intersects itself: " + tri_name(t) + " crosses " + tri_name(u) +
                                          "; fix the surface so it bounds one volume");
            }
          }
    }
  }

 private:

  // Does segment pq pass through the interior of triangle abc (strictly, with a small margin)?
  static bool segment_crosses(const Vec3& p, const Vec3& q, const Vec3& a, const Vec3& b, const Vec3& c) {
    const Vec3 n = (b - a).cross(c - a);
    const double dp = n.dot(p - a), dq = n.dot(q - a);
    const double eps = 1e-12 * n.norm() * ((q - p).norm() + (b - a).norm());
    if ((dp > eps && dq > eps) || (dp < -eps && dq < -eps) || std::abs(dp - dq) <= eps) return false;
    const Vec3 x = p + (q - p) * (dp / (dp - dq));
    const double w0 = n.dot((b - a).cross(x - a)), w1 = n.dot((c - b).cross(x - b)), w2 = n.dot((a - c).cross(x - c));
    const double tol = 1e-12 * n.squaredNorm();
    return (w0 > tol && w1 > tol && w2 > tol) || (w0 < -tol && w1 < -tol && w2 < -tol);
  }

  // Non-coplanar triangles cross when an edge of one passes through the interior of the other.
  // With one shared vertex, only the edges opposite it can (the others meet the plane there).
  bool triangles_cross(std::size_t t, std::size_t u) const {
    const auto& f = s_.triangles[t];
    const auto& g = s_.triangles[u];
    const auto& x = s_.vertices;
    int shared = 0, fk = -1, gk = -1;
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b)
        if (f[a] == g[b]) { ++shared; fk = a; gk = b; }
    if (shared >= 2) return false;
    for (int k = 0; k < 3; ++k) {
      const bool f_edge = shared == 0 || k == (fk + 1) % 3;  // edge k..k+1 avoids the shared vertex
      const bool g_edge = shared == 0 || k == (gk + 1) % 3;
      if (f_edge && segment_crosses(x[f[k]], x[f[(k + 1) % 3]], x[g[0]], x[g[1]], x[g[2]])) return true;
      if (g_edge && segment_crosses(x[g[k]], x[g[(k + 1) % 3]], x[f[0]], x[f[1]], x[f[2]])) return true;
    }
    return false;
  }

  const TriangleMesh& s_;
  const std::string& where_;
};

// Gmsh keeps one global model: one tetrahedralisation at a time.
std::mutex gmsh_mutex;

// Gmsh's C API (gmshc.h), loaded at the first tetrahedralisation: libgmsh brings OpenCASCADE,
// FLTK and X11 with it (about 90 shared libraries), whose dynamic linking cost every start of a
// program linking it about 135 ms on the 2-vCPU host (docs/benchmarks.md, "Start-up"), and only
// this needs it. Each call reports failure in its ierr; the message is in Gmsh's logger.
struct GmshApi {
  decltype(&gmshInitialize) initialize;
  decltype(&gmshFinalize) finalize;
  decltype(&gmshFree) free;
  decltype(&gmshOptionSetNumber) option_set_number;
  decltype(&gmshLoggerStart) logger_start;
  decltype(&gmshLoggerStop) logger_stop;
  decltype(&gmshLoggerGet) logger_get;
  decltype(&gmshLoggerGetLastError) logger_get_last_error;
  decltype(&gmshModelAdd) model_add;
  decltype(&gmshModelAddDiscreteEntity) add_discrete_entity;
  decltype(&gmshModelGetEntities) get_entities;
  decltype(&gmshModelMeshAddNodes) add_nodes;
  decltype(&gmshModelMeshAddElementsByType) add_elements_by_type;
  decltype(&gmshModelMeshClassifySurfaces) classify_surfaces;
  decltype(&gmshModelMeshCreateGeometry) create_geometry;
  decltype(&gmshModelGeoAddSurfaceLoop) add_surface_loop;
  decltype(&gmshModelGeoAddVolume) add_volume;
  decltype(&gmshModelGeoSynchronize) synchronize;
  decltype(&gmshModelMeshGenerate) generate;
  decltype(&gmshModelMeshGetNodes) get_nodes;
  decltype(&gmshModelMeshGetElementsByType) get_elements_by_type;
};

#define TAUT_STRINGIFY2(x) #x
#define TAUT_STRINGIFY(x) TAUT_STRINGIFY2(x)
// The library of the API version compiled against (Debian's libgmsh4.8: libgmsh.so.4.8), else
// the development link.
constexpr const char* gmsh_names[] = {
    "libgmsh.so." TAUT_STRINGIFY(GMSH_API_VERSION_MAJOR) "." TAUT_STRINGIFY(GMSH_API_VERSION_MINOR), "libgmsh.so"};

// Loaded once (under gmsh_mutex); an InputError at `where` where it cannot be.
const GmshApi& gmsh_api(const std::string& where) {
  static GmshApi api{};
  static std::string failure;
  static bool tried = false;
  if (!tried) {
    tried = true;
    void* lib = nullptr;
    for (const char* name : gmsh_names)
      if ((lib = dlopen(name, RTLD_NOW | RTLD_LOCAL))) break;
    if (!lib) {
      const char* e = dlerror();
      failure = std::string("tetrahedralisation needs Gmsh ") + GMSH_API_VERSION + " (" + gmsh_names[0] +
                ", Debian package libgmsh4.8): " + (e ? e : "not found");
    } else {
      auto bind = [&](auto& f, const char* symbol) {
        f = reinterpret_cast<std::remove_reference_t<decltype(f)>>(dlsym(lib, symbol));
        if (!f && failure.empty()) failure = std::string("Gmsh's library lacks ") + symbol;
      };
      bind(api.initialize, "gmshInitialize");
      bind(api.finalize, "gmshFinalize");
      bind(api.free, "gmshFree");
      bind(api.option_set_number, "gmshOptionSetNumber");
      bind(api.logger_start, "gmshLoggerStart");
      bind(api.logger_stop, "gmshLoggerStop");
      bind(api.logger_get, "gmshLoggerGet");
      bind(api.logger_get_last_error, "gmshLoggerGetLastError");
      bind(api.model_add, "gmshModelAdd");
      bind(api.add_discrete_entity, "gmshModelAddDiscreteEntity");
      bind(api.get_entities, "gmshModelGetEntities");
      bind(api.add_nodes, "gmshModelMeshAddNodes");
      bind(api.add_elements_by_type, "gmshModelMeshAddElementsByType");
      bind(api.classify_surfaces, "gmshModelMeshClassifySurfaces");
      bind(api.create_geometry, "gmshModelMeshCreateGeometry");
      bind(api.add_surface_loop, "gmshModelGeoAddSurfaceLoop");
      bind(api.add_volume, "gmshModelGeoAddVolume");
      bind(api.synchronize, "gmshModelGeoSynchronize");
      bind(api.generate, "gmshModelMeshGenerate");
      bind(api.get_nodes, "gmshModelMeshGetNodes");
      bind(api.get_elements_by_type, "gmshModelMeshGetElementsByType");
    }
  }
  if (!failure.empty()) throw InputError(where, failure);
  return api;
}

// A failed Gmsh call (its ierr; `what` empty: Gmsh's own message says why), or a mesh with no
// tetrahedra, thrown out of gmsh_tetrahedralize and caught below it.
struct GmshCallFailed {
  std::string what;
};

void check(int ierr) {
  if (ierr) throw GmshCallFailed{};
}

std::string gmsh_failure(const GmshApi& g) {
  std::string error;
  int ierr = 0;
  char* last = nullptr;
  g.logger_get_last_error(&last, &ierr);
  if (last) {
    if (!ierr) error = last;
    g.free(last);
  }
  if (error.empty()) {
    char** log = nullptr;
    std::size_t n = 0;
    g.logger_get(&log, &n, &ierr);
    if (log) {
      for (std::size_t i = n; i-- > 0;)
        if (error.empty() && std::string(log[i]).rfind("Error", 0) == 0) error = log[i];
      for (std::size_t i = 0; i < n; ++i) g.free(log[i]);
      g.free(log);
    }
  }
  while (!error.empty() && (error.back() == ' ' || error.back() == '\n')) error.pop_back();
  return error.empty() ? "unknown error" : error;
}

// An array the C API allocated, copied out and freed.
template <class T>
void take(const GmshApi& g, T* data, std::size_t n, std::vector<T>& out) {
  out.assign(data, data + (data ? n : 0));
  if (data) g.free(data);
}

// The Gmsh pipeline of its tutorial t13: classify the triangles into smooth patches (edges
// sharper than 40 degrees become curves), give each patch a parametrisation, bound a volume
// by them and mesh it so that no edge is much longer than `max_edge`.
// With `remesh` false, the fallback where Gmsh cannot parametrise the patches ("Wrong topology
// of boundary mesh for parametrization" on some scanned surfaces, overlapping remeshed patches
// on distorted ones), and for keep_surface: the surface's own triangles bound the volume, and
// the interior is meshed from their sizes (Gmsh 4.8's Delaunay refinement of a discrete volume
// does not refine to Mesh.MeshSizeMax; HXT does, but its meshes differ from call to call).
void gmsh_tetrahedralize(const GmshApi& g, const TriangleMesh& s, double max_edge, bool remesh,
                         std::vector<std::size_t>& node_tags, std::vector<double>& coords,
                         std::vector<std::size_t>& tet_nodes) {
  int ierr = 0;
  g.option_set_number("General.Terminal", 0, &ierr);
  check(ierr);
  g.option_set_number("General.NumThreads", 1, &ierr);  // deterministic meshes
  check(ierr);
  g.logger_start(&ierr);
  check(ierr);
  g.model_add(remesh ? "taut_surface" : "taut_surface_kept", &ierr);  // a fresh model, current
  check(ierr);
  const int surface = g.add_discrete_entity(2, -1, nullptr, 0, &ierr);
  check(ierr);
  // The vertices some triangle uses (a joined seam leaves its copies unused), tagged index + 1.
  std::vector<char> used(s.vertices.size(), 0);
  for (const auto& f : s.triangles)
    for (Index v : f) used[std::size_t(v)] = 1;
  std::vector<std::size_t> tags;
  std::vector<double> xyz;
  xyz.reserve(3 * s.vertices.size());
  for (std::size_t v = 0; v < s.vertices.size(); ++v)
    if (used[v]) {
      tags.push_back(v + 1);
      xyz.insert(xyz.end(), {s.vertices[v][0], s.vertices[v][1], s.vertices[v][2]});
    }
  g.add_nodes(2, surface, tags.data(), tags.size(), xyz.data(), xyz.size(), nullptr, 0, &ierr);
  check(ierr);
  std::vector<std::size_t> tri;
  tri.reserve(3 * s.triangles.size());
  for (const auto& f : s.triangles)
    for (Index v : f) tri.push_back(static_cast<std::size_t>(v) + 1);
  g.add_elements_by_type(surface, 2, nullptr, 0, tri.data(), tri.size(), &ierr);
  check(ierr);
  std::vector<int> patch_tags{surface};
  if (remesh) {
    g.classify_surfaces(40.0 * M_PI / 180.0, 1, 1, M_PI, 1, &ierr);
    check(ierr);
    g.create_geometry(nullptr, 0, &ierr);
    check(ierr);
    int* dim_tags = nullptr;
    std::size_t dim_tags_n = 0;
    g.get_entities(&dim_tags, &dim_tags_n, 2, &ierr);
    std::vector<int> entities;
    take(g, dim_tags, dim_tags_n, entities);
    check(ierr);
    patch_tags.clear();
    for (std::size_t k = 1; k < entities.size(); k += 2) patch_tags.push_back(entities[k]);
  }
  int loop = g.add_surface_loop(patch_tags.data(), patch_tags.size(), -1, &ierr);
  check(ierr);
  g.add_volume(&loop, 1, -1, &ierr);
  check(ierr);
  g.synchronize(&ierr);
  check(ierr);
  g.option_set_number("Mesh.MeshSizeMax", kGmshSizePerMaxEdge * max_edge, &ierr);
  check(ierr);

  g.generate(3, &ierr);
  check(ierr);
  std::size_t* ntags = nullptr;
  double *xyz_out = nullptr, *parametric = nullptr;
  std::size_t ntags_n = 0, xyz_n = 0, parametric_n = 0;
  g.get_nodes(&ntags, &ntags_n, &xyz_out, &xyz_n, &parametric, &parametric_n, -1, -1, 1, 0, &ierr);
  take(g, ntags, ntags_n, node_tags);
  take(g, xyz_out, xyz_n, coords);
  std::vector<double> unused_parametric;
  take(g, parametric, parametric_n, unused_parametric);
  check(ierr);
  std::size_t *etags = nullptr, *enodes = nullptr;
  std::size_t etags_n = 0, enodes_n = 0;
  g.get_elements_by_type(4, &etags, &etags_n, &enodes, &enodes_n, -1, 0, 1, &ierr);
  std::vector<std::size_t> tet_tags;
  take(g, etags, etags_n, tet_tags);
  take(g, enodes, enodes_n, tet_nodes);
  check(ierr);
  if (tet_nodes.empty()) throw GmshCallFailed{"it made no tetrahedra"};
}

}  // namespace

TetMesh tetrahedralize(const TriangleMesh& read, double max_edge, const std::string& where, bool keep_surface) {
  // An unwelded export's seams joined (seam_joins: a closed surface given face by face is
  // closed); the vertices keep their numbers, so the checks below name the file's own.
  TriangleMesh surface = read;
  surface.triangles = joined(std::move(surface.triangles), seam_joins(read.triangles, {&read.vertices}));
  retriangulate_zero_area(surface, {&surface.vertices}, where);  // a pole's needles, collinear caps
  if (!(max_edge > 0) || !std::isfinite(max_edge))
    throw InputError(where, "max_edge must be a positive length, not " + fmt(max_edge));
  if (surface.triangles.size() < 4) throw InputError(where, "a closed surface needs at least 4 triangles");
  Vec3 lo = surface.vertices[surface.triangles[0][0]], hi = lo;
  for (const auto& f : surface.triangles)
    for (Index v : f) { lo = lo.cwiseMin(surface.vertices[v]); hi = hi.cwiseMax(surface.vertices[v]); }
  const double scale = (hi - lo).maxCoeff();

  SurfaceCheck check(surface, where);
  check.degenerate_triangles(scale);
  check.edges();
  check.connected();
  check.self_intersections(lo, hi);

  // Enclosed volume by the divergence theorem: sum over triangles of x0·(x1×x2)/6.
  double volume = 0;
  for (const auto& f : surface.triangles)
    volume += surface.vertices[f[0]].dot(surface.vertices[f[1]].cross(surface.vertices[f[2]])) / 6.0;
  volume = std::abs(volume);
  if (!(volume > 1e-12 * scale * scale * scale)) throw InputError(where, "surface encloses no volume");
  const double estimate = volume / (kTetVolumePerMaxEdgeCubed * max_edge * max_edge * max_edge);
  if (estimate > kMaxEstimatedTets)
    throw InputError(where, "max_edge " + fmt(max_edge) + " would give about " + fmt(estimate) +
                                " tetrahedra (more than " + fmt(kMaxEstimatedTets) + "); use a larger max_edge");

  std::vector<std::size_t> node_tags, tet_nodes;
  std::vector<double> coords;
  {
    std::lock_guard<std::mutex> lock(gmsh_mutex);
    const GmshApi& g = gmsh_api(where);
    // Gmsh's initialisation sets the C locale from the environment; the caller's is put back below.
    const char* locale_now = std::setlocale(LC_ALL, nullptr);
    const std::string saved_locale = locale_now ? locale_now : "C";
    int ierr = 0;
    g.initialize(0, nullptr, 0, &ierr);
    std::string failure;
    if (ierr) failure = "Gmsh did not start";
    else
      try {
        try {
          if (keep_surface) throw GmshCallFailed{"keep_surface"};
          gmsh_tetrahedralize(g, surface, max_edge, true, node_tags, coords, tet_nodes);
        } catch (const GmshCallFailed& e) {
          // The remeshing failed: the surface's own triangles, kept (the error is the first's
          // where that fails too).
          failure = e.what.empty() ? gmsh_failure(g) : e.what;
          node_tags.clear();
          coords.clear();
          tet_nodes.clear();
          gmsh_tetrahedralize(g, surface, max_edge, false, node_tags, coords, tet_nodes);
          failure.clear();
        }
      } catch (const GmshCallFailed& e) {
        const std::string kept = e.what.empty() ? gmsh_failure(g) : e.what;
        failure = keep_surface ? "with the surface's own triangles kept: " + kept
                               : failure + "; with the surface's own triangles kept: " + kept;
      } catch (const std::bad_alloc&) {
        failure = "out of memory";
      }
    g.logger_stop(&ierr);
    g.finalize(&ierr);
    std::setlocale(LC_ALL, saved_locale.c_str());
    if (!failure.empty())
      throw InputError(where, "Gmsh could not tetrahedralise the surface: " + failure +
                                  " (if parts of the surface are thinner than max_edge " + fmt(max_edge) +
                                  ", a smaller max_edge may help)");
  }

  // Gmsh tags -> compact indices, only nodes some tet uses, in Gmsh's node order.
  std::unordered_map<std::size_t, std::size_t> slot;
  for (std::size_t i = 0; i < node_tags.size(); ++i) slot.emplace(node_tags[i], i);
  std::vector<Index> index(node_tags.size(), -1);
  for (std::size_t tag : tet_nodes) {
    const auto it = slot.find(tag);
    if (it == slot.end()) throw InputError(where, "Gmsh returned a tetrahedron with an unknown node");
    index[it->second] = 0;
  }
  TetMesh mesh;
  for (std::size_t i = 0; i < node_tags.size(); ++i)
    if (index[i] == 0) {
      index[i] = static_cast<Index>(mesh.vertices.size());
      mesh.vertices.emplace_back(coords[3 * i], coords[3 * i + 1], coords[3 * i + 2]);
    }
  mesh.tets.reserve(tet_nodes.size() / 4);
  for (std::size_t t = 0; t + 3 < tet_nodes.size(); t += 4) {
    std::array<Index, 4> tet{};
    for (int c = 0; c < 4; ++c) tet[c] = index[slot.at(tet_nodes[t + c])];
    const Vec3& x0 = mesh.vertices[tet[0]];
    const double six_volume =
        (mesh.vertices[tet[1]] - x0).dot((mesh.vertices[tet[2]] - x0).cross(mesh.vertices[tet[3]] - x0));
    if (six_volume < 0) std::swap(tet[1], tet[2]);  // Gmsh orients positively; make sure
    if (six_volume == 0) throw InputError(where, "Gmsh produced a flat tetrahedron; try another max_edge");
    mesh.tets.push_back(tet);
  }
  if (mesh.tets.empty()) throw InputError(where, "Gmsh produced no tetrahedra (is max_edge far larger than the surface?)");
  return mesh;
}

}  // namespace taut
