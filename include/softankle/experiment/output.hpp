#pragma once
// Where the commands write (docs/configuration.md, "Output directories"): an output directory must be new or empty,
// so that old results are never mixed with new ones; with `overwrite`, what the command writes there is removed
// first (and nothing else). Every file is written whole and checked: a failed write, a full disk or a failed fsync
// is an Error naming the file.
#include <string>
#include <vector>

namespace softankle::experiment {

/// Creates `dir` (and its parents) when it does not exist. An existing directory must be empty, or `overwrite` set:
/// then every entry named in `owned` (a name, or a prefix ending in '*', e.g. "fault_report*") is removed, files
/// and directories alike. Throws softankle::Error when `dir` is not a directory, is not empty without `overwrite`,
/// or cannot be created or cleared.
void prepare_output_dir(const std::string& dir, const std::vector<std::string>& owned, bool overwrite);

/// Writes `text` to `path` (created or truncated), every write checked, then fsync; throws softankle::Error.
void write_file(const std::string& path, const std::string& text);

}  // namespace softankle::experiment
