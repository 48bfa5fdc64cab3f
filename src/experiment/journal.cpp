#include "journal.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>

#include "softankle/core/error.hpp"
#include "softankle/experiment/output.hpp"
#include "softankle/experiment/study.hpp"

namespace softankle::experiment::detail {

namespace fs = std::filesystem;

namespace {

bool is_shard_of(const fs::path& p, const JournalKind& kind) {
  const std::string name = p.filename().string();
  const std::string prefix = std::string(kind.stem) + "-";
  return name.rfind(prefix, 0) == 0 && p.extension() == ".jsonl";
}

}  // namespace

std::string journal_file(const std::string& dir, const JournalKind& kind, std::size_t part, std::size_t parts) {
  if (parts == 0) return (fs::path(dir) / (std::string(kind.stem) + ".jsonl")).string();
  return shard_file(dir, kind, part);
}

std::string shard_file(const std::string& dir, const JournalKind& kind, std::size_t part) {
  return (fs::path(dir) / "shards" / fmt::format("{}-{}.jsonl", kind.stem, part)).string();
}

std::vector<std::string> journals_in(const std::string& dir, const JournalKind& kind) {
  std::vector<std::string> files;
  std::error_code ec;
  const std::string own = journal_file(dir, kind);
  if (fs::is_regular_file(own, ec)) files.push_back(own);
  std::vector<std::string> shards;
  for (const auto& e : fs::directory_iterator(fs::path(dir) / "shards", ec)) {
    if (is_shard_of(e.path(), kind)) shards.push_back(e.path().string());
  }
  std::sort(shards.begin(), shards.end());
  files.insert(files.end(), shards.begin(), shards.end());
  return files;
}

JournalLines read_journal(const std::string& file, const JournalKind& kind, const nlohmann::json& fingerprint,
                          std::size_t count, const std::function<void(const nlohmann::json&)>& check) {
  JournalLines done(count);
  std::ifstream in(file);
  std::string line;
  std::vector<std::string> lines;
  while (std::getline(in, line)) lines.push_back(line);
  const auto refuse = [&](std::size_t at, const std::string& why) {
    return Error(Problem{file, "", "",
                         fmt::format("the progress of an interrupted {} with the same options (or --overwrite to "
                                     "start again)", kind.what),
                         static_cast<int>(at + 1), why});
  };
  if (lines.empty()) return done;
  nlohmann::json head;
  try {
    head = nlohmann::json::parse(lines[0]);
  } catch (const std::exception&) {
    if (lines.size() == 1) return done;  // killed while writing its first line
    throw refuse(0, "its first line is not JSON");
  }
  if (!head.is_object() || !head.contains(kind.key) || head[kind.key] != fingerprint) {
    throw refuse(0, fmt::format("it is another {}'s (its options, scenarios, sample or ranges differ)", kind.what));
  }
  for (std::size_t i = 1; i < lines.size(); ++i) {
    try {
      nlohmann::json j = nlohmann::json::parse(lines[i]);
      const auto k = j.at("k").get<std::size_t>();
      if (k >= count) throw refuse(i, fmt::format("{} {} is beyond the {}'s {}", kind.task, k, kind.what, count));
      if (check) check(j);
      done[k] = std::move(j);
    } catch (const Error&) {
      throw;
    } catch (const std::exception& e) {
      if (i + 1 == lines.size()) break;  // the line the kill cut short
      throw refuse(i, fmt::format("a {}'s line cannot be read: {}", kind.task, e.what()));
    }
  }
  return done;
}

JournalLines read_journals(const std::string& dir, const JournalKind& kind, const nlohmann::json& fingerprint,
                           std::size_t count, const std::function<void(const nlohmann::json&)>& check) {
  JournalLines done(count);
  for (const auto& f : journals_in(dir, kind)) {
    JournalLines more = read_journal(f, kind, fingerprint, count, check);
    for (std::size_t k = 0; k < count; ++k) {
      if (more[k] && !done[k]) done[k] = std::move(more[k]);
    }
  }
  return done;
}

void rewrite_journal(const std::string& file, const JournalKind& kind, const nlohmann::json& fingerprint,
                     const JournalLines& lines, std::size_t part, std::size_t parts) {
  std::string text = nlohmann::json{{kind.key, fingerprint}}.dump() + "\n";
  for (std::size_t k = 0; k < lines.size(); ++k) {
    if (lines[k] && (parts == 0 || k % parts == part)) text += lines[k]->dump() + "\n";
  }
  write_file(file + ".tmp", text);
  std::error_code ec;
  fs::rename(file + ".tmp", file, ec);
  if (ec) throw Error(Problem{file, "", "", "", 0, "cannot be replaced: " + ec.message()});
}

JournalLines open_journals(const std::string& dir, const JournalKind& kind, const nlohmann::json& fingerprint,
                           std::size_t count, std::size_t part, std::size_t parts, const std::string& result,
                           const std::vector<std::string>& owned, bool overwrite,
                           const std::function<void(const nlohmann::json&)>& check) {
  std::error_code ec;
  JournalLines finished(count);
  if (parts > 0) {
    fs::create_directories(fs::path(dir) / "shards", ec);
    if (ec) throw Error(Problem{dir, "", "", "", 0, "cannot create shards/: " + ec.message()});
    finished = read_journal(journal_file(dir, kind, part, parts), kind, fingerprint, count, check);
  } else if (!overwrite && !journals_in(dir, kind).empty() && !fs::exists(fs::path(dir) / result, ec)) {
    finished = read_journals(dir, kind, fingerprint, count, check);
  } else {
    prepare_output_dir(dir, owned, overwrite);
  }
  rewrite_journal(journal_file(dir, kind, part, parts), kind, fingerprint, finished, part, parts);
  return finished;
}

SlurmPartsSubmission submit_parts(const std::string& dir, const std::string& name, const std::string& comment,
                                  const std::string& args, std::size_t count, const SlurmParts& slurm) {
  if (auto p = tasks_per_array_task_problem(slurm.per_job, "per job")) throw Error(std::move(*p));
  std::error_code ec;
  for (const char* sub : {"slurm", "shards"}) {
    fs::create_directories(fs::path(dir) / sub, ec);
    if (ec) throw Error(Problem{dir, "", "", "", 0, fmt::format("cannot create {}/: {}", sub, ec.message())});
  }
  const std::size_t chunks = (count + slurm.per_job - 1) / slurm.per_job;
  SlurmArrayJob job;
  job.comment = comment;
  job.name = "softankle-" + name;
  job.array = chunks > 1 ? fmt::format("0-{}", chunks - 1) : "0";
  if (slurm.max_parallel > 0) job.array += fmt::format("%{}", slurm.max_parallel);
  job.output = (fs::path(dir) / "slurm" / "%A_%a.out").string();
  job.partition = slurm.partition;
  // Array task I runs the tasks I, I + C, I + 2C, ...
  job.body = fmt::format("C={}\nexec {} {} --out {} --part \"$SLURM_ARRAY_TASK_ID/$C\" --jobs 1 --quiet\n", chunks,
                         shell_quote(slurm.softankle.empty() ? self_path() : slurm.softankle), args, shell_quote(dir));
  int number = 1;
  while (fs::exists(fs::path(dir) / "slurm" / fmt::format("{}-{}.sbatch", name, number), ec)) ++number;
  SlurmPartsSubmission out;
  out.script = (fs::path(dir) / "slurm" / fmt::format("{}-{}.sbatch", name, number)).string();
  out.job_id = submit_slurm_array(job, out.script, slurm.sbatch);
  out.array_tasks = chunks;
  return out;
}

JournalWriter::JournalWriter(std::string file) : file_(std::move(file)), out_(file_, std::ios::app) {
  if (!out_) throw Error(Problem{file_, "", "", "", 0, std::string("cannot be written: ") + std::strerror(errno)});
}

void JournalWriter::add(std::size_t k, nlohmann::json line) {
  line["k"] = k;
  out_ << line.dump() << '\n' << std::flush;
}

void JournalWriter::check() const {
  if (!out_) throw Error(Problem{file_, "", "", "", 0, "could not be written to the end (disk full?)"});
}

void remove_journals(const std::string& dir, const JournalKind& kind) {
  std::error_code ec;
  for (const auto& f : journals_in(dir, kind)) fs::remove(f, ec);
  const fs::path shards = fs::path(dir) / "shards";
  if (fs::is_directory(shards, ec) && fs::is_empty(shards, ec)) fs::remove(shards, ec);
}

}  // namespace softankle::experiment::detail
