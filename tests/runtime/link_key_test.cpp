// The link's key file (src/runtime/link_key.cpp): what is accepted, and a clear error for everything else (missing,
// not a regular file, readable by others, wrong size, not hexadecimal, all zeros); the udp backend's ?key=FILE.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <filesystem>
#include <fstream>
#include <string>

#include "softankle/runtime/link_key.hpp"
#include "softankle/runtime/udp_backend.hpp"

namespace softankle::runtime {
namespace {

namespace fs = std::filesystem;

const std::string kCountingHex = "000102030405060708090a0b0c0d0e0f101112131415161718191a1b1c1d1e1f";

struct KeyDir {
  KeyDir() : dir(fs::temp_directory_path() / ("softankle_key_" + std::to_string(::getpid()))) {
    fs::remove_all(dir);
    fs::create_directories(dir);
  }
  ~KeyDir() { fs::remove_all(dir); }
  std::string write(const std::string& name, const std::string& text, mode_t mode = 0600) const {
    const std::string p = (dir / name).string();
    std::ofstream(p, std::ios::binary | std::ios::trunc) << text;
    ::chmod(p.c_str(), mode);
    return p;
  }
  fs::path dir;
};

/// The message of the KeyFileError that loading `path` throws ("" if it loads).
std::string load_error(const std::string& path) {
  try {
    load_link_key(path);
  } catch (const KeyFileError& e) {
    return e.what();
  }
  return "";
}

LinkKey::Tag tag_of(const LinkKey& k) {
  const std::array<std::uint8_t, 5> msg{1, 2, 3, 4, 5};
  LinkKey::Tag t{};
  k.tag(msg, &t);
  return t;
}

TEST(LinkKeyFile, AcceptsSixtyFourHexDigitsOwnerOnly) {
  KeyDir d;
  std::array<std::uint8_t, 32> bytes{};
  for (std::size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<std::uint8_t>(i);
  const LinkKey expected(bytes);
  for (const auto& [name, text, mode] : {std::tuple<const char*, std::string, mode_t>{"a.key", kCountingHex, 0600},
                                         {"b.key", kCountingHex + "\n", 0400},
                                         {"c.key", "000102030405060708090A0B0C0D0E0F101112131415161718191A1B1C1D1E1F",
                                          0600}}) {
    const std::string p = d.write(name, text, mode);
    EXPECT_EQ(load_error(p), "") << name;
    EXPECT_EQ(tag_of(load_link_key(p)), tag_of(expected)) << name << ": the key is the bytes the digits spell";
  }
}

TEST(LinkKeyFile, RefusesWhatIsNotAKeyFileWithAClearMessage) {
  KeyDir d;
  const auto has = [](const std::string& msg, const std::string& part) {
    return msg.find(part) != std::string::npos;
  };
  {
    const std::string p = (d.dir / "missing.key").string();
    const std::string e = load_error(p);
    EXPECT_TRUE(has(e, p) && has(e, "cannot open")) << e;
  }
  {
    const std::string p = (d.dir / "sub").string();
    fs::create_directories(p);
    const std::string e = load_error(p);
    EXPECT_TRUE(has(e, p) && has(e, "a directory") && has(e, "regular file")) << e;
  }
  {
    const std::string p = (d.dir / "fifo").string();
    ASSERT_EQ(::mkfifo(p.c_str(), 0600), 0);
    const std::string e = load_error(p);  // must not hang waiting for a writer
    EXPECT_TRUE(has(e, "a FIFO")) << e;
  }
  for (const mode_t mode : {0644, 0640, 0604, 0660, 0602}) {
    const std::string p = d.write("open.key", kCountingHex, mode);
    const std::string e = load_error(p);
    char m[8];
    std::snprintf(m, sizeof m, "%04o", static_cast<unsigned>(mode));
    EXPECT_TRUE(has(e, p) && has(e, std::string("mode ") + m) && has(e, "chmod 600")) << e;
  }
  struct Bad {
    std::string text;
    std::string says;
  };
  for (const Bad& b : {Bad{"", "0 bytes"}, Bad{kCountingHex.substr(0, 63), "63 bytes"},
                       Bad{kCountingHex + "\n\n", "66 bytes"}, Bad{kCountingHex + "0", "not a newline"},
                       Bad{std::string(4096, 'a'), "4096 bytes"},
                       Bad{"zz" + kCountingHex.substr(2), "character 1 is not a hexadecimal digit"},
                       Bad{kCountingHex.substr(0, 40) + "-" + kCountingHex.substr(41),
                           "character 41 is not a hexadecimal digit"},
                       Bad{std::string(64, '0'), "all zeros"}}) {
    const std::string p = d.write("bad.key", b.text);
    const std::string e = load_error(p);
    EXPECT_TRUE(has(e, p) && has(e, b.says)) << "'" << b.text.substr(0, 70) << "': " << e;
    if (b.says.find("bytes") != std::string::npos || b.says.find("digit") != std::string::npos) {
      EXPECT_TRUE(has(e, "64 hexadecimal digits")) << e << ": says what is accepted";
    }
  }
}

TEST(LinkKeyFile, TheUdpBackendTakesItFromTheAddress) {
  KeyDir d;
  const std::string p = d.write("box.key", kCountingHex + "\n");
  const UdpBackendSpec s = parse_udp_backend_spec("udp://127.0.0.1:5005?key=" + p);
  EXPECT_EQ(s.endpoint.port, 5005);
  EXPECT_EQ(s.key_file, p);
  EXPECT_EQ(parse_udp_backend_spec("udp://127.0.0.1:5005").key_file, "");
  for (const char* bad : {"udp://127.0.0.1:5005?", "udp://127.0.0.1:5005?key=", "udp://127.0.0.1:5005?kee=x",
                          "udp://127.0.0.1:5005?insecure", "udp://127.0.0.1?key=x"}) {
    EXPECT_THROW(parse_udp_backend_spec(bad), std::invalid_argument) << bad;
  }
  const auto b = make_udp_backend("udp://127.0.0.1:5005?key=" + p, 1e-3);
  ASSERT_NE(b->options().key, nullptr);
  EXPECT_EQ(b->options().endpoint.port, 5005);
  EXPECT_EQ(make_udp_backend("udp://127.0.0.1:5005", 1e-3)->options().key, nullptr);
  const std::string open = d.write("open.key", kCountingHex, 0644);
  try {
    make_udp_backend("udp://127.0.0.1:5005?key=" + open, 1e-3);
    ADD_FAILURE() << "a key readable by others was taken";
  } catch (const KeyFileError& e) {
    EXPECT_NE(std::string(e.what()).find(open), std::string::npos) << e.what();
  }
}

TEST(LinkKeyRandom, NonceAndSessionIdsAreNeverZeroAndDiffer) {
  init_link_crypto();
  std::uint64_t prev = 0;
  int same = 0;
  for (int k = 0; k < 1000; ++k) {
    const std::uint64_t v = random_nonzero_u64();
    ASSERT_NE(v, 0u);
    same += v == prev ? 1 : 0;
    prev = v;
  }
  EXPECT_EQ(same, 0);
}

}  // namespace
}  // namespace softankle::runtime
