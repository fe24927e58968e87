// VTK XML unstructured grids for ParaView: DIR/frame_NNNN.vtu per frame and the series file
// DIR/frames.pvd listing every frame written so far with its time (docs/formats.md).
//
// Arrays are inline binary (format="binary": base64 of a UInt64 byte count followed by the
// little-endian values), so the files are well-formed XML and keep doubles exact.
//   Points      Float64 x 3, every particle in particle order
//   Cells       object by object: solids' tetrahedra (VTK_TETRA = 10), cloth/mesh triangles
//               (VTK_TRIANGLE = 5), rope segments (VTK_LINE = 3)
//   PointData   velocity, displacement (x - rest position) (Float64 x 3), mass (Float64)
//   CellData    object_id (Int32), J, strain, strain_energy_density, von_mises (Float64)
//   FieldData   TimeValue (Float64, seconds)
// Energies and stresses come from the elements' own laws (src/elements/tet.hpp, membrane.hpp).
#include "elements/membrane.hpp"
#include "elements/tet.hpp"
#include "io/frame_writer.hpp"

#include <taut/error.hpp>
#include <taut/model.hpp>
#include <taut/state.hpp>

#include <cstdint>
#include <filesystem>
#include <map>

namespace taut {

namespace {

constexpr std::uint8_t vtk_line = 3;
constexpr std::uint8_t vtk_triangle = 5;
constexpr std::uint8_t vtk_tetra = 10;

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

// Von Mises of a Kirchhoff stress tau = J sigma: that of sigma = tau / J where J > 0; an
// inverted or flat element (J <= 0) has no Cauchy stress, and gets tau's.
Real von_mises_of_kirchhoff(const Mat3& tau, Real J) {
  const Real vm = elements::von_mises(tau);
  return J > 0 ? vm / J : vm;
}

class VtuWriter final : public FrameWriter {
 public:
  void begin(const Model& model, const std::string& dir, double) override {
    dir_ = dir;
    series_.clear();
    tets_.clear();
    triangles_.clear();
    segments_.clear();
    cells_.clear();
    // The batches are stored colour by colour (prepare_batches); find each object cell's
    // element by its particles, which the batches keep in the object's order.
    std::map<std::array<Index, 4>, std::pair<std::size_t, std::size_t>> tet_element;
    for (std::size_t b = 0; b < model.tets.size(); ++b)
      for (std::size_t j = 0; j < model.tets[b].size(); ++j) tet_element[model.tets[b].particles[j]] = {b, j};
    std::map<std::array<Index, 4>, std::size_t> volume_element;
    for (std::size_t j = 0; j < model.volume.size(); ++j) volume_element[model.volume.particles[j]] = j;
    std::map<std::array<Index, 3>, std::size_t> membrane_element;
    for (std::size_t j = 0; j < model.membranes.size(); ++j) membrane_element[model.membranes.particles[j]] = j;

    std::vector<std::int64_t> connectivity, offsets;
    std::vector<std::uint8_t> types;
    std::vector<std::int32_t> object_id;
    const auto& X = model.rest_position;
    for (std::size_t k = 0; k < model.objects.size(); ++k) {
      const ObjectRange& o = model.objects[k];
      auto add_cell = [&](const Index* v, int count, std::uint8_t type, Kind kind, std::size_t index) {
        for (int i = 0; i < count; ++i) connectivity.push_back(v[i]);
        offsets.push_back(std::int64_t(connectivity.size()));
        types.push_back(type);
        object_id.push_back(std::int32_t(k));
        cells_.push_back({kind, index});
      };
      if (!o.tetrahedra.empty()) {
        // A solid: its tetrahedra (its OBJ surface is their boundary, so it is not repeated).
        for (const auto& t : o.tetrahedra) {
          Tet c{t, Mat3::Zero(), -1, {}, 0};
          Mat3 Dm;
          Dm << X[t[1]] - X[t[0]], X[t[2]] - X[t[0]], X[t[3]] - X[t[0]];
          c.rest_inverse = Dm.inverse();
          if (auto e = tet_element.find(t); e != tet_element.end()) {
            const TetBatch& batch = model.tets[e->second.first];
            c.material = int(batch.material);
            c.lame = {batch.mu[e->second.second], batch.lambda[e->second.second]};
          }
          if (auto e = volume_element.find(t); e != volume_element.end() && model.volume.compliance[e->second] > 0)
            c.volume_compliance = model.volume.compliance[e->second] * model.volume.rest_volume[e->second];
          add_cell(t.data(), 4, vtk_tetra, Kind::tet, tets_.size());
          tets_.push_back(c);
        }
      } else {
        for (const auto& t : o.triangles) {
          Tri c{t, {}, -1};
          Real area = 0;
          c.rest_inverse = elements::Membrane::rest_inverse(X[t[0]], X[t[1]], X[t[2]], area);
          if (!(area > 0) || !c.rest_inverse.allFinite()) c.rest_inverse.setZero();  // no rest shape: J 1, strain 0
          if (auto e = membrane_element.find(t); e != membrane_element.end()) c.membrane = std::int64_t(e->second);
          add_cell(t.data(), 3, vtk_triangle, Kind::triangle, triangles_.size());
          triangles_.push_back(c);
        }
      }
      // Each rope segment is its own VTK_LINE, so that its strain is a cell value.
      for (std::size_t s = 0; s + 1 < o.polyline.size(); ++s) {
        const std::array<Index, 2> v{o.polyline[s], o.polyline[s + 1]};
        add_cell(v.data(), 2, vtk_line, Kind::segment, segments_.size());
        segments_.push_back({v, (X[v[1]] - X[v[0]]).norm()});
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
    points_.resize(3 * n);
    velocity_.resize(3 * n);
    displacement_.resize(3 * n);
    for (std::size_t i = 0; i < n; ++i)
      for (int k = 0; k < 3; ++k) {
        points_[3 * i + k] = state.position[i][k];
        velocity_[3 * i + k] = state.velocity[i][k];
        displacement_[3 * i + k] = state.position[i][k] - model.rest_position[i][k];
      }
    cell_fields(model, state);
    std::string out;
    out.reserve(1024 + cells_xml_.size() + mass_xml_.size() * 12 + cells_.size() * 48);
    out += "<?xml version=\"1.0\"?>\n";
    out += "<!-- taut frame " + std::to_string(state.frame) + " -->\n";
    out += "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n";
    out += "  <UnstructuredGrid>\n";
    out += "    <FieldData>\n";
    out += "      <DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">" +
           io_detail::shortest(state.time) + "</DataArray>\n";
    out += "    </FieldData>\n";
    out += "    <Piece NumberOfPoints=\"" + std::to_string(n) + "\" NumberOfCells=\"" + std::to_string(cells_.size()) +
           "\">\n";
    out += "      <PointData Vectors=\"velocity\">\n";
    out += data_array("Float64", "velocity", 3, velocity_);
    out += data_array("Float64", "displacement", 3, displacement_);
    out += mass_xml_;
    out += "      </PointData>\n";
    out += "      <CellData Scalars=\"strain\">\n";
    out += object_id_xml_;
    out += data_array("Float64", "J", 1, J_);
    out += data_array("Float64", "strain", 1, strain_);
    out += data_array("Float64", "strain_energy_density", 1, energy_density_);
    out += data_array("Float64", "von_mises", 1, von_mises_);
    out += "      </CellData>\n";
    out += "      <Points>\n" + data_array("Float64", "", 3, points_) + "      </Points>\n";
    out += cells_xml_;
    out += "    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n";
    const std::string path = frame_path(dir_, state.frame, "vtu");
    io_detail::write_file_atomically(path, out);
    series_.push_back({state.time, path.substr(dir_.size() + 1)});
    write_series();  // valid after every frame, not only at the end of a run
  }

  // Frames 0..frame are on disk: the series lists them again, with the times the run loop gave
  // them (State::time = f * dt exactly, frame 0 at 0), so frames.pvd ends as an uninterrupted
  // run's does.
  void resume(const Model& model, const std::string& dir, double dt, int frame) override {
    begin(model, dir, dt);
    for (int f = 0; f <= frame; ++f) {
      const std::string path = frame_path(dir_, f, "vtu");
      if (!std::filesystem::exists(path))  // a series listing files that are not there is broken
        throw InputError(path, "missing: cannot resume the VTK series (was the run written with --format vtu?)");
      series_.push_back({f * dt, path.substr(dir_.size() + 1)});
    }
  }

  void finish(const Model&) override { write_series(); }

 private:
  enum class Kind : std::uint8_t { tet, triangle, segment };
  struct Cell { Kind kind; std::size_t index; };
  struct Tet {
    std::array<Index, 4> v;
    Mat3 rest_inverse;
    int material;  // SolidMaterial, -1: no tet batch holds it (no material fields)
    elements::Lame lame;
    Real volume_compliance;  // 1/Pa of its volume constraint, 0: none
  };
  struct Tri {
    std::array<Index, 3> v;
    elements::Mat2 rest_inverse;  // in the rest triangle's frame (elements::Membrane)
    std::int64_t membrane;        // its membrane element, -1: edge springs carry its stretch
  };
  struct Segment { std::array<Index, 2> v; Real rest_length; };

  // Per cell: J (the measure ratio: det F, area / rest area, length / rest length), strain,
  // strain energy density psi (Pa) and von Mises stress (Pa); docs/formats.md has the table.
  void cell_fields(const Model& model, const State& state) {
    const std::size_t cells = cells_.size();
    J_.resize(cells);
    strain_.resize(cells);
    energy_density_.resize(cells);
    von_mises_.resize(cells);
    const auto& x = state.position;
    for (std::size_t c = 0; c < cells; ++c) {
      Real J = 1, strain = 0, psi = 0, vm = 0;
      switch (cells_[c].kind) {
        case Kind::tet: {
          const Tet& t = tets_[cells_[c].index];
          const Mat3 F = elements::deformation_gradient({x[t.v[0]], x[t.v[1]], x[t.v[2]], x[t.v[3]]}, t.rest_inverse);
          J = F.determinant();
          strain = (Real(0.5) * (F.transpose() * F - Mat3::Identity())).norm();  // |Green strain|
          if (t.material >= 0) {
            auto law = [&](auto m) {
              using M = decltype(m);
              psi = M::psi(F, t.lame);
              vm = von_mises_of_kirchhoff(M::stress(F, t.lame) * F.transpose(), J);
            };
            switch (SolidMaterial(t.material)) {
              case SolidMaterial::stvk: law(elements::StVK{}); break;
              case SolidMaterial::neo_hookean: law(elements::NeoHookean{}); break;
              case SolidMaterial::corotated: law(elements::Corotated{}); break;
            }
          }
          // The volume constraint's energy (J - 1)^2 / (2 alpha V) per volume; its stress is a
          // pressure, which von Mises does not see.
          if (t.volume_compliance > 0) psi += (J - 1) * (J - 1) / (2 * t.volume_compliance);
          break;
        }
        case Kind::triangle: {
          const Tri& t = triangles_[cells_[c].index];
          if (t.rest_inverse.isZero(0)) break;
          const elements::Mat32 F =
              elements::Membrane::deformation_gradient({x[t.v[0]], x[t.v[1]], x[t.v[2]]}, t.rest_inverse);
          J = std::sqrt(std::max(Real(0), (F.transpose() * F).determinant()));
          strain = elements::Membrane::green_strain(F).norm();
          if (t.membrane >= 0) {
            const std::size_t j = std::size_t(t.membrane);
            const elements::Lame l{model.membranes.mu[j], model.membranes.lambda[j]};
            psi = elements::Membrane::psi(F, l);
            // Plane stress, thickness taken as unchanged: sigma = F S F^T / (area / rest area).
            vm = von_mises_of_kirchhoff(F * elements::Membrane::second_piola(F, l) * F.transpose(), J);
          }
          break;
        }
        case Kind::segment: {
          const Segment& s = segments_[cells_[c].index];
          if (s.rest_length > 0) {
            J = (x[s.v[1]] - x[s.v[0]]).norm() / s.rest_length;
            strain = J - 1;  // engineering strain
          }
          break;
        }
      }
      J_[c] = J;
      strain_[c] = strain;
      energy_density_[c] = psi;
      von_mises_[c] = vm;
    }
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
  std::vector<Cell> cells_;
  std::vector<Tet> tets_;
  std::vector<Tri> triangles_;
  std::vector<Segment> segments_;
  std::vector<double> points_, velocity_, displacement_, J_, strain_, energy_density_, von_mises_;
  std::string cells_xml_, mass_xml_, object_id_xml_;
  std::vector<std::pair<double, std::string>> series_;
};

}  // namespace

std::unique_ptr<FrameWriter> make_vtu_writer() { return std::make_unique<VtuWriter>(); }

}  // namespace taut
