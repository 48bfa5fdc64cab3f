#pragma once
// The checks every input file passes before it is parsed, shared by the YAML reader (robot, truth, subjects,
// controllers, scenarios) and the CSV readers (trajectories, scenario samples).
//
// Only regular files are read (a directory, FIFO, socket or device such as /dev/zero is refused at once: the file
// is opened without blocking and checked with fstat before a byte is read), up to a size limit per kind of file,
// and their text must be valid UTF-8. docs/configuration.md lists the limits.
#include <cstddef>
#include <string>
#include <string_view>

namespace softankle {

/// Largest configuration (YAML) file read: 1 MiB (the shipped ones are under 8 KiB).
inline constexpr std::size_t kMaxYamlFileBytes = std::size_t{1} << 20;
/// Largest CSV file read (trajectories, a scenario's sampled profiles): 64 MiB (about 45 min of a 1 kHz trajectory).
inline constexpr std::size_t kMaxCsvFileBytes = std::size_t{64} << 20;
/// Largest run log read (log.csv of simulate, run and sessions, for their metrics, identification and Python):
/// 16 GiB (a log row is about 600 bytes: some 8 h at 1 kHz).
inline constexpr std::size_t kMaxLogFileBytes = std::size_t{1} << 34;

/// Why an input file was refused: `what` as found ("is a FIFO (named pipe)", "is 52428800 bytes"), `expected` what
/// is accepted ("a regular YAML file", "a YAML file of at most 1048576 bytes (1 MiB)").
struct InputFileError {
  std::string what;
  std::string expected;
};

/// Reads the whole regular file at `path` into *text. Returns false with *error filled (and *text empty) for a
/// path that is not UTF-8 (paths are written into the JSON summaries), a missing or unreadable path, anything but
/// a regular file (symbolic links are followed), or a file larger than
/// max_bytes (checked before reading and again while reading, so a file that grows is still refused). `kind`
/// names the file in error->expected ("YAML": "an existing YAML file", "a regular YAML file", ...).
bool read_input_file(const std::string& path, const std::string& kind, std::size_t max_bytes, std::string* text,
                     InputFileError* error);

/// The offset of the first byte of `text` that does not belong to well-formed UTF-8 (RFC 3629: no overlong forms,
/// no surrogates, nothing above U+10FFFF), or std::string_view::npos when all of it is valid.
std::size_t invalid_utf8_offset(std::string_view text) noexcept;

/// For a message: "byte 0xff at line 3, column 7 is not valid UTF-8" for the byte at `offset` of `text`.
std::string describe_invalid_utf8(std::string_view text, std::size_t offset);

}  // namespace softankle
