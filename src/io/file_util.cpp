// File helpers every format shares (src/io/frame_writer.hpp): atomic replacement and the
// shortest round-trip text of a double. In taut::core, so that core's OBJ reader and writer
// and every format target use one copy.
#include "io/frame_writer.hpp"

#include <taut/error.hpp>

#include <cerrno>
#include <charconv>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include <fcntl.h>
#include <unistd.h>

namespace taut {

namespace {

// write(2) until done; a signal (EINTR) or a short write resumes where it stopped.
bool write_all(int fd, std::string_view bytes) {
  const char* p = bytes.data();
  std::size_t left = bytes.size();
  while (left > 0) {
    const ssize_t n = ::write(fd, p, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    p += n;
    left -= std::size_t(n);
  }
  return true;
}

int fsync_retrying(int fd) {
  int r;
  do r = ::fsync(fd); while (r != 0 && errno == EINTR);
  return r;
}

}  // namespace

void write_file_atomically(const std::string& path, std::string_view bytes, bool durable) {
  const std::string tmp = path + ".tmp";
  auto fail = [&](int err) {
    ::unlink(tmp.c_str());  // nothing half-written is left behind, not even the temporary
    throw InputError(path, std::string("cannot write the file (") + std::strerror(err) + ")");
  };
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0666);  // less the umask, as ofstream
  if (fd < 0) throw InputError(path, std::string("cannot write the file (") + std::strerror(errno) + ")");
  if (!write_all(fd, bytes) || (durable && fsync_retrying(fd) != 0)) {
    const int err = errno;
    ::close(fd);
    fail(err);
  }
  if (::close(fd) != 0 && errno != EINTR) fail(errno);
  if (std::rename(tmp.c_str(), path.c_str()) != 0) fail(errno);
  if (durable) {
    // The rename itself is durable once the directory entry is on disk (POSIX fsync on the
    // directory); without it a power cut may bring back the old file, never a half-written one.
    std::string dir = std::filesystem::path(path).parent_path().string();
    if (dir.empty()) dir = ".";
    if (const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC); dfd >= 0) {
      fsync_retrying(dfd);
      ::close(dfd);
    }
  }
}

namespace io_detail {

std::string shortest(double value) {
  char buf[64];
  auto [p, ec] = std::to_chars(buf, buf + sizeof buf, value);
  return std::string(buf, p);
}

bool read_text_line(std::istream& in, std::string& line, bool first) {
  if (!std::getline(in, line)) return false;
  if (!line.empty() && line.back() == '\r') line.pop_back();
  if (first && line.compare(0, 3, "\xEF\xBB\xBF") == 0) line.erase(0, 3);
  return true;
}

}  // namespace io_detail

}  // namespace taut
