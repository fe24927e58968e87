#pragma once
// Frame output formats behind one interface (docs/formats.md). The run loop holds one
// FrameWriter per requested format and calls it once per frame:
//
//   begin(model, dir, dt)   before frame 0: open series files, write their headers
//   write(model, state)     every frame, frame 0 included, in order
//   finish(model)           after the last good frame (also when the run stops with exit 1)
//
// Every writer leaves its files valid after each write() (temp-file-then-rename, or a header
// patched in place), so a run stopped by a SimulationError keeps readable output.
#include <taut/io.hpp>

#include <bit>
#include <cstring>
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

/// Writes `bytes` to `path + ".tmp"` and renames it onto `path`, so `path` is never
/// half-written. Throws InputError naming `path`.
void write_file_atomically(const std::string& path, std::string_view bytes);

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

}  // namespace io_detail
}  // namespace taut
