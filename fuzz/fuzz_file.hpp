#pragma once
// For the harnesses of the loaders that take a path: the fuzzer's bytes written to one regular file per process
// (in /dev/shm when it exists, a memory file system), rewritten in place for every input.
#include <fcntl.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

namespace softankle::fuzz {

class FuzzFile {
 public:
  explicit FuzzFile(const char* suffix) {
    const char* dir = ::access("/dev/shm", W_OK) == 0 ? "/dev/shm" : (std::getenv("TMPDIR") ? std::getenv("TMPDIR") : "/tmp");
    path_ = std::string(dir) + "/softankle-fuzz-" + std::to_string(::getpid()) + suffix;
    fd_ = ::open(path_.c_str(), O_RDWR | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
    if (fd_ < 0) std::abort();
  }
  ~FuzzFile() {
    ::close(fd_);
    ::unlink(path_.c_str());
  }
  /// The file now holds exactly these bytes; returns its path.
  const std::string& write(const std::uint8_t* data, std::size_t size) {
    if (::ftruncate(fd_, 0) != 0) std::abort();
    std::size_t done = 0;
    while (done < size) {
      const ssize_t n = ::pwrite(fd_, data + done, size - done, static_cast<off_t>(done));
      if (n <= 0) std::abort();
      done += static_cast<std::size_t>(n);
    }
    return path_;
  }

 private:
  std::string path_;
  int fd_ = -1;
};

/// One file per process, removed at exit.
inline FuzzFile& yaml_file() {
  static FuzzFile f(".yaml");
  return f;
}

}  // namespace softankle::fuzz
