#include "softankle/experiment/run.hpp"

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <thread>

#include "softankle/config/loader.hpp"
#include "softankle/core/error.hpp"
#include "softankle/experiment/output.hpp"
#include "softankle/runtime/sim_backend.hpp"
#include "softankle/runtime/udp_backend.hpp"
#include "json.hpp"

namespace softankle::experiment {

using runtime::CsvRecordFile;
using runtime::LiveStatus;
using runtime::LogRing;
using runtime::LogWriter;
using runtime::LogWriterOptions;
using runtime::RealtimeSetup;
using runtime::RingSink;

// ---- backends ---------------------------------------------------------------------------------------------------

std::string backend_scheme(const std::string& spec) {
  if (spec == "sim") return "sim";
  const auto p = spec.find("://");
  if (p == std::string::npos || p == 0) return "";
  return spec.substr(0, p);
}

BackendMakers default_backends() {
  BackendMakers m;
  m["sim"] = [](const std::string&, const sim::RunSetup& setup, runtime::Clock& clock,
                const control::Trajectory* trajectory) -> std::unique_ptr<HardwareInterface> {
    runtime::SimBackendOptions options;
    options.patient_path = trajectory;  // the simulated patient's own effort follows the run's trajectory
    return std::make_unique<runtime::SimBackend>(setup, clock, options);
  };
  m["udp"] = [](const std::string& spec, const sim::RunSetup& setup, runtime::Clock&,
                const control::Trajectory*) -> std::unique_ptr<HardwareInterface> {
    return runtime::make_udp_backend(spec, setup.truth.integrator.control_period_s);
  };
  return m;
}

// ---- the comm watchdog ------------------------------------------------------------------------------------------

int comm_watchdog_periods(double ms, double period_s) {
  if (ms == 0.0) return -1;
  if (!(2.0 <= ms && ms <= 20.0)) {
    throw Error(Problem{"", "--comm-timeout-ms", fmt::format("{}", ms), "2 to 20 ms (docs/safety.md)"});
  }
  const int n = static_cast<int>(std::floor(ms * 1e-3 / period_s + 1e-9));
  if (n < 1) {
    throw Error(Problem{"", "--comm-timeout-ms", fmt::format("{}", ms),
                        fmt::format("at least one control period ({} ms)", period_s * 1e3)});
  }
  return n;
}

// ---- the run ----------------------------------------------------------------------------------------------------

namespace {
RunStatus snapshot(const LiveStatus& l) {
  RunStatus s;
  s.t_s = l.t_s.load(std::memory_order_relaxed);
  s.hw = static_cast<HardwareState>(l.hw_state.load(std::memory_order_relaxed));
  s.safety = static_cast<SafetyState>(l.safety_state.load(std::memory_order_relaxed));
  s.stopping = l.stopping.load(std::memory_order_relaxed);
  s.error_deg = rad2deg(l.error_rad.load(std::memory_order_relaxed));
  s.max_error_deg = rad2deg(l.max_error_rad.load(std::memory_order_relaxed));
  for (int i = 0; i < 3; ++i) s.pressure_bar[i] = pa2bar(l.p_pa[i].load(std::memory_order_relaxed));
  s.cycles = l.cycles.load(std::memory_order_relaxed);
  s.overruns = l.overruns.load(std::memory_order_relaxed);
  s.fault = l.fault.load();
  return s;
}

void set_period(model::RobotParams* r, double period) {
  r->integrator.control_period_s = period;
  r->integrator.substeps = std::max(2, static_cast<int>(std::ceil(period / 0.5e-3 - 1e-9)));
}
}  // namespace

namespace {
// Everything that can be wrong with a request's options, before anything is loaded; the backend's maker.
const BackendMaker& check_request(const RunRequest& req, const BackendMakers& backends) {
  if (req.out_dir.empty()) throw Error(Problem{"", "--out", "", "an output directory"});
  const std::string scheme = backend_scheme(req.backend);
  const auto bm = backends.find(scheme);
  if (bm == backends.end()) {
    std::string known;
    for (const auto& [k, v] : backends) known += (known.empty() ? "" : ", ") + (k == "sim" ? k : k + "://...");
    throw Error(Problem{"", "--backend", req.backend, "one of: " + known, 0, "not an available backend"});
  }
  if (req.fast && scheme != "sim") {
    throw Error(Problem{"", "--fast", "", "the sim backend (fast mode runs on simulated time)", 0,
                        "not with the " + scheme + " backend"});
  }
  if (!(req.rate_hz == 0.0 || (req.rate_hz >= 100.0 && req.rate_hz <= 10000.0))) {
    throw Error(Problem{"", "--rate", fmt::format("{}", req.rate_hz), "100 to 10000 Hz"});
  }
  if (!std::isfinite(req.duration_s)) {
    throw Error(Problem{"", "--duration", fmt::format("{}", req.duration_s), "a finite number of seconds"});
  }
  runtime::check_loop_cpu(req.cpu);
  return bm->second;
}
}  // namespace

RunOutcome run(const RunRequest& req, const runtime::ControllerMaker& maker, const BackendMakers& backends,
               const RunHooks& hooks) {
  check_request(req, backends);
  sim::Scenario scenario = config::load_scenario(req.scenario_path);
  if (req.duration_s >= 0.0) scenario.duration_s = req.duration_s;
  return run_setup(config::prepare_run(scenario), req, maker, backends, hooks);
}

RunOutcome run_setup(sim::RunSetup setup, const RunRequest& req, const runtime::ControllerMaker& maker,
                     const BackendMakers& backends, const RunHooks& hooks) {
  namespace fs = std::filesystem;
  // 1. Everything that can be wrong with the input, before anything moves.
  const BackendMaker& make_backend = check_request(req, backends);
  const std::string scheme = backend_scheme(req.backend);
  const sim::Scenario& scenario = setup.scenario;
  if (req.rate_hz > 0.0) {
    set_period(&setup.truth, 1.0 / req.rate_hz);
    set_period(&setup.nominal, 1.0 / req.rate_hz);
  }
  runtime::RunPlan plan = runtime::plan_run(setup, req.controller, req.controller_file, maker);
  if (hooks.on_plan) hooks.on_plan(plan);
  const int comm_periods = comm_watchdog_periods(req.comm_timeout_ms, plan.loop.period_s);
  if (comm_periods >= 0) plan.supervisor.comm_max_lost_cycles = comm_periods;
  // The output directory is checked (new, empty, or --overwrite) before the robot is brought up.
  prepare_output_dir(req.out_dir, {"log.csv", "summary.json", "fault_report*"}, req.overwrite);

  std::unique_ptr<runtime::Clock> clock;
  if (req.fast) {
    clock = std::make_unique<runtime::SimulatedClock>();
  } else {
    clock = std::make_unique<runtime::MonotonicClock>();
  }
  std::unique_ptr<HardwareInterface> hw = make_backend(req.backend, setup, *clock, plan.trajectory_ptr());
  if (!hw) throw Error("the " + scheme + " backend could not be built");
  // Whatever happens from here on, the robot ends vented and its I/O closed (a no-op after the normal shutdown).
  struct ShutdownGuard {
    HardwareInterface* hw;
    ~ShutdownGuard() { hw->shutdown(); }
  } shutdown_guard{hw.get()};

  // 2. Output: the log file exists (with its header) before the first cycle.
  RunOutcome out;
  out.scenario = scenario.name;
  out.controller = plan.controller_name;
  out.backend = req.backend;
  out.log_path = (fs::path(req.out_dir) / "log.csv").string();
  out.summary_path = (fs::path(req.out_dir) / "summary.json").string();
  std::unique_ptr<CsvRecordFile> file;
  try {
    file = std::make_unique<CsvRecordFile>(out.log_path);
  } catch (const std::exception& e) {
    throw Error(Problem{out.log_path, "", "", "", 0, e.what()});
  }
  LogRing ring(std::max<std::size_t>(16, req.ring_capacity));
  LogWriterOptions wo;
  wo.fault_history = req.fault_history;
  wo.fault_dir = req.out_dir;
  LogWriter writer(ring, *file, wo);
  RingSink sink(ring, /*wait_when_full=*/req.fast);
  runtime::TeeSink tee(&sink, hooks.tap);
  runtime::RecordSink* loop_sink = hooks.tap != nullptr ? static_cast<runtime::RecordSink*>(&tee) : &sink;

  Loop loop(plan.loop, *clock, *hw, *plan.controller, plan.supervisor, plan.trajectory_ptr(), loop_sink);

  // 3. Bring the robot up (configured: sensors read, vented; then active).
  std::string err;
  if (!loop.prepare(&err)) throw Error(err);

  // 4. Threads first (they must not inherit a real-time priority, nor the loop's CPU), then the real-time setup of
  // this thread.
  const runtime::CpuReservation cpu_reservation(req.fast ? -1 : req.cpu);
  writer.start();
  std::atomic<bool> done{false};
  std::thread status;
  struct JoinGuard {  // the status thread never outlives this scope, even if a hook throws
    std::atomic<bool>& done;
    std::thread& t;
    ~JoinGuard() {
      done.store(true, std::memory_order_release);
      if (t.joinable()) t.join();
    }
  } join_guard{done, status};
  if (hooks.on_status) {
    status = std::thread([&] {
      const auto tick = std::chrono::milliseconds(20);
      auto next = std::chrono::steady_clock::now();
      while (!done.load(std::memory_order_acquire)) {
        if (std::chrono::steady_clock::now() >= next && loop.live().cycles.load(std::memory_order_relaxed) > 0) {
          RunStatus st = snapshot(loop.live());
          st.log_drops = ring.dropped();
          hooks.on_status(st);
          next += std::chrono::duration_cast<std::chrono::steady_clock::duration>(
              std::chrono::duration<double>(std::max(0.02, req.status_interval_s)));
        }
        std::this_thread::sleep_for(tick);
      }
    });
  }
  bool fifo = false;
  if (!req.fast) {
    const RealtimeSetup rt =
        runtime::enable_realtime(req.realtime_setup, req.realtime_setup ? req.rt_priority : 0, req.cpu);
    fifo = rt.fifo;
    out.realtime_message = rt.message;
    if (hooks.on_message) hooks.on_message(rt.message);
  }
  if (hooks.on_start) hooks.on_start(loop);
  out.reason = loop.run();
  if (fifo) runtime::restore_normal_scheduling();
  if (hooks.on_end) hooks.on_end();
  done.store(true, std::memory_order_release);
  if (status.joinable()) status.join();
  if (hooks.on_status) {
    RunStatus st = snapshot(loop.live());
    st.log_drops = ring.dropped();
    hooks.on_status(st);
  }
  writer.stop();  // drains the ring to the last cycle and syncs
  if (hw->state() == HardwareState::kActive) hw->deactivate();

  out.stats = loop.stats();
  out.health = hw->health();
  out.supervisor = supervisor_outcome(out.stats);
  out.log = writer.stats();
  out.ring_dropped = ring.dropped();
  out.fault_reports = writer.fault_reports();
  if (out.reason == StopReason::kFault) out.fault = out.supervisor.text.empty() ? hw->fault_reason() : out.supervisor.text;
  out.fault_during_stop = out.supervisor.during_stop;
  hw->shutdown();  // a last vent to the box
  if (const auto* udp = dynamic_cast<const runtime::UdpBackend*>(hw.get())) out.link = udp->link();  // that vent included

  nlohmann::json j;
  j["scenario"] = scenario.name;
  j["scenario_file"] = scenario.file;
  j["backend"] = req.backend;
  j["controller"] = plan.controller_name;
  j["mode"] = req.fast ? "fast" : "real-time";
  j["period_s"] = plan.loop.period_s;
  j["comm_watchdog_periods"] = plan.supervisor.comm_max_lost_cycles;
  j["duration_s"] = scenario.duration_s;
  j["completed"] = out.reason == StopReason::kDuration;
  j["stop_reason"] = to_string(out.reason);
  j["supervisor"] = out.supervisor;
  if (!out.fault.empty()) j["fault"] = out.fault;
  if (!out.fault_during_stop.empty()) j["fault_during_stop"] = out.fault_during_stop;
  if (!req.fast) j["realtime"] = out.realtime_message;
  const LoopStats& s = out.stats;
  j["cycles"] = s.cycles;
  j["overruns"] = s.overruns;
  j["missed_deadlines"] = s.missed_deadlines;
  j["stale_reads"] = s.stale_reads;
  j["controller_errors"] = s.controller_errors;
  j["write_failures"] = s.write_failures;
  j["faults"] = s.faults;
  j["log"] = {{"file", out.log_path},
              {"records_written", out.log.written},
              {"records_lost", out.log.lost},
              {"records_dropped", out.ring_dropped},
              {"flushes", out.log.flushes},
              {"errors", out.log.sink_errors},
              {"first_error", out.log.first_error},
              {"complete", out.log.sink_errors == 0 && out.log.lost == 0 && out.ring_dropped == 0}};
  j["fault_reports"] = out.fault_reports;
  const HardwareHealth& h = out.health;
  j["hardware"] = {{"reads", h.reads},   {"stale_reads", h.stale_reads},     {"writes", h.writes},
                   {"vented_writes", h.vented_writes}, {"write_failures", h.write_failures}, {"faults", h.faults}};
  if (out.link) {
    const UdpLinkStats& l = *out.link;
    nlohmann::json by_status = nlohmann::json::object();
    for (std::size_t i = 0; i < l.rejected_by_status.size(); ++i) {
      if (l.rejected_by_status[i] > 0) {
        by_status[runtime::to_string(static_cast<runtime::FrameStatus>(i))] = l.rejected_by_status[i];
      }
    }
    j["link"] = {{"datagrams", l.datagrams},
                 {"measurements", l.measurements},
                 {"delivered", l.delivered},
                 {"lost", l.lost},
                 {"reordered", l.reordered},
                 {"duplicates", l.duplicates},
                 {"too_old", l.too_old},
                 {"superseded", l.superseded},
                 {"late", l.late},
                 {"aged_out", l.aged_out},
                 {"rejected", l.rejected},
                 {"rejected_by_status", by_status},
                 {"unexpected", l.unexpected},
                 {"foreign_session", l.foreign_session},
                 {"session_ended", l.session_ended},
                 {"timeouts", l.timeouts},
                 {"receive_errors", l.receive_errors},
                 {"commands_sent", l.commands_sent},
                 {"send_failures", l.send_failures},
                 {"box_holding", l.box_holding},
                 {"box_vented", l.box_vented},
                 {"newest_sequence", l.newest_sequence},
                 {"max_age_cycles", l.max_age_cycles}};
  }
  j["max_abs_error_deg"] = rad2deg(s.max_abs_error_rad);
  if (!req.fast && s.cycles > 1) {
    j["period_ms"] = {{"min", s.min_period_s * 1e3}, {"max", s.max_period_s * 1e3}};
    j["max_latency_us"] = s.max_latency_s * 1e6;
    j["max_cycle_work_us"] = s.max_work_s * 1e6;
    j["mean_cycle_work_us"] = s.total_work_s / static_cast<double>(s.cycles) * 1e6;
    j["median_cycle_work_us"] = s.median_work_s * 1e6;  // to 0.05 us
    j["p99_cycle_work_us"] = s.p99_work_s * 1e6;
  }
  j["stop"] = {{"started_s", s.stop_started_s}, {"vented_s", s.vented_at_s},
               {"ramp_s", s.stop_started_s >= 0.0 && s.vented_at_s >= 0.0 ? s.vented_at_s - s.stop_started_s : -1.0}};
  out.summary_json = j.dump(2);
  try {
    write_file(out.summary_path, out.summary_json + "\n");
  } catch (const std::exception& e) {
    out.summary_error = e.what();  // the run is over and the robot vented: reported, not thrown
  }
  return out;
}

}  // namespace softankle::experiment
