// Logging out of the loop (src/runtime/log_ring.cpp): the ring's order and its drops when full, a producer and a
// consumer on two threads, a slow writer that never blocks the loop, a failing write that stops the robot, the CSV
// columns in their units and printf's digits, a log that survives kill -9, and the fault report of the cycles up to the
// vent with the detection's time.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <thread>

#include "runtime/runtime_test_support.hpp"
#include "softankle/runtime/log_ring.hpp"
#include "softankle/runtime/loop.hpp"
#include "softankle/runtime/sim_backend.hpp"

namespace softankle::runtime {
namespace {

namespace fs = std::filesystem;
using testing::FixedVoltageController;
using testing::RecordingBackend;

fs::path temp_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("softankle_log_ring_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

LogRecord rec(std::uint64_t k) {
  LogRecord r;
  r.cycle = k;
  r.t_s = static_cast<double>(k) * 1e-3;
  return r;
}

TEST(LogRing, FifoAndCapacityRoundedToAPowerOfTwo) {
  LogRing ring(100);
  EXPECT_EQ(ring.capacity(), 128u);
  for (std::uint64_t k = 0; k < 50; ++k) ASSERT_TRUE(ring.push(rec(k)));
  EXPECT_EQ(ring.size(), 50u);
  LogRecord out[64];
  ASSERT_EQ(ring.pop(out, 20), 20u);
  for (std::uint64_t k = 0; k < 20; ++k) EXPECT_EQ(out[k].cycle, k);
  ASSERT_EQ(ring.pop(out, 64), 30u);
  EXPECT_EQ(out[0].cycle, 20u);
  EXPECT_EQ(ring.pop(out, 64), 0u);
  EXPECT_EQ(ring.pushed(), 50u);
  EXPECT_EQ(ring.dropped(), 0u);
}

TEST(LogRing, FullRingDropsAndCountsWithoutBlocking) {
  LogRing ring(8);
  for (std::uint64_t k = 0; k < 8; ++k) ASSERT_TRUE(ring.push(rec(k)));
  for (std::uint64_t k = 8; k < 1008; ++k) EXPECT_FALSE(ring.push(rec(k)));  // returns at once, every time
  EXPECT_EQ(ring.dropped(), 1000u);
  EXPECT_EQ(ring.pushed(), 8u);
  LogRecord out[8];
  ASSERT_EQ(ring.pop(out, 8), 8u);
  EXPECT_EQ(out[7].cycle, 7u) << "the oldest are kept, the newest dropped";
  EXPECT_TRUE(ring.push(rec(2000)));
}

TEST(LogRing, ProducerAndConsumerOnTwoThreads) {
  LogRing ring(64);
  constexpr std::uint64_t kN = 200000;
  std::atomic<bool> done{false};
  std::uint64_t received = 0, last = 0, disorder = 0;
  std::thread consumer([&] {
    LogRecord buf[32];
    bool first = true;
    while (true) {
      const bool finished = done.load(std::memory_order_acquire);
      const std::size_t n = ring.pop(buf, 32);
      for (std::size_t i = 0; i < n; ++i) {
        if (!first && buf[i].cycle <= last) ++disorder;
        if (buf[i].t_s != static_cast<double>(buf[i].cycle) * 1e-3) ++disorder;  // torn record
        last = buf[i].cycle;
        first = false;
      }
      received += n;
      if (n == 0 && finished) break;
    }
  });
  for (std::uint64_t k = 0; k < kN; ++k) ring.push(rec(k));
  done.store(true, std::memory_order_release);
  consumer.join();
  EXPECT_EQ(disorder, 0u);
  EXPECT_EQ(received + ring.dropped(), kN);
  EXPECT_EQ(received, ring.pushed());
}

class SlowFile final : public RecordFile {
 public:
  bool write(const LogRecord* r, std::size_t n) override {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    for (std::size_t i = 0; i < n; ++i) cycles.push_back(r[i].cycle);
    return true;
  }
  bool flush() override { return true; }
  std::vector<std::uint64_t> cycles;
};

/// A file that takes `capacity` records, then fails every write (what a full disk does).
class FillingFile final : public RecordFile {
 public:
  explicit FillingFile(std::size_t capacity) : capacity_(capacity) {}
  bool write(const LogRecord*, std::size_t n) override {
    if (taken + n > capacity_) return false;
    taken += n;
    return true;
  }
  bool flush() override { return taken < capacity_; }
  std::string error() const override { return "cannot write log.csv: No space left on device"; }
  std::size_t taken = 0;

 private:
  std::size_t capacity_;
};

TEST(LogWriter, SlowWriterNeverBlocksTheRealTimeLoop) {
  RecordingBackend hw;
  FixedVoltageController ctrl(Vec3::Zero());
  LogRing ring(64);
  SlowFile file;
  LogWriterOptions wo;
  wo.poll_interval_s = 0.001;
  LogWriter writer(ring, file, wo);
  RingSink sink(ring);  // real time: never waits, drops when full
  SimulatedClock clock;  // as fast as the loop can go: far faster than 64 records per 20 ms
  LoopConfig cfg;
  cfg.duration_s = 5.0;
  Loop loop(cfg, clock, hw, ctrl, SupervisorConfig{}, nullptr, &sink);
  ASSERT_TRUE(loop.prepare(nullptr));
  writer.start();
  EXPECT_EQ(loop.run(), StopReason::kDuration);
  writer.stop();
  const std::uint64_t cycles = loop.stats().cycles;
  EXPECT_EQ(cycles, 5300u) << "every cycle ran";
  EXPECT_GT(ring.dropped(), 0u) << "the writer could not keep up";
  EXPECT_EQ(file.cycles.size() + ring.dropped(), cycles) << "each record either written or counted as dropped";
  EXPECT_EQ(writer.stats().written, file.cycles.size());
  EXPECT_EQ(writer.stats().sink_errors, 0u) << "dropping is not failing";
  for (std::size_t i = 1; i < file.cycles.size(); ++i) ASSERT_LT(file.cycles[i - 1], file.cycles[i]);
}

TEST(LogWriter, AFailingWriteStopsTheRobotAndSaysWhatWasLost) {
  const sim::RunSetup setup = testing::make_setup(5);
  SimulatedClock clock;
  SimBackend hw(setup, clock);
  testing::ActuatorPd ctrl(setup.nominal.geometry);
  LogRing ring(256);
  FillingFile file(3000);  // the disk fills up after 3 s of log
  LogWriter writer(ring, file);
  RingSink sink(ring, /*wait_when_full=*/true);
  LoopConfig cfg;
  cfg.duration_s = 20.0;
  cfg.after_fault_s = 0.5;
  cfg.geometry = setup.nominal.geometry;
  Loop loop(cfg, clock, hw, ctrl, SupervisorConfig(setup.nominal, model::RangeOfMotion{}), nullptr, &sink);
  ASSERT_TRUE(loop.prepare(nullptr));
  writer.start();
  EXPECT_EQ(loop.run(), StopReason::kFault) << "a session whose record fails must not go on";
  writer.stop();
  EXPECT_EQ(loop.stats().first_fault.rule, FaultCode::kRecordFailure);
  EXPECT_GE(loop.stats().first_fault.detect_t_s, 3.0);
  EXPECT_LT(loop.stats().first_fault.detect_t_s, 4.0) << "stopped within a second of the failure, not after 20 s";
  EXPECT_EQ(hw.state(), HardwareState::kFaulted);
  EXPECT_TRUE(ring.failed());
  EXPECT_GT(writer.stats().lost, 0u);
  EXPECT_EQ(writer.stats().written, file.taken);
  EXPECT_EQ(writer.stats().first_error, "cannot write log.csv: No space left on device");
}

TEST(LogCsv, ColumnsInTheirUnitsAndBack) {
  const fs::path dir = temp_dir("csv");
  const std::string path = (dir / "log.csv").string();
  LogRecord r = rec(3);
  r.q = {deg2rad(10.0), deg2rad(-5.0)};
  r.x = {0.012, -0.003, 0.0};
  r.p = {2.5e5, 1.0e5, 0.0};
  r.u = {1.25, 0.5, 0.0};
  r.hw_state = static_cast<std::uint8_t>(HardwareState::kFaulted);
  r.safety_state = static_cast<std::uint8_t>(SafetyState::kVented);
  r.vent = 1;
  const char name[] = "pressure, limit";  // a comma must not break the line
  std::copy(std::begin(name), std::end(name), r.fault.begin());
  LogRecord t = rec(4);
  t.has_truth = 1;
  t.q_true = {deg2rad(2.5), 0.0};
  t.tau_human = {1.5, -0.25};
  t.f_ext = 30.0;
  {
    CsvRecordFile file(path);
    ASSERT_TRUE(file.write(&r, 1));
    ASSERT_TRUE(file.write(&t, 1));
    ASSERT_TRUE(file.flush());
  }
  const CsvLog log = read_log_csv(path);
  ASSERT_EQ(log.rows.size(), 2u);
  EXPECT_EQ(log.incomplete_lines, 0u);
  const auto& row = log.rows[0];
  EXPECT_DOUBLE_EQ(row[static_cast<std::size_t>(log.column("cycle"))], 3.0);
  EXPECT_NEAR(row[static_cast<std::size_t>(log.column("theta_deg"))], 10.0, 1e-5);
  EXPECT_NEAR(row[static_cast<std::size_t>(log.column("phi_deg"))], -5.0, 1e-5);
  EXPECT_NEAR(row[static_cast<std::size_t>(log.column("x1_mm"))], 12.0, 1e-4);
  EXPECT_NEAR(row[static_cast<std::size_t>(log.column("p1_bar"))], 2.5, 1e-5);
  EXPECT_NEAR(row[static_cast<std::size_t>(log.column("u1_V"))], 1.25, 1e-5);
  EXPECT_EQ(log.text[0][static_cast<std::size_t>(log.column("hw_state"))], "faulted");
  EXPECT_EQ(log.text[0][static_cast<std::size_t>(log.column("safety_state"))], "vented");
  EXPECT_EQ(log.text[0][static_cast<std::size_t>(log.column("fault"))], "pressure  limit");
  EXPECT_EQ(log.text[0][static_cast<std::size_t>(log.column("theta_true_deg"))], "") << "no truth: empty cells";
  EXPECT_TRUE(std::isnan(row[static_cast<std::size_t>(log.column("f_ext_N"))]));
  EXPECT_NEAR(log.rows[1][static_cast<std::size_t>(log.column("theta_true_deg"))], 2.5, 1e-5);
  EXPECT_NEAR(log.rows[1][static_cast<std::size_t>(log.column("tau_human_phi_Nm"))], -0.25, 1e-12);
  EXPECT_NEAR(log.rows[1][static_cast<std::size_t>(log.column("f_ext_N"))], 30.0, 1e-12);
  EXPECT_EQ(log.column("no such column"), -1);
  fs::remove_all(dir);
}

TEST(LogCsv, FixedColumnsHavePrintfsDigits) {
  // The log's fixed-point columns are printed by integer arithmetic where that is exact and by std::to_chars near a
  // rounding tie: either way they must be printf's %.Nf, digit for digit.
  std::mt19937_64 rng(12345);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double scales[] = {1e-9, 1e-5, 1e-3, 0.1, 1.0, 30.0, 1e3, 1e5, 1e8};
  int checked = 0;
  for (int k = 0; k < 200000; ++k) {
    LogRecord r{};
    double v = u(rng) * scales[k % 9];
    if (k % 7 == 0) v = std::round(v * 1e5) / 1e5 + 0.5e-5;  // a decimal tie (as near as a double gets)
    if (k % 11 == 0) v = -0.0;
    r.u_ctrl[0] = v;                       // %.5f
    r.x[0] = v / 1e3;                      // %.4f of v (mm)
    r.t_s = std::abs(v);                   // %.6f
    const std::string line = log_csv_line(r);
    char want[64];
    std::snprintf(want, sizeof want, ",%.5f,", v);
    ASSERT_NE(line.find(want), std::string::npos) << "u = " << v << ": " << line.substr(0, 200);
    std::snprintf(want, sizeof want, "%.4f,", (v / 1e3) * 1e3);
    ASSERT_NE(line.find(want), std::string::npos) << "x = " << v;
    std::snprintf(want, sizeof want, "0,%.6f,", std::abs(v));
    ASSERT_EQ(line.rfind(want, 0), 0u) << "t = " << std::abs(v) << ": " << line.substr(0, 40);
    ++checked;
  }
  EXPECT_EQ(checked, 200000);
}

TEST(LogCsv, UnterminatedLastLineIsDroppedAndCounted) {
  const fs::path dir = temp_dir("cut");
  const std::string path = (dir / "log.csv").string();
  {
    std::ofstream f(path);
    f << log_csv_header() << "\n" << log_csv_line(rec(0)) << "\n" << log_csv_line(rec(1)).substr(0, 20);
  }
  const CsvLog log = read_log_csv(path);
  EXPECT_EQ(log.rows.size(), 1u);
  EXPECT_EQ(log.incomplete_lines, 1u);
  EXPECT_THROW(read_log_csv((dir / "missing.csv").string()), std::runtime_error);
  fs::remove_all(dir);
}

// A child runs the real-time loop on the simulated robot with the writer thread and is killed with SIGKILL; the
// log it leaves must be readable up to the last drained cycle.
TEST(LogWriter, KillDashNineLeavesAReadableLog) {
  const fs::path dir = temp_dir("kill");
  const std::string path = (dir / "log.csv").string();
  const sim::RunSetup setup = testing::make_setup(4);
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    MonotonicClock clock;
    SimBackend hw(setup, clock);
    testing::ActuatorPd ctrl(setup.nominal.geometry);
    LogRing ring(8192);
    CsvRecordFile file(path);
    LogWriter writer(ring, file);
    RingSink sink(ring);
    LoopConfig cfg;
    cfg.duration_s = 60.0;
    cfg.geometry = setup.nominal.geometry;
    SupervisorConfig sup(setup.nominal, model::RangeOfMotion{});
    sup.stall_s = 10.0;  // a loaded machine must not end the run before the kill
    sup.overrun_factor = 1e3;
    sup.comm_max_lost_cycles = 1000;
    Loop loop(cfg, clock, hw, ctrl, sup, nullptr, &sink);
    if (!loop.prepare(nullptr)) ::_exit(3);
    writer.start();
    loop.run();
    ::_exit(4);  // not reached: killed first
  }
  // Wait for a few hundred cycles on disk (bounded wait), then kill -9 in the middle of the run.
  std::size_t lines_seen = 0;
  for (int i = 0; i < 400 && lines_seen < 500; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
    std::ifstream f(path);
    lines_seen = 0;
    std::string l;
    while (std::getline(f, l)) ++lines_seen;
  }
  ASSERT_EQ(::kill(pid, SIGKILL), 0);
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFSIGNALED(status));
  EXPECT_EQ(WTERMSIG(status), SIGKILL);

  const CsvLog log = read_log_csv(path);
  const std::string header = log_csv_header();
  ASSERT_EQ(log.columns.size(), static_cast<std::size_t>(std::count(header.begin(), header.end(), ',') + 1));
  EXPECT_LE(log.incomplete_lines, 1u) << "at most a final line cut by the kill";
  ASSERT_GE(log.rows.size() + 1, lines_seen) << "everything seen before the kill is still there";
  ASSERT_GT(log.rows.size(), 100u);
  const auto ic = static_cast<std::size_t>(log.column("cycle"));
  const auto it = static_cast<std::size_t>(log.column("t_s"));
  for (std::size_t k = 0; k < log.rows.size(); ++k) {
    for (std::size_t c = 0; c + 1 < log.columns.size(); ++c) {
      if (c == static_cast<std::size_t>(log.column("hw_state")) ||
          c == static_cast<std::size_t>(log.column("safety_state"))) {
        continue;
      }
      ASSERT_TRUE(std::isfinite(log.rows[k][c])) << "row " << k << " column " << log.columns[c];
    }
    if (k > 0) {
      ASSERT_GT(log.rows[k][it], log.rows[k - 1][it]) << "monotone time, row " << k;
      ASSERT_GT(log.rows[k][ic], log.rows[k - 1][ic]);
    }
  }
  fs::remove_all(dir);
}

TEST(LogWriter, FaultReportHoldsTheCyclesToTheVentWithTheDetectionsTime) {
  const fs::path dir = temp_dir("fault");
  const sim::RunSetup setup = testing::make_setup();
  SimulatedClock clock;
  SimBackend hw(setup, clock);
  testing::ActuatorPd ctrl(setup.nominal.geometry);
  LogRing ring(8192);
  CsvRecordFile file((dir / "log.csv").string());
  LogWriterOptions wo;
  wo.fault_dir = dir.string();
  wo.fault_history = 2000;
  LogWriter writer(ring, file, wo);
  RingSink sink(ring, true);
  LoopConfig cfg;
  cfg.after_fault_s = 0.2;
  cfg.geometry = setup.nominal.geometry;
  Loop loop(cfg, clock, hw, ctrl, SupervisorConfig(setup.nominal, model::RangeOfMotion{}), nullptr, &sink);
  class EstopAt final : public LoopScript {
   public:
    void on_cycle(double t, Loop& l) noexcept override { l.set_estop(t >= 3.0 - 1e-9); }
  } script;
  loop.set_script(&script);
  ASSERT_TRUE(loop.prepare(nullptr));
  writer.start();
  EXPECT_EQ(loop.run(), StopReason::kFault);
  writer.stop();
  ASSERT_EQ(writer.stats().fault_reports, 1u);
  ASSERT_EQ(writer.fault_reports().size(), 1u);
  EXPECT_EQ(writer.fault_reports()[0], (dir / "fault_report.json").string());
  const std::uint64_t vent_cycle = static_cast<std::uint64_t>(std::llround(loop.stats().first_fault.vented_t_s * 1e3));

  const CsvLog rep = read_log_csv((dir / "fault_report.csv").string());
  ASSERT_EQ(rep.rows.size(), 2000u);
  const auto ic = static_cast<std::size_t>(rep.column("cycle"));
  EXPECT_DOUBLE_EQ(rep.rows.back()[ic], static_cast<double>(vent_cycle)) << "ends at the cycle that latched";
  EXPECT_DOUBLE_EQ(rep.rows.front()[ic], static_cast<double>(vent_cycle - 1999));
  EXPECT_EQ(rep.text.back()[static_cast<std::size_t>(rep.column("safety_state"))], "vented");
  EXPECT_EQ(rep.text.front()[static_cast<std::size_t>(rep.column("safety_state"))], "ok");

  std::ifstream jf(dir / "fault_report.json");
  const nlohmann::json j = nlohmann::json::parse(jf);
  EXPECT_EQ(j["fault"], "estop estop=1 limit=0");
  EXPECT_EQ(j["rule"], "estop");
  EXPECT_EQ(j["detected_cycle"], 3000) << "the detection, not the vent";
  EXPECT_NEAR(j["detected_t_s"].get<double>(), 3.0, 1e-9);
  EXPECT_EQ(j["vented_cycle"], vent_cycle);
  EXPECT_NEAR(j["vented_t_s"].get<double>(), 3.25, 1.5e-3) << "after the supervisor's 0.25-s ramp-down";
  EXPECT_EQ(j["cycles_in_report"], 2000);
  EXPECT_EQ(j["cycles_missing_in_window"], 0);
  EXPECT_EQ(j["hardware_state"], "faulted");

  const CsvLog log = read_log_csv((dir / "log.csv").string());
  EXPECT_EQ(log.rows.size(), loop.stats().cycles) << "the whole run is in the log as well";
  fs::remove_all(dir);
}

}  // namespace
}  // namespace softankle::runtime
