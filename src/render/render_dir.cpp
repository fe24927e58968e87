// `taut render DIR` and `taut run --render`: frames -> DIR/render/frame_NNNN.png (+ video).
#include <taut/error.hpp>
#include <taut/io.hpp>
#include <taut/render.hpp>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

namespace taut {

namespace fs = std::filesystem;

void check_render_options(const RenderDirOptions& o) {
  if (o.width < 16 || o.width > 16384) throw InputError("--width", "must be an integer in [16, 16384] pixels");
  if (o.height < 16 || o.height > 16384) throw InputError("--height", "must be an integer in [16, 16384] pixels");
  if (o.threads < 0) throw InputError("--threads", "must be >= 0 (0: all cores)");
  if (o.fps && !(*o.fps > 0 && *o.fps <= 1000)) throw InputError("--fps", "must be in (0, 1000] frames per second");
  if (o.video != VideoKind::none) require_ffmpeg();
}

RenderDirResult render_frames(const RenderSetup& setup, const std::vector<RenderMesh>& frames,
                              const std::string& dir, const RenderDirOptions& options) {
  check_render_options(options);
  if (frames.empty()) throw InputError(dir, "no frames to render");
  using clock = std::chrono::steady_clock;
  const auto t0 = clock::now();
  const Bounds bounds = frame_bounds(setup, frames);
  RenderDirResult result;
  result.camera = make_camera(setup, bounds, options.width, options.height);
  const Renderer renderer(setup, result.camera, bounds, options.threads);
  const std::string out = dir + "/render";
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec || !fs::is_directory(out)) throw InputError(out, "cannot create the directory");
  for (std::size_t f = 0; f < frames.size(); ++f) {
    const std::string path = frame_path(out, int(f), "png");
    const Image image = renderer.render(frames[f]);
    const auto p0 = clock::now();
    write_png(path, image);
    result.png_s += std::chrono::duration<double>(clock::now() - p0).count();
    result.pngs.push_back(path);
    if (options.progress) options.progress(int(f) + 1, int(frames.size()));
  }
  const auto t1 = clock::now();
  result.render_s = std::chrono::duration<double>(t1 - t0).count();
  const double fps = options.fps ? *options.fps : setup.dt > 0 ? std::min(1000.0, std::round(1 / setup.dt)) : 30.0;
  const std::string name = setup.scene_name.empty() ? fs::absolute(dir).lexically_normal().filename().string()
                                                    : setup.scene_name;
  const std::string stem = dir + "/" + (name.empty() ? "render" : name);
  if (options.video == VideoKind::mp4 || options.video == VideoKind::both) {
    encode_video(out, int(frames.size()), fps, false, stem + ".mp4");
    result.videos.push_back(stem + ".mp4");
  }
  if (options.video == VideoKind::gif || options.video == VideoKind::both) {
    encode_video(out, int(frames.size()), fps, true, stem + ".gif");
    result.videos.push_back(stem + ".gif");
  }
  result.video_s = std::chrono::duration<double>(clock::now() - t1).count();
  return result;
}

RenderDirResult render_directory(const std::string& dir, const RenderDirOptions& options) {
  if (!fs::exists(dir)) throw InputError(dir, "no such directory (give the --out directory of a taut run)");
  if (!fs::is_directory(dir)) throw InputError(dir, "is not a directory (give the --out directory of a taut run)");
  check_render_options(options);
  // Frame files by number; render.json (written by taut run) caps the count, so frames left from
  // an earlier, longer run in the same directory are not rendered.
  std::map<long, std::string> found;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string n = e.path().filename().string();
    if (n.size() < 14 || n.rfind("frame_", 0) != 0 || e.path().extension() != ".obj") continue;
    const std::string digits = n.substr(6, n.size() - 10);
    if (digits.find_first_not_of("0123456789") != std::string::npos) continue;
    found[std::stol(digits)] = e.path().string();
  }
  RenderSetup setup;
  const std::string setup_path = dir + "/render.json";
  if (fs::exists(setup_path)) {
    std::ifstream in(setup_path, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    setup = parse_render_setup(ss.str(), setup_path);
  }
  long count = 0;
  while (found.count(count) && (setup.frames < 0 || count <= setup.frames)) ++count;
  if (count == 0)
    throw InputError(dir, found.empty() ? "no frames (frame_NNNN.obj) to render; write them with taut run --out "
                                          "DIR (--format obj, the default)"
                                        : "frame_0000.obj is missing");
  std::vector<RenderMesh> frames;
  frames.reserve(std::size_t(count));
  for (long f = 0; f < count; ++f) frames.push_back(render_mesh(read_obj_frame(found[f])));
  return render_frames(setup, frames, dir, options);
}

}  // namespace taut
