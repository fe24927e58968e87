// Tetrahedral meshes in and out: TetGen .node/.ele and Gmsh ASCII .msh 2.2 and 4.1
// (docs/meshes.md). Every reader error is an InputError naming `path:line`.
#include "io/frame_writer.hpp"

#include <taut/error.hpp>
#include <taut/io.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string_view>
#include <unordered_map>

namespace taut {

namespace {

// Counts larger than this are a corrupt header, not a mesh (and never reach reserve()).
constexpr long long kMaxCount = 1'000'000'000;
// A tet whose 6 x volume is below this times its longest edge cubed is degenerate (a regular
// tet has 0.707): flatter than that it has no invertible rest shape.
constexpr double kDegenerateTetRatio = 1e-10;

// A text file read line by line; tokens are separated by blanks. `strip_hash` drops
// everything from '#' on (TetGen comments).
class LineReader {
 public:
  LineReader(const std::string& path, bool strip_hash) : path_(path), strip_hash_(strip_hash) {
    in_.open(path, std::ios::binary);
    if (!in_) throw InputError(path, "cannot open the mesh file");
  }

  // Next line with at least one token; false at the end of the file.
  bool next() {
    while (io_detail::read_text_line(in_, line_, line_no_ == 0)) {
      ++line_no_;
      if (strip_hash_) {
        const auto h = line_.find('#');
        if (h != std::string::npos) line_.erase(h);
      }
      split();
      if (!tokens_.empty()) return true;
    }
    tokens_.clear();
    at_end_ = true;
    return false;
  }

  const std::vector<std::string_view>& tokens() const { return tokens_; }
  std::string_view token(std::size_t k) const { return tokens_[k]; }
  std::size_t size() const { return tokens_.size(); }
  int line() const { return line_no_; }
  bool at_end() const { return at_end_; }
  const std::string& path() const { return path_; }
  std::string where() const { return path_ + ":" + std::to_string(line_no_); }
  [[noreturn]] void fail(const std::string& what) const { throw InputError(where(), what); }

  long long integer(std::size_t k, const char* what) const {
    if (k >= tokens_.size()) fail(std::string("missing ") + what);
    const std::string_view t = tokens_[k];
    long long v = 0;
    auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
    if (ec != std::errc() || p != t.data() + t.size())
      fail(std::string("bad ") + what + " '" + std::string(t) + "' (expected an integer)");
    return v;
  }

  long long count(std::size_t k, const char* what) const {
    const long long v = integer(k, what);
    if (v < 0 || v > kMaxCount) fail(std::string("bad ") + what + " " + std::to_string(v));
    return v;
  }

  double real(std::size_t k, const char* what) const {
    if (k >= tokens_.size()) fail(std::string("missing ") + what);
    const std::string_view t = tokens_[k];
    double v = 0;
    auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
    if (ec == std::errc::result_out_of_range && p == t.data() + t.size())
      fail(std::string(what) + " '" + std::string(t) + "' is not finite (out of range)");
    if (ec != std::errc() || p != t.data() + t.size())
      fail(std::string("bad ") + what + " '" + std::string(t) + "' (expected a number)");
    if (!std::isfinite(v)) fail(std::string(what) + " '" + std::string(t) + "' is not finite");
    return v;
  }

  Vec3 point(std::size_t k) const {
    if (tokens_.size() < k + 3) fail("a node needs 3 coordinates");
    return Vec3(real(k, "x coordinate"), real(k + 1, "y coordinate"), real(k + 2, "z coordinate"));
  }

 private:
  void split() {
    tokens_.clear();
    std::string_view s(line_);
    std::size_t i = 0;
    while (true) {
      i = s.find_first_not_of(" \t\r\v\f", i);
      if (i == std::string_view::npos) break;
      std::size_t e = s.find_first_of(" \t\r\v\f", i);
      if (e == std::string_view::npos) e = s.size();
      tokens_.push_back(s.substr(i, e - i));
      i = e;
    }
  }

  std::string path_;
  bool strip_hash_;
  std::ifstream in_;
  std::string line_;
  std::vector<std::string_view> tokens_;
  int line_no_ = 0;
  bool at_end_ = false;
};

// A mesh as read: vertices in file order, tets with the file's element number and line.
struct RawMesh {
  std::vector<Vec3> vertices;
  std::vector<std::array<Index, 4>> tets;
  std::vector<long long> tet_number;  // the element's number (tag) as written in the file
  std::vector<int> tet_line;          // the line it is on
};

// Checks every tet (repeated nodes, zero volume, inversion), then keeps only the vertices some
// tet uses, in file order.
TetMesh finish_mesh(RawMesh raw, const std::string& path) {
  if (raw.tets.empty()) throw InputError(path, "the mesh has no tetrahedra (4-node tetrahedral elements)");
  std::size_t inverted = 0, first_inverted = 0;
  for (std::size_t t = 0; t < raw.tets.size(); ++t) {
    const auto& tet = raw.tets[t];
    const std::string where = path + ":" + std::to_string(raw.tet_line[t]);
    const std::string name = "element " + std::to_string(raw.tet_number[t]);
    for (int a = 0; a < 4; ++a)
      for (int b = a + 1; b < 4; ++b)
        if (tet[a] == tet[b]) throw InputError(where, name + " is degenerate (zero volume): it repeats a node");
    const Vec3& x0 = raw.vertices[tet[0]];
    const Vec3 e1 = raw.vertices[tet[1]] - x0, e2 = raw.vertices[tet[2]] - x0, e3 = raw.vertices[tet[3]] - x0;
    const double six_volume = e1.dot(e2.cross(e3));
    const double longest = std::max({e1.norm(), e2.norm(), e3.norm(), (e2 - e1).norm(), (e3 - e1).norm(), (e3 - e2).norm()});
    if (!(std::abs(six_volume) > kDegenerateTetRatio * longest * longest * longest))
      throw InputError(where, name + " is degenerate (zero volume: its 4 nodes are coplanar); remove or fix it");
    if (six_volume < 0 && inverted++ == 0) first_inverted = t;
  }
  // Every tet inverted: the file's node order is the mirror of ours (a mesh exported with a
  // negative scale, or by a program of the other convention), consistent, not broken: each tet
  // is reversed (nodes 1 and 2 swapped). Some inverted: a broken mesh, named.
  if (inverted == raw.tets.size()) {
    for (auto& tet : raw.tets) std::swap(tet[1], tet[2]);
    inverted = 0;
  }
  if (inverted > 0) {
    const std::size_t t = first_inverted;
    const std::string where = path + ":" + std::to_string(raw.tet_line[t]);
    std::string what = "element " + std::to_string(raw.tet_number[t]) +
                       " is inverted (negative volume); reorient it (swap two of its nodes) or fix the mesh";
    if (inverted > 1)
      what += " (" + std::to_string(inverted) + " of " + std::to_string(raw.tets.size()) + " elements are inverted)";
    throw InputError(where, what);
  }
  // Keep the used vertices, in file order.
  std::vector<Index> new_index(raw.vertices.size(), -1);
  for (const auto& tet : raw.tets)
    for (Index v : tet) new_index[v] = 0;
  TetMesh mesh;
  for (std::size_t v = 0; v < raw.vertices.size(); ++v)
    if (new_index[v] == 0) {
      new_index[v] = static_cast<Index>(mesh.vertices.size());
      mesh.vertices.push_back(raw.vertices[v]);
    }
  mesh.tets.reserve(raw.tets.size());
  for (const auto& tet : raw.tets)
    mesh.tets.push_back({new_index[tet[0]], new_index[tet[1]], new_index[tet[2]], new_index[tet[3]]});
  return mesh;
}

std::string lower_extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

std::string replace_extension(const std::string& path, const std::string& ext) {
  return std::filesystem::path(path).replace_extension(ext).string();
}

// ---- TetGen ------------------------------------------------------------------------------

// .node: "<count> <dimension 3> <attributes> <boundary markers 0|1>", then
// "<index> <x> <y> <z> [attributes] [marker]". The first index (0 or 1) is the numbering base.
void read_tetgen_nodes(const std::string& path, std::vector<Vec3>& vertices, long long& base) {
  LineReader r(path, true);
  if (!r.next()) throw InputError(path, "empty .node file (expected '<nodes> 3 <attributes> <markers>')");
  const long long n = r.count(0, "node count");
  if (r.size() >= 2) {
    const long long dim = r.integer(1, "dimension");
    if (dim != 3) r.fail("dimension " + std::to_string(dim) + " is not supported (tetrahedral meshes are 3D)");
  }
  if (n == 0) r.fail("the .node file declares 0 nodes");
  vertices.clear();
  vertices.reserve(static_cast<std::size_t>(std::min<long long>(n, 1 << 20)));
  for (long long k = 0; k < n; ++k) {
    if (!r.next())
      throw InputError(path + ":" + std::to_string(r.line()), "truncated .node file: the header declares " +
                                                                   std::to_string(n) + " nodes, found " + std::to_string(k));
    const long long index = r.integer(0, "node index");
    if (k == 0) {
      if (index != 0 && index != 1) r.fail("the first node is numbered " + std::to_string(index) + " (expected 0 or 1)");
      base = index;
    } else if (index != base + k) {
      r.fail("node numbers must be consecutive: expected " + std::to_string(base + k) + ", found " + std::to_string(index));
    }
    vertices.push_back(r.point(1));
  }
  if (r.next()) r.fail("more nodes than the header's count " + std::to_string(n));
}

// .ele: "<count> <nodes per tet 4|10> <region attribute 0|1>", then "<index> <n1> ... [attr]".
void read_tetgen_elements(const std::string& path, long long base, RawMesh& raw) {
  LineReader r(path, true);
  if (!r.next()) throw InputError(path, "empty .ele file (expected '<tetrahedra> <4|10> <attributes>')");
  const long long n = r.count(0, "tetrahedron count");
  long long per_tet = 4;
  if (r.size() >= 2) per_tet = r.integer(1, "nodes per tetrahedron");
  if (per_tet != 4 && per_tet != 10)
    r.fail("nodes per tetrahedron must be 4 or 10, not " + std::to_string(per_tet));
  const long long nodes = static_cast<long long>(raw.vertices.size());
  raw.tets.reserve(static_cast<std::size_t>(std::min<long long>(n, 1 << 20)));
  for (long long k = 0; k < n; ++k) {
    if (!r.next())
      throw InputError(path + ":" + std::to_string(r.line()), "truncated .ele file: the header declares " +
                                                                   std::to_string(n) + " tetrahedra, found " + std::to_string(k));
    const long long number = r.integer(0, "tetrahedron index");
    if (static_cast<long long>(r.size()) < 1 + per_tet)
      r.fail("element " + std::to_string(number) + " has " + std::to_string(r.size() - 1) + " nodes, expected " +
             std::to_string(per_tet));
    std::array<Index, 4> tet{};
    // A 10-node tet lists its 4 corners first; the 6 edge nodes are not used.
    for (int c = 0; c < 4; ++c) {
      const long long v = r.integer(static_cast<std::size_t>(1 + c), "node index");
      if (v < base || v >= base + nodes)
        r.fail("element " + std::to_string(number) + ": node " + std::to_string(v) + " is out of range (the .node file has nodes " +
               std::to_string(base) + ".." + std::to_string(base + nodes - 1) + ")");
      tet[c] = static_cast<Index>(v - base);
    }
    raw.tets.push_back(tet);
    raw.tet_number.push_back(number);
    raw.tet_line.push_back(r.line());
  }
  if (r.next()) r.fail("more tetrahedra than the header's count " + std::to_string(n));
}

// ---- Gmsh --------------------------------------------------------------------------------

// Nodes per element for the Gmsh element types a file is likely to hold (0: unknown).
int gmsh_nodes_per_element(long long type) {
  switch (type) {
    case 1: return 2;    // line
    case 2: return 3;    // triangle
    case 3: return 4;    // quadrangle
    case 4: return 4;    // tetrahedron
    case 5: return 8;    // hexahedron
    case 6: return 6;    // prism
    case 7: return 5;    // pyramid
    case 8: return 3;    // 3-node line
    case 9: return 6;    // 6-node triangle
    case 10: return 9;   // 9-node quadrangle
    case 11: return 10;  // 10-node tetrahedron
    case 12: return 27;  // 27-node hexahedron
    case 13: return 18;  // 18-node prism
    case 14: return 14;  // 14-node pyramid
    case 15: return 1;   // point
    case 16: return 8;   // 8-node quadrangle
    case 17: return 20;  // 20-node hexahedron
    case 18: return 15;  // 15-node prism
    case 19: return 13;  // 13-node pyramid
    default: return 0;
  }
}

// Volume elements other than tetrahedra: a mesh with them cannot be read as tets.
const char* gmsh_other_volume_name(long long type) {
  switch (type) {
    case 5: case 12: case 17: return "hexahedron";
    case 6: case 13: case 18: return "prism";
    case 7: case 14: case 19: return "pyramid";
    default: return nullptr;
  }
}

class GmshReader {
 public:
  explicit GmshReader(const std::string& path) : r_(path, false) {}

  TetMesh read() {
    if (!r_.next() || r_.token(0) != "$MeshFormat")
      throw InputError(r_.path() + ":" + std::to_string(std::max(1, r_.line())),
                       "not a Gmsh .msh file (expected $MeshFormat on the first line)");
    read_format();
    bool nodes_seen = false, elements_seen = false;
    while (r_.next()) {
      const std::string_view head = r_.token(0);
      if (head == "$Nodes") {
        if (nodes_seen) r_.fail("a second $Nodes section (only one is supported)");
        nodes_seen = true;
        version_ == 4 ? read_nodes_v4() : read_nodes_v2();
      } else if (head == "$Elements") {
        if (!nodes_seen) r_.fail("$Elements before $Nodes");
        if (elements_seen) r_.fail("a second $Elements section (only one is supported)");
        elements_seen = true;
        version_ == 4 ? read_elements_v4() : read_elements_v2();
      } else if (head.size() > 1 && head[0] == '$' && head.substr(0, 4) != "$End") {
        skip_section(std::string(head.substr(1)));
      } else {
        r_.fail("unexpected '" + std::string(head) + "' outside a section");
      }
    }
    if (!nodes_seen) throw InputError(r_.path(), "no $Nodes section");
    if (!elements_seen) throw InputError(r_.path(), "no $Elements section");
    return finish_mesh(std::move(raw_), r_.path());
  }

 private:
  void read_format() {
    if (!r_.next()) r_.fail("truncated $MeshFormat section");
    const std::string_view version = r_.token(0);
    if (r_.size() < 3) r_.fail("$MeshFormat needs '<version> <file-type> <data-size>'");
    const long long file_type = r_.integer(1, "file type");
    if (file_type != 0)
      r_.fail("binary .msh files are not supported; save the mesh as ASCII (gmsh: -format msh41 without -bin, or Mesh.Binary = 0)");
    if (version == "4.1") {
      version_ = 4;
    } else if (version == "2" || version.substr(0, 2) == "2.") {
      version_ = 2;
    } else {
      r_.fail("msh format version " + std::string(version) + " is not supported (ASCII 2.2 and 4.1 are; save as one of them)");
    }
    expect_end("MeshFormat");
  }

  // The next line must be `$End<name>`.
  void expect_end(const std::string& name) {
    const std::string end = "$End" + name;
    if (!r_.next()) throw InputError(r_.path() + ":" + std::to_string(r_.line()), "missing " + end + " (end of file)");
    if (r_.token(0) != end) r_.fail("expected " + end + ", found '" + std::string(r_.token(0)) + "'");
  }

  void skip_section(const std::string& name) {
    const int start = r_.line();
    const std::string end = "$End" + name;
    while (r_.next())
      if (r_.token(0) == end) return;
    throw InputError(r_.path() + ":" + std::to_string(start), "section $" + name + " has no " + end);
  }

  // Reads the next line of a section that should hold `count` records, or fails naming what was
  // missing (a $End line or the end of the file came early).
  void next_record(const char* section, const char* what, long long declared, long long found) {
    const bool more = r_.next();
    if (!more || r_.token(0).substr(0, 1) == "$")
      throw InputError(r_.path() + ":" + std::to_string(r_.line()),
                       std::string("truncated ") + section + ": the header declares " + std::to_string(declared) + " " +
                           what + ", found " + std::to_string(found) + (more ? "" : " (end of file)"));
  }

  void add_node(long long tag, const Vec3& x) {
    if (tag <= 0) r_.fail("node tag " + std::to_string(tag) + " must be positive");
    if (!node_index_.emplace(tag, static_cast<Index>(raw_.vertices.size())).second)
      r_.fail("node tag " + std::to_string(tag) + " appears twice");
    raw_.vertices.push_back(x);
  }

  Index node(long long tag, long long element) {
    auto it = node_index_.find(tag);
    if (it == node_index_.end())
      r_.fail("element " + std::to_string(element) + ": node " + std::to_string(tag) + " is not in $Nodes (unknown node tag)");
    return it->second;
  }

  // $Nodes (2.2): "<count>", then "<tag> <x> <y> <z>".
  void read_nodes_v2() {
    if (!r_.next()) r_.fail("truncated $Nodes section");
    const long long n = r_.count(0, "node count");
    raw_.vertices.reserve(static_cast<std::size_t>(std::min<long long>(n, 1 << 20)));
    for (long long k = 0; k < n; ++k) {
      next_record("$Nodes", "nodes", n, k);
      add_node(r_.integer(0, "node tag"), r_.point(1));
    }
    expect_end("Nodes");
  }

  // $Nodes (4.1): "<blocks> <nodes> <min tag> <max tag>", then per block
  // "<dim> <entity> <parametric> <count>", <count> tag lines, <count> coordinate lines.
  void read_nodes_v4() {
    if (!r_.next()) r_.fail("truncated $Nodes section");
    const long long blocks = r_.count(0, "entity block count");
    const long long n = r_.count(1, "node count");
    raw_.vertices.reserve(static_cast<std::size_t>(std::min<long long>(n, 1 << 20)));
    long long found = 0;
    std::vector<long long> tags;
    for (long long b = 0; b < blocks; ++b) {
      next_record("$Nodes", "entity blocks", blocks, b);
      if (r_.size() < 4) r_.fail("a node block needs '<dim> <entity> <parametric> <count>'");
      const long long count = r_.count(3, "node count of the block");
      if (found + count > n) r_.fail("node blocks hold more than the declared " + std::to_string(n) + " nodes");
      tags.clear();
      for (long long k = 0; k < count; ++k) {
        next_record("$Nodes", "nodes", n, found + k);
        tags.push_back(r_.integer(0, "node tag"));
      }
      for (long long k = 0; k < count; ++k) {
        next_record("$Nodes", "node coordinates", n, found + k);
        add_node(tags[static_cast<std::size_t>(k)], r_.point(0));  // parametric u v w, if any, follow
      }
      found += count;
    }
    if (found != n) r_.fail("the node blocks hold " + std::to_string(found) + " nodes, the header declares " + std::to_string(n));
    expect_end("Nodes");
  }

  void add_element(long long number, long long type, std::size_t first_node, long long given) {
    if (const char* other = gmsh_other_volume_name(type))
      r_.fail("element " + std::to_string(number) + " is a " + other + " (type " + std::to_string(type) +
              "); only tetrahedra can be read, so tetrahedralise the mesh first");
    const int expected = gmsh_nodes_per_element(type);
    if (expected > 0 && given != expected)
      r_.fail("element " + std::to_string(number) + " of type " + std::to_string(type) + " has " + std::to_string(given) +
              " nodes, expected " + std::to_string(expected));
    if (type != 4 && type != 11) return;  // points, lines, triangles, ...: not part of the volume
    std::array<Index, 4> tet{};
    // A 10-node tetrahedron (type 11) lists its 4 corners first.
    for (int c = 0; c < 4; ++c) tet[c] = node(r_.integer(first_node + c, "node tag"), number);
    raw_.tets.push_back(tet);
    raw_.tet_number.push_back(number);
    raw_.tet_line.push_back(r_.line());
  }

  // $Elements (2.2): "<count>", then "<number> <type> <ntags> <tag>... <node>...".
  void read_elements_v2() {
    if (!r_.next()) r_.fail("truncated $Elements section");
    const long long n = r_.count(0, "element count");
    for (long long k = 0; k < n; ++k) {
      next_record("$Elements", "elements", n, k);
      const long long number = r_.integer(0, "element number");
      const long long type = r_.integer(1, "element type");
      const long long ntags = r_.count(2, "tag count");
      const long long given = static_cast<long long>(r_.size()) - 3 - ntags;
      if (given < 1) r_.fail("element " + std::to_string(number) + " has no nodes");
      add_element(number, type, static_cast<std::size_t>(3 + ntags), given);
    }
    expect_end("Elements");
  }

  // $Elements (4.1): "<blocks> <elements> <min tag> <max tag>", then per block
  // "<dim> <entity> <type> <count>" and <count> lines "<tag> <node>...".
  void read_elements_v4() {
    if (!r_.next()) r_.fail("truncated $Elements section");
    const long long blocks = r_.count(0, "entity block count");
    const long long n = r_.count(1, "element count");
    long long found = 0;
    for (long long b = 0; b < blocks; ++b) {
      next_record("$Elements", "entity blocks", blocks, b);
      if (r_.size() < 4) r_.fail("an element block needs '<dim> <entity> <type> <count>'");
      const long long type = r_.integer(2, "element type");
      const long long count = r_.count(3, "element count of the block");
      if (found + count > n) r_.fail("element blocks hold more than the declared " + std::to_string(n) + " elements");
      for (long long k = 0; k < count; ++k) {
        next_record("$Elements", "elements", n, found + k);
        const long long number = r_.integer(0, "element tag");
        add_element(number, type, 1, static_cast<long long>(r_.size()) - 1);
      }
      found += count;
    }
    if (found != n)
      r_.fail("the element blocks hold " + std::to_string(found) + " elements, the header declares " + std::to_string(n));
    expect_end("Elements");
  }

  LineReader r_;
  int version_ = 0;
  RawMesh raw_;
  std::unordered_map<long long, Index> node_index_;
};

// ---- writing -----------------------------------------------------------------------------

void append_real(std::string& out, double v) {
  char buf[64];
  auto [p, ec] = std::to_chars(buf, buf + sizeof buf, v);  // shortest form that round-trips
  out.append(buf, p);
}

void check_writable(const std::string& path, const TetMesh& mesh) {
  if (mesh.tets.empty()) throw InputError(path, "the mesh has no tetrahedra to write");
  const auto n = static_cast<Index>(mesh.vertices.size());
  for (std::size_t t = 0; t < mesh.tets.size(); ++t)
    for (Index v : mesh.tets[t])
      if (v < 0 || v >= n)
        throw InputError(path, "tetrahedron " + std::to_string(t) + " uses vertex " + std::to_string(v) + " of " +
                                   std::to_string(n));
}

// Writes every (path, text) to `path.tmp`, then renames them all, so no file is half-written.
void write_files(const std::vector<std::pair<std::string, std::string>>& files) {
  for (const auto& [path, text] : files) {
    std::ofstream f(path + ".tmp", std::ios::binary | std::ios::trunc);
    if (f) f.write(text.data(), static_cast<std::streamsize>(text.size()));
    if (!f) {
      for (const auto& pt : files) std::remove((pt.first + ".tmp").c_str());
      throw InputError(path, "cannot write the mesh file");
    }
  }
  for (const auto& [path, text] : files)
    if (std::rename((path + ".tmp").c_str(), path.c_str()) != 0) throw InputError(path, "cannot write the mesh file");
}

}  // namespace

TetMesh read_tetgen(const std::string& node_or_ele_path) {
  const std::string ext = lower_extension(node_or_ele_path);
  if (ext != ".node" && ext != ".ele")
    throw InputError(node_or_ele_path, "a TetGen mesh is a .node/.ele pair; give the .node or the .ele file");
  const std::string node_path = ext == ".node" ? node_or_ele_path : replace_extension(node_or_ele_path, ".node");
  const std::string ele_path = ext == ".ele" ? node_or_ele_path : replace_extension(node_or_ele_path, ".ele");
  for (const std::string& p : {node_path, ele_path})
    if (!std::filesystem::is_regular_file(p))
      throw InputError(p, "cannot open the mesh file (a TetGen mesh needs both " + node_path + " and " + ele_path + ")");
  RawMesh raw;
  long long base = 0;
  read_tetgen_nodes(node_path, raw.vertices, base);
  read_tetgen_elements(ele_path, base, raw);
  return finish_mesh(std::move(raw), ele_path);
}

TetMesh read_gmsh(const std::string& msh_path) { return GmshReader(msh_path).read(); }

TetMesh read_tet_mesh(const std::string& path) {
  const std::string ext = lower_extension(path);
  if (ext == ".msh") return read_gmsh(path);
  if (ext == ".node" || ext == ".ele") return read_tetgen(path);
  throw InputError(path, "unknown tetrahedral mesh format '" + ext + "' (expected .msh, .node or .ele)");
}

void write_gmsh(const std::string& path, const TetMesh& mesh) {
  check_writable(path, mesh);
  const std::size_t n = mesh.vertices.size(), m = mesh.tets.size();
  Vec3 lo = mesh.vertices.empty() ? Vec3::Zero() : mesh.vertices[0], hi = lo;
  for (const Vec3& x : mesh.vertices) { lo = lo.cwiseMin(x); hi = hi.cwiseMax(x); }
  std::string out;
  out.reserve(n * 64 + m * 48 + 256);
  out += "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n";
  // One volume entity (tag 1) holds every node and element.
  out += "$Entities\n0 0 0 1\n1";
  for (int k = 0; k < 3; ++k) { out += ' '; append_real(out, lo[k]); }
  for (int k = 0; k < 3; ++k) { out += ' '; append_real(out, hi[k]); }
  out += " 0 0\n$EndEntities\n";
  const std::string ns = std::to_string(n), ms = std::to_string(m);
  out += "$Nodes\n1 " + ns + " 1 " + ns + "\n3 1 0 " + ns + "\n";
  for (std::size_t v = 1; v <= n; ++v) out += std::to_string(v) + '\n';
  for (const Vec3& x : mesh.vertices) {
    append_real(out, x[0]); out += ' ';
    append_real(out, x[1]); out += ' ';
    append_real(out, x[2]); out += '\n';
  }
  out += "$EndNodes\n$Elements\n1 " + ms + " 1 " + ms + "\n3 1 4 " + ms + "\n";
  for (std::size_t t = 0; t < m; ++t) {
    const auto& tet = mesh.tets[t];
    out += std::to_string(t + 1) + ' ' + std::to_string(tet[0] + 1) + ' ' + std::to_string(tet[1] + 1) + ' ' +
           std::to_string(tet[2] + 1) + ' ' + std::to_string(tet[3] + 1) + '\n';
  }
  out += "$EndElements\n";
  write_files({{path, out}});
}

void write_tetgen(const std::string& node_or_ele_path, const TetMesh& mesh) {
  const std::string ext = lower_extension(node_or_ele_path);
  if (ext != ".node" && ext != ".ele")
    throw InputError(node_or_ele_path, "a TetGen mesh is written as a .node/.ele pair; name the .node or the .ele file");
  const std::string node_path = replace_extension(node_or_ele_path, ".node");
  const std::string ele_path = replace_extension(node_or_ele_path, ".ele");
  check_writable(node_path, mesh);
  std::string nodes = "# taut: " + std::to_string(mesh.vertices.size()) + " nodes, numbered from 1\n";
  nodes += std::to_string(mesh.vertices.size()) + " 3 0 0\n";
  for (std::size_t v = 0; v < mesh.vertices.size(); ++v) {
    nodes += std::to_string(v + 1);
    for (int k = 0; k < 3; ++k) { nodes += ' '; append_real(nodes, mesh.vertices[v][k]); }
    nodes += '\n';
  }
  std::string eles = "# taut: " + std::to_string(mesh.tets.size()) + " tetrahedra\n";
  eles += std::to_string(mesh.tets.size()) + " 4 0\n";
  for (std::size_t t = 0; t < mesh.tets.size(); ++t) {
    eles += std::to_string(t + 1);
    for (Index v : mesh.tets[t]) eles += ' ' + std::to_string(v + 1);
    eles += '\n';
  }
  write_files({{node_path, nodes}, {ele_path, eles}});
}

}  // namespace taut
