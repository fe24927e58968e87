// Wavefront OBJ: surfaces in, frames out.
#include "io/frame_writer.hpp"

#include <taut/error.hpp>
#include <taut/io.hpp>
#include <taut/model.hpp>
#include <taut/state.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <istream>
#include <memory>
#include <string_view>

namespace taut {

namespace {

std::string_view next_token(std::string_view& s) {
  std::size_t b = s.find_first_not_of(" \t\r");
  if (b == std::string_view::npos) { s = {}; return {}; }
  std::size_t e = s.find_first_of(" \t\r", b);
  std::string_view tok = s.substr(b, e == std::string_view::npos ? std::string_view::npos : e - b);
  s = e == std::string_view::npos ? std::string_view{} : s.substr(e);
  return tok;
}

// One record: a line, joined with the next where it ends in a backslash (the format's line
// continuation); line_no counts the lines read, `first` is the record's first. False at the end
// of the file.
bool read_record(std::istream& in, std::string& line, int& line_no, int& first) {
  if (!io_detail::read_text_line(in, line, line_no == 0)) return false;
  first = ++line_no;
  std::string next;
  for (;;) {
    const std::size_t end = line.find_last_not_of(" \t\r");
    if (end == std::string::npos || line[end] != '\\' || !io_detail::read_text_line(in, next, false)) break;
    ++line_no;
    line.resize(end);
    line += ' ';
    line += next;
  }
  return true;
}

// A data record's fields without a trailing comment (`f 1 2 3 # a face`).
std::string_view without_comment(std::string_view s) { return s.substr(0, s.find('#')); }

// `v x y z`: three finite numbers (a leading '+' allowed; more fields, such as colours, ignored).
Vec3 parse_vertex(std::string_view s, const std::string& where) {
  Vec3 p;
  for (int k = 0; k < 3; ++k) {
    const std::string_view t = next_token(s);
    if (t.empty()) throw InputError(where, "a vertex needs 3 coordinates");
    double value = 0;
    const std::size_t sign = t.size() > 1 && t[0] == '+' && t[1] != '-' && t[1] != '+' ? 1 : 0;
    auto [ptr, ec] = std::from_chars(t.data() + sign, t.data() + t.size(), value);
    if (ec != std::errc() || ptr != t.data() + t.size())
      throw InputError(where, "bad vertex coordinate '" + std::string(t) + "'");
    if (!std::isfinite(value)) throw InputError(where, "vertex coordinate is not finite");
    p[k] = value;
  }
  return p;
}

// The vertex indices of an `f` or `l` record (1-based or negative = relative; `i/t/n` allowed),
// resolved to 0-based against the `n` vertices read so far.
void parse_indices(std::string_view s, const std::string& where, const char* record, std::size_t n,
                   std::vector<Index>& out) {
  out.clear();
  for (std::string_view t = next_token(s); !t.empty(); t = next_token(s)) {
    const std::string_view vi = t.substr(0, t.find('/'));
    long long idx = 0;
    auto [ptr, ec] = std::from_chars(vi.data(), vi.data() + vi.size(), idx);
    if (ec != std::errc() || ptr != vi.data() + vi.size() || idx == 0)
      throw InputError(where, std::string("bad ") + record + " index '" + std::string(t) + "'");
    const long long count = static_cast<long long>(n);
    const long long resolved = idx > 0 ? idx - 1 : count + idx;
    if (resolved < 0 || resolved >= count)
      throw InputError(where, std::string(record) + " index " + std::to_string(idx) + " is out of range (" +
                                  std::to_string(count) + " vertices so far)");
    out.push_back(static_cast<Index>(resolved));
  }
}

}  // namespace

TriangleMesh read_obj(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "cannot open the mesh file");
  TriangleMesh mesh;
  std::string line;
  int line_no = 0;
  std::vector<Index> face;
  int record_line = 0;
  while (read_record(in, line, line_no, record_line)) {
    const std::string where = path + ":" + std::to_string(record_line);
    std::string_view s(line);
    const std::string_view key = next_token(s);
    if (key == "v" || key == "f") s = without_comment(s);
    if (key == "v") {
      mesh.vertices.push_back(parse_vertex(s, where));
    } else if (key == "f") {
      parse_indices(s, where, "face", mesh.vertices.size(), face);
      if (face.size() < 3) throw InputError(where, "a face needs at least 3 vertices");
      // A corner repeated next to itself (exporters write a triangle as the quad `f 1 2 3 3`) is
      // one corner; a face left with fewer than 3 adds no surface and is dropped.
      face.erase(std::unique(face.begin(), face.end()), face.end());
      while (face.size() > 1 && face.back() == face.front()) face.pop_back();
      if (face.size() < 3) continue;
      for (std::size_t k = 0; k < face.size(); ++k)
        for (std::size_t l = k + 1; l < face.size(); ++l)
          if (face[k] == face[l]) throw InputError(where, "a face repeats vertex " + std::to_string(face[k] + 1));
      for (std::size_t k = 1; k + 1 < face.size(); ++k) {
        mesh.triangles.push_back({face[0], face[k], face[k + 1]});
        mesh.triangle_line.push_back(record_line);
      }
    }
    // Other records (vt, vn, o, g, s, usemtl, mtllib, l, comments) carry nothing we simulate.
  }
  if (mesh.triangles.empty()) throw InputError(path, "the mesh has no faces");
  return mesh;
}

ObjFrame read_obj_frame(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "cannot open the frame file");
  ObjFrame frame;
  std::string line;
  int line_no = 0;
  std::vector<Index> idx;
  auto current = [&]() -> ObjFrame::Object& {
    if (frame.objects.empty()) frame.objects.push_back({"object", 0, 0, {}, {}});
    return frame.objects.back();
  };
  int record_line = 0;
  while (read_record(in, line, line_no, record_line)) {
    const std::string where = path + ":" + std::to_string(record_line);
    std::string_view s(line);
    const std::string_view key = next_token(s);
    if (key == "v" || key == "f" || key == "l") s = without_comment(s);
    if (key == "o") {
      const std::string_view name = next_token(s);
      if (name.empty()) throw InputError(where, "an object record needs a name");
      frame.objects.push_back({std::string(name), Index(frame.vertices.size()), 0, {}, {}});
    } else if (key == "v") {
      frame.vertices.push_back(parse_vertex(s, where));
      ++current().vertex_count;
    } else if (key == "f") {
      parse_indices(s, where, "face", frame.vertices.size(), idx);
      if (idx.size() < 3) throw InputError(where, "a face needs at least 3 vertices");
      for (std::size_t k = 1; k + 1 < idx.size(); ++k) current().triangles.push_back({idx[0], idx[k], idx[k + 1]});
    } else if (key == "l") {
      parse_indices(s, where, "line", frame.vertices.size(), idx);
      if (idx.size() < 2) throw InputError(where, "a line needs at least 2 vertices");
      // An `l` that starts where the object's previous one ended continues it: the frames
      // write a rope as one `l a b` per segment, and it comes back as one polyline.
      auto& lines = current().polylines;
      if (!lines.empty() && lines.back().back() == idx.front())
        lines.back().insert(lines.back().end(), idx.begin() + 1, idx.end());
      else
        lines.push_back(idx);
    }
  }
  if (frame.vertices.empty()) throw InputError(path, "the frame has no vertices");
  return frame;
}

std::string frame_path(const std::string& dir, int frame, const std::string& ext) {
  char name[32];
  std::snprintf(name, sizeof name, "frame_%04d.", frame);
  return dir + "/" + name + ext;
}

void write_obj_frame(const std::string& path, const Model& model, const State& state) {
  std::size_t faces = 0, segments = 0;
  for (const auto& o : model.objects) {
    faces += o.triangles.size();
    segments += o.polyline.size();
  }
  // A vertex line is at most 3 x 24 characters and a face or segment line 3 x 11 (no string
  // temporaries per record: a frame is written every frame of a run).
  std::string out;
  out.reserve(model.particle_count() * 80 + faces * 40 + segments * 28 + 64 * (model.objects.size() + 1));
  char buf[64];
  auto put = [&](double v) {
    auto [p, ec] = std::to_chars(buf, buf + sizeof buf, v);  // shortest round-trip form
    out.append(buf, p);
  };
  auto put_index = [&](Index i) {
    auto [p, ec] = std::to_chars(buf, buf + sizeof buf, i + 1);  // OBJ counts from 1
    out.append(buf, p);
  };
  out += "# taut frame " + std::to_string(state.frame) + " t=";
  put(state.time);
  out += '\n';
  for (const auto& o : model.objects) {
    out += "o " + o.name + "\n";
    for (Index i = o.first_particle; i < o.first_particle + o.particle_count; ++i) {
      out += "v ";
      put(state.position[i][0]);
      out += ' ';
      put(state.position[i][1]);
      out += ' ';
      put(state.position[i][2]);
      out += '\n';
    }
    for (const auto& t : o.triangles) {
      out += "f ";
      put_index(t[0]);
      out += ' ';
      put_index(t[1]);
      out += ' ';
      put_index(t[2]);
      out += '\n';
    }
    // One two-vertex `l` per segment: Blender 3.4's default OBJ importer (wm.obj_import) keeps
    // only the first two vertices of a longer `l` record, and every reader takes two-vertex lines.
    for (std::size_t s = 0; s + 1 < o.polyline.size(); ++s) {
      out += "l ";
      put_index(o.polyline[s]);
      out += ' ';
      put_index(o.polyline[s + 1]);
      out += '\n';
    }
  }
  // Written to a temporary name and renamed, so a frame file is never half-written.
  io_detail::write_file_atomically(path, out);
}

}  // namespace taut
