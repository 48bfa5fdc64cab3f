#pragma once
// The journal of a long computation made of numbered tasks (a calibration's robots, an uncertainty reproduction's
// robot x seed pairs): DIR/<stem>.jsonl for a whole run, DIR/shards/<stem>-I.jsonl for part I of C (a Slurm array
// task). Its first line is {"<kind>": fingerprint}, what decides the tasks and their results; then one JSON object per
// finished task, {"k": its index, ...}, appended and flushed as the task ends. A killed run loses only the tasks it was
// running; run again into the same DIR, it takes the tasks of every journal there (its own and the shards) and runs
// the others. Private to the experiment layer.
#include <cstddef>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "softankle/experiment/calibrate.hpp"

namespace softankle::experiment::detail {

struct JournalKind {
  const char* key;   ///< the first line's key: "calibration", "uncertainty"
  const char* stem;  ///< the files' name: "robots" -> robots.jsonl, shards/robots-I.jsonl
  const char* what;  ///< in messages: "calibration", "uncertainty reproduction"
  const char* task;  ///< in messages: "robot", "task"
};

/// One line per task index, empty where the task is not finished.
using JournalLines = std::vector<std::optional<nlohmann::json>>;

/// DIR/<stem>.jsonl, or with parts > 0 shard_file(DIR, kind, part).
std::string journal_file(const std::string& dir, const JournalKind& kind, std::size_t part = 0, std::size_t parts = 0);
/// DIR/shards/<stem>-<part>.jsonl: the journal of part `part` (a Slurm array task).
std::string shard_file(const std::string& dir, const JournalKind& kind, std::size_t part);
/// The journals in DIR: its own, then the shards by name.
std::vector<std::string> journals_in(const std::string& dir, const JournalKind& kind);

/// The finished tasks of one journal (count task indices). A last line cut short by a kill is left out; a first line
/// of another fingerprint, an index out of range, or any other line that is not JSON or that `check` refuses (by
/// throwing) is an Error naming the file and the line. A missing file holds no task.
JournalLines read_journal(const std::string& file, const JournalKind& kind, const nlohmann::json& fingerprint,
                          std::size_t count, const std::function<void(const nlohmann::json&)>& check);
/// The finished tasks of every journal in DIR (the first journal's line where two hold the same task).
JournalLines read_journals(const std::string& dir, const JournalKind& kind, const nlohmann::json& fingerprint,
                           std::size_t count, const std::function<void(const nlohmann::json&)>& check);

/// Writes `file` anew (through a renamed temporary: a kill leaves the old or the new one): the first line, then the
/// finished tasks of `lines` (with parts > 0 only those with k % parts == part). Throws softankle::Error.
void rewrite_journal(const std::string& file, const JournalKind& kind, const nlohmann::json& fingerprint,
                     const JournalLines& lines, std::size_t part = 0, std::size_t parts = 0);

/// Prepares DIR for a run of `count` tasks, or part `part` of `parts` (parts > 0, a Slurm array task), and returns the
/// tasks already finished, after writing the run's own journal anew with them (its header alone when none):
/// - a part: DIR/shards/ is created, and the part's own journal read;
/// - a whole run: when DIR holds journals of an unfinished run (no `result` file in DIR) and not `overwrite`, every
///   journal there is read (a journal of other options is an Error, nothing is touched); otherwise DIR is prepared as
///   prepare_output_dir(DIR, owned, overwrite) does, and no task is finished.
JournalLines open_journals(const std::string& dir, const JournalKind& kind, const nlohmann::json& fingerprint,
                           std::size_t count, std::size_t part, std::size_t parts, const std::string& result,
                           const std::vector<std::string>& owned, bool overwrite,
                           const std::function<void(const nlohmann::json&)>& check);

/// Submits `count` tasks as the job array of SlurmParts: array task I runs `<softankle> <args> --out DIR --part I/C
/// --jobs 1 --quiet`. The script is DIR/slurm/<name>-<n>.sbatch (the first n not taken); `dir` is absolute. Throws
/// softankle::Error (per_job out of range, sbatch missing or refusing).
SlurmPartsSubmission submit_parts(const std::string& dir, const std::string& name, const std::string& comment,
                                  const std::string& args, std::size_t count, const SlurmParts& slurm);

/// Appends task lines to a journal, each flushed at once. Not thread-safe: callers serialise.
class JournalWriter {
 public:
  /// Opens `file` for appending; throws softankle::Error when it cannot.
  explicit JournalWriter(std::string file);
  /// Appends {"k": k} merged with `line`.
  void add(std::size_t k, nlohmann::json line);
  /// Throws softankle::Error when a write failed (a full disk).
  void check() const;
  const std::string& file() const noexcept { return file_; }

 private:
  std::string file_;
  std::ofstream out_;
};

/// Removes DIR's journals (its own and shards/) once their tasks are in a finished result.
void remove_journals(const std::string& dir, const JournalKind& kind);

}  // namespace softankle::experiment::detail
