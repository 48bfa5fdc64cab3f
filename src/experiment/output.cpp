#include "softankle/experiment/output.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

#include "softankle/core/error.hpp"

namespace softankle::experiment {

namespace fs = std::filesystem;

namespace {
bool owned_by(const std::string& name, const std::vector<std::string>& owned) {
  for (const auto& o : owned) {
    if (!o.empty() && o.back() == '*') {
      if (name.compare(0, o.size() - 1, o, 0, o.size() - 1) == 0) return true;
    } else if (name == o) {
      return true;
    }
  }
  return false;
}
}  // namespace

void prepare_output_dir(const std::string& dir, const std::vector<std::string>& owned, bool overwrite) {
  std::error_code ec;
  const fs::file_status st = fs::status(dir, ec);
  if (!fs::exists(st)) {
    fs::create_directories(dir, ec);
    if (ec) throw Error(Problem{dir, "", "", "", 0, "cannot create the output directory: " + ec.message()});
    return;
  }
  if (!fs::is_directory(st)) {
    throw Error(Problem{dir, "", "", "a directory (or a path that does not exist yet)", 0,
                        "the output path exists and is not a directory"});
  }
  std::vector<fs::path> entries;
  for (const auto& e : fs::directory_iterator(dir, ec)) entries.push_back(e.path());
  if (ec) throw Error(Problem{dir, "", "", "", 0, "cannot read the output directory: " + ec.message()});
  if (entries.empty()) return;
  if (!overwrite) {
    throw Error(Problem{dir, "", "", "an empty or new directory, or --overwrite to replace what softankle wrote there", 0,
                        "the output directory is not empty (" + std::to_string(entries.size()) + " entries)"});
  }
  for (const auto& p : entries) {
    if (!owned_by(p.filename().string(), owned)) continue;
    fs::remove_all(p, ec);
    if (ec) throw Error(Problem{p.string(), "", "", "", 0, "cannot remove an earlier result: " + ec.message()});
  }
}

void write_file(const std::string& path, const std::string& text) {
  auto fail = [&](const char* what) {
    throw Error(Problem{path, "", "", "", 0, std::string(what) + ": " + std::strerror(errno)});
  };
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) fail("cannot create");
  const char* p = text.data();
  std::size_t n = text.size();
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) {
      const int e = w == 0 ? ENOSPC : errno;
      ::close(fd);
      errno = e;
      fail("cannot write");
    }
    p += w;
    n -= static_cast<std::size_t>(w);
  }
  if (::fsync(fd) != 0) {
    const int e = errno;
    ::close(fd);
    errno = e;
    fail("cannot write");
  }
  if (::close(fd) != 0) fail("cannot write");
}

}  // namespace softankle::experiment
