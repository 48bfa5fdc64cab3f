#include "softankle/runtime/link_key.hpp"

#include <fcntl.h>
#include <sodium.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

namespace softankle::runtime {

namespace {

static_assert(sizeof(crypto_auth_hmacsha256_state) <= 256, "LinkKey::state_ holds libsodium's HMAC state");
static_assert(alignof(crypto_auth_hmacsha256_state) <= 16, "LinkKey::state_ is aligned for libsodium's HMAC state");
static_assert(crypto_auth_hmacsha256_BYTES == LinkKey::kTagSize, "HMAC-SHA256 tags are 32 bytes");

constexpr std::size_t kHexDigits = 2 * LinkKey::kKeySize;
const char* const kFormat = "expected exactly 64 hexadecimal digits (a 32-byte key), optionally followed by one "
                            "newline";

int hex_value(char c) noexcept {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

std::string octal_mode(mode_t m) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "%04o", static_cast<unsigned>(m & 07777));
  return buf;
}

struct Fd {
  int fd;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

}  // namespace

void init_link_crypto() {
  if (sodium_init() < 0) throw std::runtime_error("the crypto library (libsodium) could not start");
}

LinkKey::LinkKey(std::span<const std::uint8_t, kKeySize> key) {
  init_link_crypto();
  auto* st = reinterpret_cast<crypto_auth_hmacsha256_state*>(state_.data());
  crypto_auth_hmacsha256_init(st, key.data(), key.size());
}

LinkKey::~LinkKey() { sodium_memzero(state_.data(), state_.size()); }

void LinkKey::tag(std::span<const std::uint8_t> data, Tag* out) const noexcept {
  crypto_auth_hmacsha256_state st;
  std::memcpy(&st, state_.data(), sizeof st);  // the keyed inner and outer states: no key schedule per frame
  crypto_auth_hmacsha256_update(&st, data.data(), data.size());
  crypto_auth_hmacsha256_final(&st, out->data());
  sodium_memzero(&st, sizeof st);
}

bool LinkKey::verify(std::span<const std::uint8_t> data, std::span<const std::uint8_t, kTagSize> t) const noexcept {
  Tag expected;
  tag(data, &expected);
  const bool ok = crypto_verify_32(expected.data(), t.data()) == 0;  // constant time
  sodium_memzero(expected.data(), expected.size());
  return ok;
}

LinkKey load_link_key(const std::string& path) {
  const std::string what = "key file '" + path + "'";
  // O_NONBLOCK: a FIFO does not hang the open; it is refused below as not a regular file.
  Fd f{::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOCTTY | O_NONBLOCK)};
  if (f.fd < 0) throw KeyFileError(what + ": cannot open it: " + std::strerror(errno));
  struct stat st {};
  if (::fstat(f.fd, &st) != 0) throw KeyFileError(what + ": cannot stat it: " + std::strerror(errno));
  if (!S_ISREG(st.st_mode)) {
    const char* kind = S_ISDIR(st.st_mode) ? "a directory" : S_ISFIFO(st.st_mode) ? "a FIFO"
                       : S_ISCHR(st.st_mode) || S_ISBLK(st.st_mode) ? "a device" : "not a regular file";
    throw KeyFileError(what + " is " + kind + ": the key must be in a regular file");
  }
  if ((st.st_mode & 077) != 0) {
    throw KeyFileError(what + " has mode " + octal_mode(st.st_mode) +
                       ": group or others may access it; a key file must be readable and writable by its owner "
                       "only (chmod 600 '" + path + "')");
  }
  if (!(st.st_size == static_cast<off_t>(kHexDigits) || st.st_size == static_cast<off_t>(kHexDigits + 1))) {
    throw KeyFileError(what + " is " + std::to_string(st.st_size) + " bytes: " + kFormat);
  }
  std::array<char, kHexDigits + 2> text{};
  std::size_t n = 0;
  while (n < text.size()) {
    const ssize_t r = ::read(f.fd, text.data() + n, text.size() - n);
    if (r < 0 && errno == EINTR) continue;
    if (r < 0) throw KeyFileError(what + ": cannot read it: " + std::strerror(errno));
    if (r == 0) break;
    n += static_cast<std::size_t>(r);
  }
  struct Wipe {
    std::array<char, kHexDigits + 2>& t;
    ~Wipe() { sodium_memzero(t.data(), t.size()); }
  } wipe{text};
  if (!(n == kHexDigits || (n == kHexDigits + 1 && text[kHexDigits] == '\n'))) {
    throw KeyFileError(what + " is " + std::to_string(n) + " bytes as read (" +
                       (n == kHexDigits + 1 ? "the last is not a newline" : "it changed while read") + "): " +
                       kFormat);
  }
  std::array<std::uint8_t, LinkKey::kKeySize> key{};
  for (std::size_t i = 0; i < LinkKey::kKeySize; ++i) {
    const int hi = hex_value(text[2 * i]);
    const int lo = hex_value(text[2 * i + 1]);
    if (hi < 0 || lo < 0) {
      sodium_memzero(key.data(), key.size());
      throw KeyFileError(what + ": character " + std::to_string(hi < 0 ? 2 * i + 1 : 2 * i + 2) +
                         " is not a hexadecimal digit: " + kFormat);
    }
    key[i] = static_cast<std::uint8_t>(hi << 4 | lo);
  }
  bool all_zero = true;
  for (const std::uint8_t b : key) all_zero = all_zero && b == 0;
  if (all_zero) throw KeyFileError(what + ": the key is all zeros: make a random one (docs/protocol.md)");
  LinkKey k(key);
  sodium_memzero(key.data(), key.size());
  return k;
}

std::uint64_t random_nonzero_u64() noexcept {
  std::uint64_t v = 0;
  while (v == 0) randombytes_buf(&v, sizeof v);
  return v;
}

}  // namespace softankle::runtime
