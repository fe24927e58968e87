// VTK XML unstructured grids for ParaView: DIR/frame_NNNN.vtu per frame and the series file
// DIR/frames.pvd listing every frame written so far with its time.
//
// Arrays are inline binary (format="binary": base64 of a UInt64 byte count followed by the
// little-endian values), so the files are well-formed XML and keep doubles exact.
//   Points      Float64 x 3, particle order
//   Cells       cloth/mesh triangles (VTK_TRIANGLE = 5), rope segments (VTK_LINE = 3)
//   PointData   velocity (Float64 x 3, m/s), mass (Float64, kg)
//   CellData    object_id (Int32, index of the object in the scene, OBJ `o` order),
//               strain (Float64): relative change of the cell's measure from the rest state,
//               length/rest_length - 1 for a segment, area/rest_area - 1 for a triangle
//   FieldData   TimeValue (Float64, seconds)
#include "io/frame_writer.hpp"

#include <taut/model.hpp>
#include <taut/state.hpp>

#include <cstdint>

namespace taut {

namespace {

constexpr std::uint8_t vtk_line = 3;
constexpr std::uint8_t vtk_triangle = 5;

std::string base64(std::string_view bytes) {
  static constexpr char digits[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 3 <= bytes.size(); i += 3) {
    const std::uint32_t v = std::uint32_t(std::uint8_t(bytes[i])) << 16 |
                            std::uint32_t(std::uint8_t(bytes[i + 1])) << 8 | std::uint8_t(bytes[i + 2]);
    out += digits[v >> 18 & 63];
    out += digits[v >> 12 & 63];
    out += digits[v >> 6 & 63];
    out += digits[v & 63];
  }
  if (const std::size_t rest = bytes.size() - i; rest > 0) {
    std::uint32_t v = std::uint32_t(std::uint8_t(bytes[i])) << 16;
    if (rest == 2) v |= std::uint32_t(std::uint8_t(bytes[i + 1])) << 8;
    out += digits[v >> 18 & 63];
    out += digits[v >> 12 & 63];
    out += rest == 2 ? digits[v >> 6 & 63] : '=';
    out += '=';
  }
  return out;
}

// One <DataArray> element with inline binary values.
template <class T>
std::string data_array(const char* type, const std::string& name, int components, const std::vector<T>& values) {
  std::string raw;
  raw.reserve(8 + values.size() * sizeof(T));
  io_detail::put_le<std::uint64_t>(raw, values.size() * sizeof(T));
  for (T v : values) io_detail::put_le<T>(raw, v);
  std::string out = "        <DataArray type=\"";
  out += type;
  out += "\"";
  if (!name.empty()) out += " Name=\"" + name + "\"";
  if (components > 1) out += " NumberOfComponents=\"" + std::to_string(components) + "\"";
  out += " format=\"binary\">\n          " + base64(raw) + "\n        </DataArray>\n";
  return out;
}

std::string xml_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

Real triangle_area(const std::vector<Vec3>& x, const std::array<Index, 3>& t) {
  return 0.5 * (x[t[1]] - x[t[0]]).cross(x[t[2]] - x[t[0]]).norm();
}

class VtuWriter final : public FrameWriter {
 public:
  void begin(const Model& model, const std::string& dir, double) override {
    dir_ = dir;
    series_.clear();
    triangles_.clear();
    segments_.clear();
    std::vector<std::int64_t> connectivity, offsets;
    std::vector<std::uint8_t> types;
    std::vector<std::int32_t> object_id;
    // Triangles first, then segments: strain() walks the cells in the same order.
    for (std::size_t k = 0; k < model.objects.size(); ++k)
      for (const auto& t : model.objects[k].triangles) {
        for (Index v : t) connectivity.push_back(v);
        offsets.push_back(std::int64_t(connectivity.size()));
        types.push_back(vtk_triangle);
        object_id.push_back(std::int32_t(k));
        triangles_.push_back({t, triangle_area(model.rest_position, t)});
      }
    for (std::size_t k = 0; k < model.objects.size(); ++k) {
      const auto& line = model.objects[k].polyline;
      for (std::size_t s = 0; s + 1 < line.size(); ++s) {
        connectivity.push_back(line[s]);
        connectivity.push_back(line[s + 1]);
        offsets.push_back(std::int64_t(connectivity.size()));
        types.push_back(vtk_line);
        object_id.push_back(std::int32_t(k));
        segments_.push_back({{line[s], line[s + 1]},
                             (model.rest_position[line[s + 1]] - model.rest_position[line[s]]).norm()});
      }
    }
    cells_xml_ = "      <Cells>\n" + data_array("Int64", "connectivity", 1, connectivity) +
                 data_array("Int64", "offsets", 1, offsets) + data_array("UInt8", "types", 1, types) +
                 "      </Cells>\n";
    mass_xml_ = data_array("Float64", "mass", 1, model.mass);
    object_id_xml_ = data_array("Int32", "object_id", 1, object_id);
  }

  void write(const Model& model, const State& state) override {
    const std::size_t n = model.particle_count();
    const std::size_t cells = triangles_.size() + segments_.size();
    std::vector<double> points(3 * n), velocity(3 * n);
    for (std::size_t i = 0; i < n; ++i)
      for (int k = 0; k < 3; ++k) {
        points[3 * i + k] = state.position[i][k];
        velocity[3 * i + k] = state.velocity[i][k];
      }
    std::string out;
    out.reserve(1024 + cells_xml_.size() + mass_xml_.size() * 8);
    out += "<?xml version=\"1.0\"?>\n";
    out += "<!-- taut frame " + std::to_string(state.frame) + " -->\n";
    out += "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n";
    out += "  <UnstructuredGrid>\n";
    out += "    <FieldData>\n";
    out += "      <DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">" +
           io_detail::shortest(state.time) + "</DataArray>\n";
    out += "    </FieldData>\n";
    out += "    <Piece NumberOfPoints=\"" + std::to_string(n) + "\" NumberOfCells=\"" + std::to_string(cells) + "\">\n";
    out += "      <PointData Vectors=\"velocity\">\n";
    out += data_array("Float64", "velocity", 3, velocity);
    out += mass_xml_;
    out += "      </PointData>\n";
    out += "      <CellData Scalars=\"strain\">\n";
    out += object_id_xml_;
    out += data_array("Float64", "strain", 1, strain(state));
    out += "      </CellData>\n";
    out += "      <Points>\n" + data_array("Float64", "", 3, points) + "      </Points>\n";
    out += cells_xml_;
    out += "    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n";
    const std::string path = frame_path(dir_, state.frame, "vtu");
    io_detail::write_file_atomically(path, out);
    series_.push_back({state.time, path.substr(dir_.size() + 1)});
    write_series();  // valid after every frame, not only at the end of a run
  }

  void finish(const Model&) override { write_series(); }

 private:
  struct Triangle { std::array<Index, 3> v; Real rest_area; };
  struct Segment { std::array<Index, 2> v; Real rest_length; };

  std::vector<double> strain(const State& state) const {
    std::vector<double> e;
    e.reserve(triangles_.size() + segments_.size());
    for (const auto& t : triangles_)
      e.push_back(t.rest_area > 0 ? triangle_area(state.position, t.v) / t.rest_area - 1 : 0.0);
    for (const auto& s : segments_)
      e.push_back(s.rest_length > 0 ? (state.position[s.v[1]] - state.position[s.v[0]]).norm() / s.rest_length - 1
                                    : 0.0);
    return e;
  }

  void write_series() const {
    std::string out = "<?xml version=\"1.0\"?>\n";
    out += "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n";
    for (const auto& [time, file] : series_)
      out += "    <DataSet timestep=\"" + io_detail::shortest(time) + "\" group=\"\" part=\"0\" file=\"" +
             xml_escape(file) + "\"/>\n";
    out += "  </Collection>\n</VTKFile>\n";
    io_detail::write_file_atomically(dir_ + "/frames.pvd", out);
  }

  std::string dir_;
  std::vector<Triangle> triangles_;
  std::vector<Segment> segments_;
  std::string cells_xml_, mass_xml_, object_id_xml_;
  std::vector<std::pair<double, std::string>> series_;
};

}  // namespace

std::unique_ptr<FrameWriter> make_vtu_writer() { return std::make_unique<VtuWriter>(); }

}  // namespace taut
