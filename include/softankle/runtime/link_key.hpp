#pragma once
// The shared key of an authenticated I/O link (docs/protocol.md, "Authentication"): HMAC-SHA256 (RFC 2104) of each
// frame's header and payload, computed by libsodium; the key's inner and outer states are computed once, so that
// tagging and checking a frame is noexcept, allocation-free and takes a fixed time (4 SHA-256 blocks for the
// largest frame). Checking compares in constant time.
//
// The key file: exactly 64 hexadecimal digits (a 32-byte key), optionally followed by one newline, in a regular file
// that only its owner may read or write (mode 0600 or 0400). Make one with
//   umask 077 && od -An -N32 -tx1 /dev/urandom | tr -d ' \n' > box.key
// and give the same file to both ends (`serve-sim --key box.key`, `run --backend udp://127.0.0.1:PORT?key=box.key`
// or `run --key box.key`).
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>

namespace softankle::runtime {

/// A key file that cannot be used; what() names the file, what is wrong and what is accepted.
class KeyFileError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

class LinkKey {
 public:
  static constexpr std::size_t kKeySize = 32;  ///< [bytes]
  static constexpr std::size_t kTagSize = 32;  ///< HMAC-SHA256 [bytes]
  using Tag = std::array<std::uint8_t, kTagSize>;

  /// From the key's bytes. Throws std::runtime_error if the crypto library cannot start.
  explicit LinkKey(std::span<const std::uint8_t, kKeySize> key);
  ~LinkKey();  ///< wipes the key's states
  LinkKey(const LinkKey&) = default;
  LinkKey& operator=(const LinkKey&) = default;

  /// HMAC-SHA256(key, data) into *tag.
  void tag(std::span<const std::uint8_t> data, Tag* tag) const noexcept;
  /// True when `tag` is HMAC-SHA256(key, data); the comparison takes the same time wherever the tags differ.
  bool verify(std::span<const std::uint8_t> data, std::span<const std::uint8_t, kTagSize> tag) const noexcept;

 private:
  alignas(16) std::array<unsigned char, 256> state_{};  // libsodium's crypto_auth_hmacsha256_state, keyed
};

/// Reads a key file (format above). Throws KeyFileError when the file is missing, not a regular file, readable or
/// writable by others than its owner, of another size, or not 64 hexadecimal digits.
LinkKey load_link_key(const std::string& path);

/// A random 64-bit number other than 0 (the operating system's generator, through libsodium): session ids and
/// nonces. noexcept and allocation-free.
std::uint64_t random_nonzero_u64() noexcept;

/// Starts the crypto library (idempotent); throws std::runtime_error if it cannot start. The box and the client
/// call it at setup, so that random_nonzero_u64() may be called on a real-time path.
void init_link_crypto();

}  // namespace softankle::runtime
