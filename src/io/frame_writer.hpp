#pragma once
// Frame output formats behind one interface (docs/formats.md). The run loop holds one
// FrameWriter per requested format and calls it once per frame:
//
//   begin(model, dir, dt)   before frame 0: open series files, write their headers
//   write(model, state)     every frame, frame 0 included, in order
//   finish(model)           after the last good frame (also when the run stops with exit 1,
//                           or early on SIGINT / SIGTERM)
//
// A resumed run (`taut run --resume DIR`, docs/reliability.md) calls resume(model, dir, dt,
// frame) instead of begin: frames 0..frame are on disk from before, and the next write() is
// frame + 1. Series files pick up from there (frames.pvd lists the earlier frames again,
// frames.pc2 keeps its first frame + 1 samples and drops any later ones).
//
// Every writer leaves its files valid after each write() (temp-file-then-rename, or a header
// patched in place), so a run stopped by a SimulationError or a signal keeps readable output.
#include <taut/io.hpp>

#include <bit>
#include <cstring>
#include <istream>
#include <memory>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

namespace taut {

struct Model;
struct State;

class FrameWriter {
 public:
  virtual ~FrameWriter() = default;
  virtual void begin(const Model& model, const std::string& dir, double dt) = 0;
  /// Per-frame formats need nothing more than begin; series formats override this.
  virtual void resume(const Model& model, const std::string& dir, double dt, int frame) {
    (void)frame;
    begin(model, dir, dt);
  }
  virtual void write(const Model& model, const State& state) = 0;
  virtual void finish(const Model& model) { (void)model; }
};

struct FrameFormat {
  std::string name;         // the --format word, e.g. "vtu"
  std::string description;  // one line for help and docs
  std::unique_ptr<FrameWriter> (*make)();
};

/// Every frame format, in the order `--format` help lists them.
const std::vector<FrameFormat>& frame_format_table();

/// A writer for `name`, or nullptr when no format has that name.
std::unique_ptr<FrameWriter> make_frame_writer(const std::string& name);

// The writers (one file each under src/io/).
std::unique_ptr<FrameWriter> make_obj_writer();
std::unique_ptr<FrameWriter> make_ply_writer();
std::unique_ptr<FrameWriter> make_vtu_writer();
std::unique_ptr<FrameWriter> make_pc2_writer();

namespace io_detail {

/// The frame writers' name for taut::write_file_atomically (include/taut/io.hpp).
using taut::write_file_atomically;

/// Appends the little-endian bytes of a number (PLY, PC2 and VTU are little-endian files).
template <class T>
void put_le(std::string& out, T value) {
  static_assert(std::is_arithmetic_v<T>);
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  if constexpr (std::endian::native == std::endian::big)
    for (std::size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(bytes[i], bytes[sizeof(T) - 1 - i]);
  out.append(bytes, sizeof(T));
}

/// Shortest round-trip decimal form of a double (std::to_chars).
std::string shortest(double value);

/// One line of a text file (std::getline) without its "\r\n" or "\n", and, where `first`
/// (the file's first line), without a UTF-8 byte-order mark (Windows tools write one). False
/// at the end of the file.
bool read_text_line(std::istream& in, std::string& line, bool first);

}  // namespace io_detail
}  // namespace taut
