#include "softankle/core/input_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>

namespace softankle {
namespace {

const char* kind_of(mode_t mode) {
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISFIFO(mode)) return "a FIFO (named pipe)";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  return "not a regular file";
}

std::string size_text(std::size_t bytes) {
  if (bytes % (std::size_t{1} << 20) == 0) return std::to_string(bytes >> 20) + " MiB";
  if (bytes % (std::size_t{1} << 10) == 0) return std::to_string(bytes >> 10) + " KiB";
  return std::to_string(bytes) + " bytes";
}

struct Fd {
  int fd = -1;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

}  // namespace

bool read_input_file(const std::string& path, const std::string& kind, std::size_t max_bytes, std::string* text,
                     InputFileError* error) {
  text->clear();
  const std::string limit = "a " + kind + " file of at most " + std::to_string(max_bytes) + " bytes (" + size_text(max_bytes) + ")";
  auto fail = [&](std::string what, std::string expected) {
    text->clear();
    text->shrink_to_fit();
    *error = {std::move(what), std::move(expected)};
    return false;
  };
  // Refuse what is not a regular file before opening it (opening a FIFO may block, a device may have effects), then
  // open without blocking and check the opened file again (the path may have changed in between).
  // The path is written into the JSON summaries, which hold UTF-8 only: refuse it here, before anything runs.
  if (invalid_utf8_offset(path) != std::string_view::npos) {
    return fail("has a path that is not valid UTF-8", "a " + kind + " file whose path is UTF-8 text");
  }
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    const int e = errno;
    if (e == ENOENT) return fail("no such file", "an existing " + kind + " file");
    return fail(std::string("cannot be read: ") + std::strerror(e), "a readable " + kind + " file");
  }
  if (!S_ISREG(st.st_mode)) return fail(std::string("is ") + kind_of(st.st_mode), "a regular " + kind + " file");
  Fd f;
  f.fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK | O_NOCTTY);
  if (f.fd < 0) return fail(std::string("cannot be opened: ") + std::strerror(errno), "a readable " + kind + " file");
  if (::fstat(f.fd, &st) != 0) return fail(std::string("cannot be read: ") + std::strerror(errno), "a readable " + kind + " file");
  if (!S_ISREG(st.st_mode)) return fail(std::string("is ") + kind_of(st.st_mode), "a regular " + kind + " file");
  if (st.st_size < 0 || static_cast<unsigned long long>(st.st_size) > max_bytes) {
    return fail("is " + std::to_string(static_cast<long long>(st.st_size)) + " bytes", limit);
  }
  text->resize(static_cast<std::size_t>(st.st_size));
  std::size_t got = 0;
  for (;;) {
    if (got == text->size()) {
      if (text->size() > max_bytes) return fail("is more than " + std::to_string(max_bytes) + " bytes", limit);
      // the file may have grown since fstat: read on, at most one byte past the limit
      text->resize(std::min(max_bytes + 1, std::max<std::size_t>(2 * got, 4096)));
    }
    const ssize_t n = ::read(f.fd, text->data() + got, text->size() - got);
    if (n < 0) {
      if (errno == EINTR) continue;
      return fail(std::string("cannot be read: ") + std::strerror(errno), "a readable " + kind + " file");
    }
    if (n == 0) break;
    got += static_cast<std::size_t>(n);
  }
  text->resize(got);
  if (got > max_bytes) return fail("is more than " + std::to_string(max_bytes) + " bytes", limit);
  return true;
}

std::size_t invalid_utf8_offset(std::string_view text) noexcept {
  const auto* s = reinterpret_cast<const unsigned char*>(text.data());
  const std::size_t n = text.size();
  std::size_t i = 0;
  while (i < n) {
    const unsigned char c = s[i];
    if (c < 0x80) {
      ++i;
      continue;
    }
    std::size_t len = 0;
    unsigned char lo = 0x80, hi = 0xBF;  // the accepted range of the second byte (RFC 3629, section 4)
    if (c >= 0xC2 && c <= 0xDF) {
      len = 2;
    } else if (c >= 0xE0 && c <= 0xEF) {
      len = 3;
      if (c == 0xE0) lo = 0xA0;  // no overlong forms
      if (c == 0xED) hi = 0x9F;  // no surrogates
    } else if (c >= 0xF0 && c <= 0xF4) {
      len = 4;
      if (c == 0xF0) lo = 0x90;  // no overlong forms
      if (c == 0xF4) hi = 0x8F;  // nothing above U+10FFFF
    } else {
      return i;
    }
    if (i + 1 >= n || s[i + 1] < lo || s[i + 1] > hi) return i;
    for (std::size_t k = 2; k < len; ++k) {
      if (i + k >= n || s[i + k] < 0x80 || s[i + k] > 0xBF) return i;
    }
    i += len;
  }
  return std::string_view::npos;
}

std::string describe_invalid_utf8(std::string_view text, std::size_t offset) {
  int line = 1;
  std::size_t line_start = 0;
  for (std::size_t i = 0; i < offset && i < text.size(); ++i) {
    if (text[i] == '\n') {
      ++line;
      line_start = i + 1;
    }
  }
  char hex[8];
  std::snprintf(hex, sizeof hex, "0x%02x", offset < text.size() ? static_cast<unsigned char>(text[offset]) : 0u);
  return std::string("byte ") + hex + " at line " + std::to_string(line) + ", column " +
         std::to_string(offset - line_start + 1) + " is not valid UTF-8";
}

}  // namespace softankle
