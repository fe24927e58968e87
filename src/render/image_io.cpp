// PNG files (libpng) and videos (the ffmpeg command, run as a subprocess without a shell).
#include <taut/error.hpp>
#include <taut/render.hpp>

#include <png.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <stdexcept>

extern char** environ;

namespace taut {

namespace {

// libpng reports errors by longjmp; this function holds no objects with destructors, so the
// jump skips nothing. Returns an error text, or nullptr.
const char* write_png_file(std::FILE* f, const Image& image) {
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  if (!png) return "cannot allocate the PNG writer";
  png_infop info = png_create_info_struct(png);
  if (!info) {
    png_destroy_write_struct(&png, nullptr);
    return "cannot allocate the PNG writer";
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    return "libpng failed to write the image";
  }
  png_init_io(png, f);
  png_set_IHDR(png, info, png_uint_32(image.width), png_uint_32(image.height), 8, PNG_COLOR_TYPE_RGB,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_set_compression_level(png, 6);
  png_write_info(png, info);
  for (int y = 0; y < image.height; ++y)
    png_write_row(png, image.rgb.data() + 3 * std::size_t(y) * std::size_t(image.width));
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return nullptr;
}

// Full path of `name` on PATH, or empty.
std::string find_on_path(const std::string& name) {
  const char* path = std::getenv("PATH");
  if (!path) return {};
  std::stringstream ss(path);
  for (std::string dir; std::getline(ss, dir, ':');) {
    if (dir.empty()) dir = ".";
    const std::string candidate = dir + "/" + name;
    if (::access(candidate.c_str(), X_OK) == 0 && !std::filesystem::is_directory(candidate)) return candidate;
  }
  return {};
}

}  // namespace

void write_png(const std::string& path, const Image& image) {
  if (image.width <= 0 || image.height <= 0 || image.rgb.size() != 3 * std::size_t(image.width) * std::size_t(image.height))
    throw InputError(path, "the image has no pixels or the wrong size");
  const std::string tmp = path + ".tmp";
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) throw InputError(path, std::string("cannot write the file: ") + std::strerror(errno));
  const char* error = write_png_file(f, image);
  if (std::fclose(f) != 0 && !error) error = "cannot write the file";
  if (error) {
    std::remove(tmp.c_str());
    throw InputError(path, error);
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) throw InputError(path, "cannot rename the temporary file: " + ec.message());
}

VideoKind parse_video_kind(const std::string& name) {
  if (name == "none") return VideoKind::none;
  if (name == "mp4") return VideoKind::mp4;
  if (name == "gif") return VideoKind::gif;
  if (name == "both") return VideoKind::both;
  throw InputError("--video", "unknown video kind '" + name + "' (expected mp4, gif, both or none)");
}

void require_ffmpeg() {
  if (find_on_path("ffmpeg").empty())
    throw InputError("--video", "needs the ffmpeg command, which is not on PATH (Debian package ffmpeg; "
                                "scripts/install-deps.sh installs it); use --video none for PNG frames only");
}

void encode_video(const std::string& png_dir, int count, double fps, bool gif, const std::string& out_path) {
  const std::string ffmpeg = find_on_path("ffmpeg");
  if (ffmpeg.empty()) throw std::runtime_error("ffmpeg is not on PATH (Debian package ffmpeg)");
  char rate[32];
  std::snprintf(rate, sizeof rate, "%.17g", fps);
  const std::string tmp = out_path + ".tmp";
  std::vector<std::string> args = {ffmpeg, "-hide_banner", "-loglevel", "error", "-nostdin", "-y",
                                   "-framerate", rate, "-start_number", "0", "-i", png_dir + "/frame_%04d.png",
                                   "-frames:v", std::to_string(count)};
  if (gif) {
    // One palette for the whole clip (palettegen), then dithered to it (paletteuse).
    args.insert(args.end(), {"-vf", "split[a][b];[a]palettegen[p];[b][p]paletteuse", "-f", "gif", tmp});
  } else {
    // H.264 in 4:2:0 needs even sizes: pad odd ones by a pixel.
    args.insert(args.end(), {"-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", "libx264", "-pix_fmt", "yuv420p",
                             "-crf", "18", "-movflags", "+faststart", "-f", "mp4", tmp});
  }
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  if (const int rc = posix_spawn(&pid, ffmpeg.c_str(), nullptr, nullptr, argv.data(), environ); rc != 0)
    throw std::runtime_error("cannot start ffmpeg: " + std::string(std::strerror(rc)));
  int status = 0;
  while (waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) throw std::runtime_error("waiting for ffmpeg failed: " + std::string(std::strerror(errno)));
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::remove(tmp.c_str());
    throw std::runtime_error("ffmpeg failed (" +
                             (WIFEXITED(status) ? "exit status " + std::to_string(WEXITSTATUS(status))
                                                : std::string("killed by a signal")) +
                             ") while writing " + out_path + "; its messages are above");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, out_path, ec);
  if (ec) throw std::runtime_error("cannot rename " + tmp + ": " + ec.message());
}

}  // namespace taut
