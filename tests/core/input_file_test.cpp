#include "softankle/core/input_file.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

namespace softankle::config {
namespace {
namespace fs = std::filesystem;

fs::path temp_dir() {
  const fs::path d = fs::temp_directory_path() / ("softankle-input-file-test-" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

TEST(InputFile, ReadsARegularFileWhole) {
  const fs::path p = temp_dir() / "a.yaml";
  std::ofstream(p, std::ios::binary) << std::string("a: 1\n\0b", 7);
  std::string text;
  InputFileError e;
  ASSERT_TRUE(read_input_file(p, "YAML", 100, &text, &e)) << e.what;
  EXPECT_EQ(text, std::string("a: 1\n\0b", 7));
  ASSERT_TRUE(read_input_file(p, "YAML", 7, &text, &e)) << "exactly the limit is accepted";
  EXPECT_FALSE(read_input_file(p, "YAML", 6, &text, &e));
  EXPECT_EQ(e.what, "is 7 bytes");
  EXPECT_EQ(e.expected, "a YAML file of at most 6 bytes (6 bytes)");
  EXPECT_TRUE(text.empty());
}

TEST(InputFile, RefusesWhatIsNotARegularFileWithoutReadingIt) {
  std::string text = "left over";
  InputFileError e;
  EXPECT_FALSE(read_input_file("/nonexistent/x.yaml", "YAML", 1 << 20, &text, &e));
  EXPECT_EQ(e.what, "no such file");
  EXPECT_EQ(e.expected, "an existing YAML file");
  EXPECT_TRUE(text.empty());

  EXPECT_FALSE(read_input_file(temp_dir(), "YAML", 1 << 20, &text, &e));
  EXPECT_EQ(e.what, "is a directory");
  EXPECT_EQ(e.expected, "a regular YAML file");

  // a FIFO with no writer: opening it for reading would block
  const fs::path fifo = temp_dir() / "fifo.yaml";
  fs::remove(fifo);
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_FALSE(read_input_file(fifo, "CSV", 1 << 20, &text, &e));
  EXPECT_EQ(e.what, "is a FIFO (named pipe)");
  EXPECT_EQ(e.expected, "a regular CSV file");

  // a device without end, also through a symbolic link
  EXPECT_FALSE(read_input_file("/dev/zero", "YAML", 1 << 20, &text, &e));
  EXPECT_EQ(e.what, "is a character device");
  const fs::path link = temp_dir() / "zero.yaml";
  fs::remove(link);
  fs::create_symlink("/dev/zero", link);
  EXPECT_FALSE(read_input_file(link, "YAML", 1 << 20, &text, &e));
  EXPECT_EQ(e.what, "is a character device");
  EXPECT_TRUE(text.empty());
}

// A path that is not UTF-8 could not be written into summary.json after the run: refused before it.
TEST(InputFile, RefusesAPathThatIsNotUtf8) {
  const fs::path p = temp_dir() / "caf\xe9.yaml";
  std::ofstream(p) << "a: 1\n";
  std::string text;
  InputFileError e;
  EXPECT_FALSE(read_input_file(p, "YAML", 100, &text, &e));
  EXPECT_EQ(e.what, "has a path that is not valid UTF-8");
  EXPECT_EQ(e.expected, "a YAML file whose path is UTF-8 text");
  const fs::path ok = temp_dir() / "caf\xc3\xa9.yaml";
  std::ofstream(ok) << "a: 1\n";
  EXPECT_TRUE(read_input_file(ok, "YAML", 100, &text, &e)) << e.what;
}

TEST(InputFile, RefusesALargeFileFromItsSize) {
  const fs::path p = temp_dir() / "big.csv";
  { std::ofstream(p) << ""; }
  fs::resize_file(p, (std::uintmax_t{64} << 20) + 1);  // sparse: nothing is written, the size is what counts
  std::string text;
  InputFileError e;
  EXPECT_FALSE(read_input_file(p, "CSV", kMaxCsvFileBytes, &text, &e));
  EXPECT_EQ(e.what, "is 67108865 bytes");
  EXPECT_EQ(e.expected, "a CSV file of at most 67108864 bytes (64 MiB)");
  fs::remove(p);
}

TEST(Utf8, AcceptsWellFormedText) {
  EXPECT_EQ(invalid_utf8_offset(""), std::string_view::npos);
  EXPECT_EQ(invalid_utf8_offset("plain ascii\n\t"), std::string_view::npos);
  EXPECT_EQ(invalid_utf8_offset("caf\xc3\xa9 \xe2\x82\xac \xf0\x9f\xa6\xb6 \xef\xbb\xbf"), std::string_view::npos);
  EXPECT_EQ(invalid_utf8_offset("\xed\x9f\xbf \xee\x80\x80 \xf4\x8f\xbf\xbf"), std::string_view::npos);  // edges
}

TEST(Utf8, FindsTheFirstBadByte) {
  EXPECT_EQ(invalid_utf8_offset("name: caf\xe9\n"), 9u);          // Latin-1
  EXPECT_EQ(invalid_utf8_offset("ab\x80"), 2u);                   // a lone continuation byte
  EXPECT_EQ(invalid_utf8_offset("\xc0\x80"), 0u);                 // overlong NUL
  EXPECT_EQ(invalid_utf8_offset("\xc1\xbf"), 0u);                 // overlong
  EXPECT_EQ(invalid_utf8_offset("\xe0\x9f\xbf"), 0u);             // overlong 3-byte
  EXPECT_EQ(invalid_utf8_offset("\xf0\x8f\xbf\xbf"), 0u);         // overlong 4-byte
  EXPECT_EQ(invalid_utf8_offset("x\xed\xa0\x80"), 1u);            // a UTF-16 surrogate
  EXPECT_EQ(invalid_utf8_offset("\xf4\x90\x80\x80"), 0u);         // above U+10FFFF
  EXPECT_EQ(invalid_utf8_offset("\xf5\x80\x80\x80"), 0u);
  EXPECT_EQ(invalid_utf8_offset("\xff"), 0u);
  EXPECT_EQ(invalid_utf8_offset("ok \xe2\x82"), 3u);              // cut short at the end
  EXPECT_EQ(invalid_utf8_offset("ok \xe2\x82x"), 3u);             // cut short by an ASCII byte
  EXPECT_EQ(describe_invalid_utf8("a: 1\nname: caf\xe9\n", 14), "byte 0xe9 at line 2, column 10 is not valid UTF-8");
}

}  // namespace
}  // namespace softankle::config
