#pragma once
// `reproduce --uncertainty`'s runs over a calibrated sample as tasks of a journal (journal.hpp): task k is robot
// k / seeds of the sample with its seed k % seeds, its figures one line of DIR/uncertainty.jsonl (or of an array
// task's DIR/shards/uncertainty-I.jsonl). Private to the experiment layer: reproduce() opens the journal before its
// own runs (so that another reproduction's journal fails at once), then runs the tasks left.
#include <string>
#include <vector>

#include "journal.hpp"
#include "softankle/experiment/calibrate.hpp"

namespace softankle::experiment::detail {

extern const JournalKind kUncertaintyJournal;
/// What reproduce writes in its DIR (--overwrite removes them, and nothing else).
extern const std::vector<std::string> kReproduceFiles;

/// Prepares options.out_dir (open_journals: new, empty, --overwrite, or an unfinished reproduction over the same
/// sample and options; a part's shard) and returns the tasks already finished.
JournalLines open_uncertainty(const ReproduceOptions& options, const CalibrationSample& sample);

/// The experiments of `options` over every robot of the sample x options.uncertainty_seeds seeds (seed k of a
/// robot: its own + 1000 k), in parallel on options.jobs threads, the tasks of `finished` taken as they are and each
/// task run appended to the journal; each controller's Table 7 and every figure the paper publishes for BS-SMC
/// (compare_to_paper) as intervals. A part (options.uncertainty_parts > 0) runs its own tasks only and gives no
/// interval.
UncertaintyResult run_uncertainty(const ReproduceOptions& options, const CalibrationSample& sample,
                                  const JournalLines& finished, const runtime::ControllerMaker& maker,
                                  const ReproduceProgress& progress = {});

}  // namespace softankle::experiment::detail
