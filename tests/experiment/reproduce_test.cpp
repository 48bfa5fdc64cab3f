// The paper's experiments as one call: the protocols (against the shipped scenario files), the disturbance's
// geometry, option checks, the thread pool, and a shortened reproduction whose report and summary must exist, parse,
// hold only finite figures and show the physics (the observer follows the subject's torque; a subject makes BS-SMC's
// errors grow). No test here encodes a figure of the paper that is withheld.
#include "softankle/experiment/reproduce.hpp"

#include "softankle/config/loader.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <sys/wait.h>
#include <unistd.h>

#include "softankle/core/error.hpp"
#include "softankle/experiment/report.hpp"
#include "softankle/model/kinematics.hpp"

using namespace softankle;
using namespace softankle::experiment;
namespace fs = std::filesystem;

namespace {

std::string scenario_file(const std::string& name) {
  return (fs::path(SOFTANKLE_SOURCE_DIR) / "scenarios" / (name + ".yaml")).string();
}

std::string read_text(const std::string& path) {
  std::ifstream f(path);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

fs::path temp_dir(const std::string& name) {
  // Per process: ctest runs each test in its own process, several at once (-j), and they must not share a directory.
  const fs::path d = fs::temp_directory_path() /
                     ("softankle-reproduce-test-" + name + "-" + std::to_string(static_cast<long>(::getpid())));
  fs::remove_all(d);
  return d;
}

/// A copy of the shipped scenario files in `dir`, with the step shortened to `step_time_s` + 5 s and the
/// resistance test to `cycles` phases: none, then 30 N for 2 s (phase iii), then the rest.
void shortened_scenarios(const fs::path& dir, double step_time_s, std::size_t cycles) {
  fs::create_directories(dir);
  for (const auto& e : fs::directory_iterator(fs::path(SOFTANKLE_SOURCE_DIR) / "scenarios")) {
    fs::copy_file(e.path(), dir / e.path().filename(), fs::copy_options::overwrite_existing);
  }
  std::string step = read_text((dir / "step.yaml").string());
  auto replace = [](std::string* t, const std::string& from, const std::string& to) {
    const auto at = t->find(from);
    ASSERT_NE(at, std::string::npos) << from;
    t->replace(at, from.size(), to);
  };
  replace(&step, "duration_s: 20", "duration_s: " + std::to_string(step_time_s + 5.0));
  replace(&step, "step_time_s: 10.0", "step_time_s: " + std::to_string(step_time_s));
  replace(&step, "evaluate_from_s: 10.0", "evaluate_from_s: " + std::to_string(step_time_s));
  std::ofstream(dir / "step.yaml") << step;
  std::string dist = read_text((dir / "disturbance.yaml").string());
  replace(&dist, "    - {force_n: 10.0, duration_s: 2.0}    # phase ii\n", "");
  const std::vector<std::string> phases = {"    - {force_n: 0.0}", "    - {force_n: 30.0, duration_s: 2.0}",
                                           "    - {force_n: 30.0, duration_s: 3.0}"};
  for (std::size_t k = cycles; k < phases.size(); ++k) replace(&dist, phases[k], "");
  replace(&dist, "duration_s: 42", "duration_s: " + std::to_string(2.0 + 10.0 * static_cast<double>(cycles)));
  std::ofstream(dir / "disturbance.yaml") << dist;
}

void expect_finite(const nlohmann::json& j, const std::string& path, int* numbers) {
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it) expect_finite(it.value(), path + "/" + it.key(), numbers);
  } else if (j.is_array()) {
    for (std::size_t k = 0; k < j.size(); ++k) expect_finite(j[k], path + "/" + std::to_string(k), numbers);
  } else if (j.is_number()) {
    ++*numbers;
    EXPECT_TRUE(std::isfinite(j.get<double>())) << path;
  } else if (j.is_null()) {
    EXPECT_TRUE(path.find("/changes/") != std::string::npos || path.find("/supervisor/") != std::string::npos)
        << "null at " << path;
  }
}

double mean_abs_angle_error(const nlohmann::json& m) {
  return 0.5 * (m["angle_ae_deg"][0].get<double>() + m["angle_ae_deg"][1].get<double>());
}

}  // namespace

TEST(Reproduce, TheExperimentsAreTheShippedScenarioFiles) {
  const ExperimentScenarios s = load_experiment_scenarios("", {1, 2, 3, 4, 5}, {});
  EXPECT_EQ(s.step.file, scenario_file("step"));
  EXPECT_EQ(s.of(Experiment::kSineSubject, 3).file, scenario_file("sine-subject-3"));
  EXPECT_EQ(s.of(Experiment::kSineSubject, 3).subject_id, 3);
  EXPECT_EQ(s.disturbance.file, scenario_file("disturbance"));
  // The protocol is what they hold: the paper's.
  const Protocol p = protocol_of(s, Protocol{});
  EXPECT_EQ(p.seed, 1u);
  EXPECT_DOUBLE_EQ(p.frequency_hz, 0.1);
  EXPECT_DOUBLE_EQ(p.amplitude_deg, 10.0);
  EXPECT_DOUBLE_EQ(p.approach_s, 2.0);
  EXPECT_EQ(p.periods, 4);
  EXPECT_DOUBLE_EQ(p.step_time_s, 10.0);
  EXPECT_DOUBLE_EQ(p.step_after_s, 10.0);
  EXPECT_NEAR(p.step_target_deg[0], 10.0, 1e-12);
  ASSERT_EQ(p.phases.size(), 4u);
  EXPECT_DOUBLE_EQ(p.phases[3].force_n, 30.0);
  EXPECT_DOUBLE_EQ(p.phases[3].duration_s, 3.0);
  EXPECT_EQ(step_duration_s(p), 20.0);
  EXPECT_EQ(sine_duration_s(p), s.sine_no_subject.duration_s);
  EXPECT_EQ(disturbance_duration_s(p), s.disturbance.duration_s);
  EXPECT_THROW(s.of(Experiment::kSineSubject, 6), Error);
}

TEST(Reproduce, TheFlagsOverrideOnlyWhatTheyChange) {
  ProtocolOverrides o;
  o.frequency_hz = 0.25;
  o.periods = 3;
  o.seed = 7;
  const ExperimentScenarios s = load_experiment_scenarios("", {2}, o);
  EXPECT_EQ(s.sine_no_subject.seed, 7u);
  EXPECT_DOUBLE_EQ(s.sine_no_subject.trajectory->frequency_hz(), 0.25);
  EXPECT_DOUBLE_EQ(s.sine_no_subject.duration_s, 2.0 + 3 * 4.0) << "3 periods of 4 s after the approach";
  EXPECT_DOUBLE_EQ(s.of(Experiment::kSineSubject, 2).duration_s, 2.0 + 3 * 4.0);
  EXPECT_DOUBLE_EQ(s.disturbance.duration_s, 2.0 + 4 * 4.0) << "the resistance test: one cycle per phase";
  EXPECT_EQ(s.step.duration_s, 20.0) << "the step has no frequency";
  EXPECT_EQ(s.step.seed, 7u);
  EXPECT_FALSE(s.sine_subject[0].has_value()) << "only the subjects asked for";
  // Without flags the files are taken as they are.
  const ExperimentScenarios plain = load_experiment_scenarios("", {1}, {});
  EXPECT_EQ(plain.sine_no_subject.duration_s, 42.0);
  // An override the experiments cannot take is refused before anything runs, naming the key.
  ProtocolOverrides fast;
  fast.frequency_hz = 0.5;  // phase ii's 2 s would last a whole 2-s cycle
  try {
    load_experiment_scenarios("", {}, fast);
    ADD_FAILURE() << "accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("resistance_cycles.phases[1].duration_s = 2: expected shorter than one cycle"),
              std::string::npos)
        << e.what();
  }
  ProtocolOverrides nan;
  nan.frequency_hz = std::nan("");
  EXPECT_THROW(load_experiment_scenarios("", {}, nan), Error);
}

TEST(Reproduce, AScenarioFileThatIsNotItsExperimentIsRefused) {
  const fs::path dir = temp_dir("wrong-files");
  shortened_scenarios(dir, 2.0, 2);
  fs::copy_file(dir / "sine-subject-2.yaml", dir / "sine-subject-1.yaml", fs::copy_options::overwrite_existing);
  try {
    load_experiment_scenarios(dir.string(), {1}, {});
    ADD_FAILURE() << "accepted subject 2's file as subject 1's";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("subject.id = 2"), std::string::npos) << e.what();
  }
  fs::copy_file(dir / "sine-no-subject.yaml", dir / "step.yaml", fs::copy_options::overwrite_existing);
  EXPECT_THROW(load_experiment_scenarios(dir.string(), {}, {}), Error);
  fs::remove_all(dir);
}

TEST(Reproduce, ResistanceStartsAtTheCrestAndHoldsTheToeBack) {
  const ExperimentScenarios s = load_experiment_scenarios("", {}, {});
  const sim::RunSetup setup = config::prepare_run(s.disturbance);
  const sim::Scenario& sc = setup.scenario;
  const control::Trajectory tr =
      control::make_trajectory(*sc.trajectory, sc.initial_pose_rad, sc.duration_s, model::RangeOfMotion{});
  ASSERT_EQ(sc.resistance.size(), 3u);  // phase i has none
  const double forces[] = {10.0, 30.0, 30.0}, durations[] = {2.0, 2.0, 3.0};
  for (std::size_t k = 0; k < sc.resistance.size(); ++k) {
    const auto& w = sc.resistance[k];
    SCOPED_TRACE(k);
    EXPECT_NEAR(w.start_s, 2.0 + 10.0 * static_cast<double>(k + 1), 1e-9);
    EXPECT_NEAR(w.duration_s, durations[k], 1e-12);
    EXPECT_NEAR(w.force_n.norm(), forces[k], 1e-12);
    EXPECT_NEAR(std::abs(w.force_n[2]), forces[k], 1e-12);  // along Z
    EXPECT_TRUE(w.point_m.isApprox(Vec3(0.12, 0.0, 0.0)));
    // At the onset phi_d is at its crest (+A), at rest.
    const control::Reference r0 = tr.evaluate(w.start_s);
    EXPECT_NEAR(rad2deg(r0.q[1]), 10.0, 1e-6);
    EXPECT_NEAR(r0.qd[1], 0.0, 1e-6);
    // Throughout the window the force opposes the toe's desired velocity (power of the force <= 0).
    for (double t = w.start_s + 0.05; t < w.start_s + w.duration_s; t += 0.05) {
      const control::Reference r = tr.evaluate(t);
      const double h = 1e-4;
      const Vec3 toe1 = model::rotation(tr.evaluate(t + h).q) * w.point_m;
      const Vec3 toe0 = model::rotation(tr.evaluate(t - h).q) * w.point_m;
      const Vec3 v = (toe1 - toe0) / (2 * h);
      EXPECT_LT(w.force_n.dot(v), 0.0) << "t = " << t << " phi_d = " << rad2deg(r.q[1]);
    }
  }
}

TEST(Reproduce, FrequencyListsParseOrSayWhy) {
  const auto f = parse_frequency_list("0.05:0.5:10");
  ASSERT_EQ(f.size(), 10u);
  EXPECT_DOUBLE_EQ(f.front(), 0.05);
  EXPECT_NEAR(f.back(), 0.5, 1e-12);
  EXPECT_NEAR(f[1] - f[0], 0.05, 1e-12);
  EXPECT_EQ(parse_frequency_list("0.3,0.1"), (std::vector<double>{0.1, 0.3}));
  for (const char* bad : {"0.5:0.05:10", "0.05:0.5", "0:0.5:10", "0.05:0.5:1", "abc", "0.1,x", "0.05:0.5:3.5"}) {
    EXPECT_THROW(parse_frequency_list(bad), Error) << bad;
  }
}

TEST(Reproduce, OptionsAreChecked) {
  ReproduceOptions o;
  EXPECT_NO_THROW(validate(o));
  auto bad = [&](auto change) {
    ReproduceOptions x;
    change(x);
    return x;
  };
  EXPECT_THROW(validate(bad([](ReproduceOptions& x) { x.subjects = {1, 7}; })), Error);
  EXPECT_THROW(validate(bad([](ReproduceOptions& x) { x.subjects = {2, 2}; })), Error);
  EXPECT_THROW(validate(bad([](ReproduceOptions& x) { x.controllers = {}; })), Error);
  EXPECT_THROW(validate(bad([](ReproduceOptions& x) { x.controllers = {"bs-smc", "bs-smc"}; })), Error);
  EXPECT_THROW(validate(bad([](ReproduceOptions& x) { x.overrides.frequency_hz = 0.0; })), Error);
  EXPECT_THROW(validate(bad([](ReproduceOptions& x) { x.overrides.frequency_hz = std::nan(""); })), Error);
  EXPECT_THROW(validate(bad([](ReproduceOptions& x) { x.overrides.periods = 0; })), Error);
  EXPECT_THROW(validate(bad([](ReproduceOptions& x) { x.analysis.recovery_band_mm = std::nan(""); })), Error);
}

TEST(Reproduce, ParallelForRunsEveryIndexOnceAndRethrowsTheLowestFailure) {
  std::vector<std::atomic<int>> hits(100);
  parallel_for(hits.size(), 3, [&](std::size_t i) { hits[i].fetch_add(1); });
  for (const auto& h : hits) EXPECT_EQ(h.load(), 1);
  try {
    parallel_for(10, 1, [](std::size_t i) {
      if (i == 4 || i == 7) throw std::runtime_error("index " + std::to_string(i));
    });
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "index 4");
  }
}

// One shortened reproduction (2 evaluated periods, 2 subjects, a 7-s step, two resistance phases): what CI runs of
// `softankle reproduce`. One test, so that one process runs it once (each test is its own process under ctest).
TEST(Reproduce, ShortenedReproductionWritesItsFilesAndHoldsThePhysics) {
  ReproduceOptions o;
  o.out_dir = temp_dir("short").string();
  o.subjects = {1, 3};
  o.overrides.periods = 2;
  o.scenario_dir = temp_dir("short-scenarios").string();
  shortened_scenarios(o.scenario_dir, 2.0, 2);  // a 7-s step, two resistance phases (none, then 30 N for 2 s)
  o.json_path = (fs::path(o.out_dir) / "copy.json").string();
  o.jobs = 2;
  std::size_t progress_calls = 0, progress_total = 0;
  const ReproduceResult result = reproduce(o, config::default_controller_maker(),
                                           [&](std::size_t done, std::size_t total, const std::string&) {
                                             ++progress_calls;
                                             EXPECT_EQ(done, progress_calls);
                                             progress_total = total;
                                           });
  const nlohmann::json summary = nlohmann::json::parse(read_text(result.summary_path));
  {
    SCOPED_TRACE("files");
    const ReproduceResult& r = result;
    const std::size_t runs = 2 * (1 + 1 + 2 + 1);
    EXPECT_EQ(r.runs.size(), runs);
    EXPECT_EQ(progress_calls, runs);
    EXPECT_EQ(progress_total, runs);
    ASSERT_TRUE(fs::exists(r.report_path));
    ASSERT_TRUE(fs::exists(r.summary_path));
    EXPECT_EQ(read_text(r.summary_path), read_text(o.json_path));
    const std::string report_text = read_text(r.report_path);
    for (const auto& run : r.runs) {
      // Every run goes through the supervisor. BS-SMC's all run to the end; where the supervisor stopped one (ABS-SMC
      // letting go of a held 30 N swings the platform past the speed limit), the report and the summary say so.
      if (run.controller == "bs-smc") {
        EXPECT_TRUE(run.completed) << run.name << ": " << run.supervisor.text;
      }
      if (!run.completed) {
        EXPECT_TRUE(run.supervisor.stopped());
        EXPECT_NE(report_text.find("| " + run.name + " † | " + run.controller), std::string::npos) << run.name;
        EXPECT_NE(report_text.find("**stopped the run** at"), std::string::npos);
        EXPECT_TRUE(std::any_of(r.warnings.begin(), r.warnings.end(), [&](const std::string& w) {
          return w.find(run.name + " with " + run.controller + ": the supervisor stopped the run") == 0;
        }));
      }
      ASSERT_FALSE(run.log_path.empty());
      const fs::path log = fs::path(o.out_dir) / run.log_path;
      ASSERT_TRUE(fs::exists(log)) << log;
      EXPECT_GT(fs::file_size(log), 10000u);
    }
    const std::string report = read_text(r.report_path);
    for (const char* heading : {"Step response", "Table 1.", "Table 2.", "Table 4.", "Table 5.", "Table 6.",
                                "Table 7", "withheld", "prediction of the simulated robot", "BS-SMC (paper)",
                                "ABS-SMC (simulated)"}) {
      EXPECT_NE(report.find(heading), std::string::npos) << heading;
    }
    const bool gnuplot_missing = std::any_of(r.warnings.begin(), r.warnings.end(), [](const std::string& w) {
      return w.find("not installed") != std::string::npos;
    });
    if (gnuplot_missing) {
      EXPECT_TRUE(r.figure_files.empty());
      EXPECT_NE(report.find("figures skipped"), std::string::npos);
    } else {
      EXPECT_EQ(r.figure_files.size(), 7u);
      for (const auto& f : r.figure_files) {
        const std::string png = read_text((fs::path(o.out_dir) / f).string());
        ASSERT_GT(png.size(), 1000u) << f;
        EXPECT_EQ(png.substr(1, 3), "PNG") << f;
        EXPECT_NE(report.find("](" + f + ")"), std::string::npos) << f;
      }
    }
  }
  {
    SCOPED_TRACE("summary");
    const nlohmann::json& j = summary;
    int numbers = 0;
    expect_finite(j, "", &numbers);
    EXPECT_GT(numbers, 200);
    for (const char* c : {"bs-smc", "abs-smc"}) {
      SCOPED_TRACE(c);
      for (const char* k : {"actuator_me_mm", "actuator_ae_mm"}) EXPECT_EQ(j["sine_no_subject"][c][k].size(), 3u);
      for (const char* k : {"angle_me_deg", "angle_ae_deg", "angle_rmsd_deg"}) {
        EXPECT_EQ(j["sine_no_subject"][c][k].size(), 2u);
      }
      ASSERT_EQ(j["sine_subjects"].size(), 2u);
      EXPECT_EQ(j["sine_subjects"][1]["subject"], 3);
      EXPECT_EQ(j["sine_subjects"][1][c]["angle_me_deg"].size(), 2u);
      for (const char* k : {"delay_s", "response_time_s", "overshoot_mm", "steady_max_error_mm"}) {
        EXPECT_EQ(j["step"][c][k].size(), 3u) << k;
      }
      ASSERT_EQ(j["disturbance"][c]["phases"].size(), 2u);
      EXPECT_TRUE(j["disturbance"][c]["phases"][1].contains("max_error_mm"));
      EXPECT_TRUE(j["disturbance"][c]["phases"][1].contains("recovery_time_s"));
      for (const char* part : {"no_subject", "with_subject"}) {
        for (const char* k : {"me_pct", "ae_pct", "rmsd_deg"}) {
          EXPECT_TRUE(j["table7"][c][part].contains(k)) << part << k;
        }
      }
      // Table 7 "with subject" is the worst subject and axis over the 20-degree range; "no subject" likewise.
      double worst = 0.0;
      for (const auto& e : j["sine_subjects"]) {
        for (int a = 0; a < 2; ++a) worst = std::max(worst, e[c]["angle_me_deg"][a].get<double>());
      }
      EXPECT_NEAR(j["table7"][c]["with_subject"]["me_pct"].get<double>(), 100.0 * worst / 20.0, 1e-3);
      const auto& none = j["sine_no_subject"][c]["angle_rmsd_deg"];
      EXPECT_NEAR(j["table7"][c]["no_subject"]["rmsd_deg"].get<double>(),
                  std::max(none[0].get<double>(), none[1].get<double>()), 1e-12);
    }
    EXPECT_EQ(j["config"]["seed"], 1);
    EXPECT_DOUBLE_EQ(j["config"]["frequency_hz"].get<double>(), 0.1);
    EXPECT_DOUBLE_EQ(j["config"]["durations_s"]["sine"].get<double>(), 22.0);
    EXPECT_TRUE(j["config"].contains("version"));
  }
  {
    SCOPED_TRACE("observer");
    // tau_d_hat estimates the whole disturbance: the subject's torque plus the robot's own (pulley and joint friction,
    // the true-vs-nominal model error), which leads the motion. So (1) the raw estimate follows the subject's torque
    // in sign and shape, and (2) the estimate with the subject minus the estimate without one, on the same trajectory
    // (the robot's own part cancels), is the subject's torque itself: the same sinusoid, phase and size.
    const RunRecord* none = result.find(Experiment::kSineNoSubject, "abs-smc", 0);
    ASSERT_NE(none, nullptr);
    for (int s : o.subjects) {
      const RunRecord* with = result.find(Experiment::kSineSubject, "abs-smc", s);
      ASSERT_NE(with, nullptr);
      SCOPED_TRACE("subject " + std::to_string(s));
      const Series& a = with->series;
      const Series& b = none->series;
      ASSERT_EQ(a.t_s.size(), b.t_s.size());
      for (std::size_t j = 0; j < 2; ++j) {
        SCOPED_TRACE(j == 0 ? "theta" : "phi");
        std::vector<double> t, est, own, human;
        for (std::size_t k = 0; k < a.t_s.size(); ++k) {
          if (a.t_s[k] < result.protocol.approach_s) continue;
          t.push_back(a.t_s[k] - result.protocol.approach_s);
          est.push_back(a.tau_d_hat_nm[j][k]);
          own.push_back(a.tau_d_hat_nm[j][k] - b.tau_d_hat_nm[j][k]);
          human.push_back(a.human_torque_nm[j][k]);
        }
        EXPECT_GT(peak_to_peak(human), 0.5);  // the relaxed subject resists the motion [N m]
        // (1) sign and shape of the raw estimate
        EXPECT_GT(correlation(human, est), 0.7);
        EXPECT_GT(regression_gain(human, est), 0.3);
        // (2) the subject's share of the estimate
        EXPECT_GT(correlation(human, own), 0.9);
        const double gain = regression_gain(human, own);
        EXPECT_GT(gain, 0.7);
        EXPECT_LT(gain, 1.6);  // the foot's own inertia and weight come on top of its torque
        const SineFit fh = fit_sine(t, human, result.protocol.frequency_hz);
        const SineFit fo = fit_sine(t, own, result.protocol.frequency_hz);
        double dphase = rad2deg(fo.phase_rad - fh.phase_rad);
        while (dphase > 180.0) dphase -= 360.0;
        while (dphase <= -180.0) dphase += 360.0;
        EXPECT_LT(std::abs(dphase), 20.0);
        EXPECT_NEAR(with->observer_correlation[j], correlation(est, human), 0.1);  // the record's own figure
      }
    }
    // A controller without an observer reports none.
    const RunRecord* bs = result.find(Experiment::kSineSubject, "bs-smc", o.subjects.front());
    ASSERT_NE(bs, nullptr);
    EXPECT_EQ(peak_to_peak(bs->series.tau_d_hat_nm[1]), 0.0);
  }
  {
    SCOPED_TRACE("growth");
    const nlohmann::json& j = summary;
    const auto& none = j["sine_no_subject"]["bs-smc"];
    const double me_none = std::max(none["angle_me_deg"][0].get<double>(), none["angle_me_deg"][1].get<double>());
    // The comparison needs a baseline that tracks the robot alone: ME below half the amplitude.
    EXPECT_LT(me_none, 5.0) << "BS-SMC does not track the robot alone";
    const double ae_none = mean_abs_angle_error(none);
    for (const auto& e : j["sine_subjects"]) {
      EXPECT_GT(mean_abs_angle_error(e["bs-smc"]), ae_none) << "subject " << e["subject"];
    }
    // And a resistance at the toe raises the error above that of the phase without one.
    for (const auto& run : result.runs) {
      if (!run.phases.empty()) {
        EXPECT_GT(run.phases[1].metrics.max_error, run.phases[0].metrics.max_error) << run.controller;
      }
    }
  }
  fs::remove_all(o.out_dir);
}

TEST(Reproduce, ResultDoesNotDependOnTheNumberOfThreads) {
  ReproduceOptions o;
  o.experiments = {Experiment::kSineNoSubject, Experiment::kSineSubject};
  o.subjects = {2};
  o.overrides.periods = 1;
  o.write_logs = false;
  o.figures = false;
  o.out_dir = temp_dir("jobs1").string();
  o.jobs = 1;
  const ReproduceResult one = reproduce(o, config::default_controller_maker());
  o.out_dir = temp_dir("jobs3").string();
  o.jobs = 3;
  const ReproduceResult three = reproduce(o, config::default_controller_maker());
  const std::string a = read_text(one.summary_path), b = read_text(three.summary_path);
  EXPECT_FALSE(a.empty());
  EXPECT_EQ(a, b);
  fs::remove_all(fs::path(one.summary_path).parent_path());
  fs::remove_all(fs::path(three.summary_path).parent_path());
}

TEST(Reproduce, AFailingRunNamesItself) {
  ReproduceOptions o;
  o.experiments = {Experiment::kSineNoSubject};
  o.controllers = {"bs-smc"};
  o.overrides.periods = 1;
  o.figures = false;
  o.write_logs = false;
  o.out_dir = temp_dir("fail").string();
  const runtime::ControllerMaker broken = [](const std::string& n, const std::string&, const sim::RunSetup&)
      -> std::unique_ptr<control::Controller> { throw std::runtime_error("no controller " + n); };
  try {
    reproduce(o, broken);
    FAIL() << "no exception";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("sine-no-subject with bs-smc"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("no controller bs-smc"), std::string::npos) << e.what();
  }
  fs::remove_all(o.out_dir);
}

namespace {
struct CliResult {
  int code;
  std::string out;
};
CliResult cli(const std::string& args) {
  const std::string cmd = std::string(SOFTANKLE_CLI) + " " + args + " 2>&1";
  std::FILE* p = ::popen(cmd.c_str(), "r");
  std::string out;
  char buf[4096];
  while (std::fgets(buf, sizeof buf, p) != nullptr) out += buf;
  const int st = ::pclose(p);
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, out};
}
}  // namespace

TEST(ReproduceCli, RunsAndSaysWhereTheReportIs) {
  if (std::string(SOFTANKLE_CLI).empty()) GTEST_SKIP() << "built without the command line";
  const fs::path dir = temp_dir("cli");
  const fs::path json = dir.string() + "-copy.json";
  const CliResult r = cli("reproduce --experiments sine-no-subject --controllers bs-smc --periods 1 --no-figures "
                          "--no-logs --quiet --out " + dir.string() + " --json " + json.string());
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("report:  " + (dir / "report.md").string()), std::string::npos) << r.out;
  const auto j = nlohmann::json::parse(read_text(json.string()));
  EXPECT_EQ(j["sine_no_subject"]["bs-smc"]["angle_me_deg"].size(), 2u);
  EXPECT_FALSE(j.contains("step"));
  fs::remove_all(dir);
  fs::remove(json);
}

TEST(ReproduceCli, BadArgumentsExitWithTwoAndOneMessage) {
  if (std::string(SOFTANKLE_CLI).empty()) GTEST_SKIP() << "built without the command line";
  for (const char* args : {"reproduce --controllers nope", "reproduce --subjects 0", "reproduce --experiments walk",
                           "reproduce --sweep-frequency 0.5:0.1:3", "reproduce --frequency-hz 0.5",
                           "sweep --frequencies x"}) {
    const CliResult r = cli(std::string(args) + " --out " + (fs::temp_directory_path() / "softankle-bad").string());
    EXPECT_EQ(r.code, 2) << args << ": " << r.out;
    EXPECT_NE(r.out.find("error: "), std::string::npos) << args << ": " << r.out;
  }
}
