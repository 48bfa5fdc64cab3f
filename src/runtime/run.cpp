#include "softankle/runtime/run.hpp"

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <thread>

#include "softankle/config/loader.hpp"
#include "softankle/control/trajectory.hpp"
#include "softankle/model/valve.hpp"
#include "softankle/runtime/sim_backend.hpp"
#include "softankle/runtime/udp_backend.hpp"

namespace softankle::runtime {

// ---- open-loop profiles as a controller -------------------------------------------------------------------------

OpenLoopPlayer::OpenLoopPlayer(const sim::OpenLoop& profiles, const model::ValveParams& valve)
    : profiles_(profiles), valve_(valve) {}

void OpenLoopPlayer::reset(const Measurements& first) noexcept { t0_s_ = first.t_s; }

Status OpenLoopPlayer::step(const Measurements& meas, const control::Reference& ref, double dt,
                            control::ControlOutput* out) noexcept {
  (void)ref;
  (void)dt;
  const double t = meas.t_s - t0_s_;
  *out = control::ControlOutput{};
  for (int i = 0; i < 3; ++i) {
    const double v = profiles_.muscles[static_cast<std::size_t>(i)].at(t);
    out->command.voltage_v[i] = profiles_.pressure_mode ? model::valve_voltage_from_pressure(valve_, bar2pa(v)) : v;
    out->pressure_cmd_pa[i] = model::valve_pressure_from_voltage(valve_, out->command.voltage_v[i]);
  }
  out->q_hat = meas.angles_rad;
  return out->command.voltage_v.allFinite() ? Status::kOk : Status::kNonFinite;
}

// ---- backends ---------------------------------------------------------------------------------------------------

std::string backend_scheme(const std::string& spec) {
  if (spec == "sim") return "sim";
  const auto p = spec.find("://");
  if (p == std::string::npos || p == 0) return "";
  return spec.substr(0, p);
}

BackendMakers default_backends() {
  BackendMakers m;
  m["sim"] = [](const std::string&, const sim::RunSetup& setup,
                const RunRequest& req) -> std::unique_ptr<HardwareInterface> {
    SimBackendOptions o;
    o.follow_wall_clock = !req.fast;
    return std::make_unique<SimBackend>(setup, o);
  };
  m["udp"] = [](const std::string& spec, const sim::RunSetup& setup,
                const RunRequest&) -> std::unique_ptr<HardwareInterface> {
    return make_udp_backend(spec, setup.truth.integrator.control_period_s);
  };
  return m;
}

// ---- the comm watchdog ------------------------------------------------------------------------------------------

int comm_watchdog_periods(double ms, double period_s) {
  if (ms == 0.0) return -1;
  if (!(2.0 <= ms && ms <= 20.0)) {
    throw std::invalid_argument("comm timeout " + std::to_string(ms) + " ms: accepted 2 to 20 ms (docs/safety.md)");
  }
  const int n = static_cast<int>(std::floor(ms * 1e-3 / period_s + 1e-9));
  if (n < 1) {
    throw std::invalid_argument("comm timeout " + std::to_string(ms) + " ms is shorter than one control period (" +
                                std::to_string(period_s * 1e3) + " ms)");
  }
  return n;
}

// ---- the run ----------------------------------------------------------------------------------------------------

namespace {
RunStatus snapshot(const LiveStatus& l) {
  RunStatus s;
  s.t_s = l.t_s.load(std::memory_order_relaxed);
  s.hw = static_cast<HardwareState>(l.hw_state.load(std::memory_order_relaxed));
  s.safety = static_cast<SafetyLevel>(l.safety_state.load(std::memory_order_relaxed));
  s.stopping = l.stopping.load(std::memory_order_relaxed);
  s.error_deg = rad2deg(l.error_rad.load(std::memory_order_relaxed));
  s.max_error_deg = rad2deg(l.max_error_rad.load(std::memory_order_relaxed));
  for (int i = 0; i < 3; ++i) s.pressure_bar[i] = pa2bar(l.p_pa[i].load(std::memory_order_relaxed));
  s.cycles = l.cycles.load(std::memory_order_relaxed);
  s.overruns = l.overruns.load(std::memory_order_relaxed);
  s.log_drops = l.log_drops.load(std::memory_order_relaxed);
  const char* f = l.fault.load(std::memory_order_relaxed);
  s.fault = f != nullptr ? f : "";
  return s;
}

void set_period(model::RobotParams* r, double period) {
  r->integrator.control_period_s = period;
  r->integrator.substeps = std::max(2, static_cast<int>(std::ceil(period / 0.5e-3 - 1e-9)));
}
}  // namespace

RunOutcome run(const RunRequest& req, const experiment::ControllerMaker& maker, const BackendMakers& backends,
               const RunHooks& hooks) {
  namespace fs = std::filesystem;
  // 1. Everything that can be wrong with the input, before anything moves.
  if (req.out_dir.empty()) throw std::invalid_argument("an output directory is required (--out DIR)");
  const std::string scheme = backend_scheme(req.backend);
  const auto bm = backends.find(scheme);
  if (bm == backends.end()) {
    std::string known;
    for (const auto& [k, v] : backends) known += (known.empty() ? "" : ", ") + (k == "sim" ? k : k + "://...");
    throw std::invalid_argument("backend '" + req.backend + "' is not available (available: " + known + ")");
  }
  if (req.fast && scheme != "sim") throw std::invalid_argument("--fast runs on simulated time: sim backend only");
  if (!(req.rate_hz == 0.0 || (req.rate_hz >= 100.0 && req.rate_hz <= 10000.0))) {
    throw std::invalid_argument("rate " + std::to_string(req.rate_hz) + " Hz: accepted 100 to 10000 Hz");
  }
  if (!std::isfinite(req.duration_s)) throw std::invalid_argument("duration must be a finite number of seconds");

  sim::Scenario scenario = sim::load_scenario(req.scenario_path);
  if (req.duration_s >= 0.0) scenario.duration_s = req.duration_s;
  sim::RunSetup setup = sim::prepare_run(scenario);
  if (req.rate_hz > 0.0) {
    set_period(&setup.truth, 1.0 / req.rate_hz);
    set_period(&setup.nominal, 1.0 / req.rate_hz);
  }
  const double period = setup.truth.integrator.control_period_s;
  const int comm_periods = comm_watchdog_periods(req.comm_timeout_ms, period);

  std::unique_ptr<control::Controller> controller;
  std::optional<control::Trajectory> trajectory;
  std::string controller_name;
  if (scenario.trajectory) {
    controller_name = !req.controller.empty() ? req.controller : scenario.controller;
    if (controller_name.empty()) {
      throw config::ConfigError({{scenario.file, "controller", "",
                                  "a controller for this closed-loop scenario: give --controller NAME or a "
                                  "'controller:' key"}});
    }
    trajectory = experiment::make_trajectory(scenario, setup.subject ? setup.subject->rom : model::RangeOfMotion{});
    controller = maker(controller_name, req.controller_file, setup);
    if (!controller) throw std::invalid_argument("controller '" + controller_name + "' could not be built");
  } else if (scenario.open_loop) {
    if (!req.controller.empty()) {
      throw config::ConfigError({{scenario.file, "trajectory", "",
                                  "a 'trajectory' section: --controller needs a closed-loop scenario (this one is "
                                  "open loop)"}});
    }
    controller = std::make_unique<OpenLoopPlayer>(*scenario.open_loop, setup.truth.valve);
    controller_name = "open-loop";
  } else {
    throw config::ConfigError({{scenario.file, "trajectory", "", "a 'trajectory' or an 'open_loop' section"}});
  }
  std::unique_ptr<HardwareInterface> hw = bm->second(req.backend, setup, req);
  if (!hw) throw std::runtime_error("the " + scheme + " backend could not be built");
  // Whatever happens from here on, the robot ends vented and its I/O closed (a no-op after the normal shutdown).
  struct ShutdownGuard {
    HardwareInterface* hw;
    ~ShutdownGuard() { hw->shutdown(); }
  } shutdown_guard{hw.get()};
  const model::RangeOfMotion rom = setup.subject ? setup.subject->rom : model::RangeOfMotion{};
  std::unique_ptr<SafetyFilter> safety = make_safety_filter(setup.nominal, rom, trajectory.has_value(), comm_periods);

  // 2. Output: the log file exists (with its header) before the first cycle.
  std::error_code ec;
  fs::create_directories(req.out_dir, ec);
  if (ec) throw std::runtime_error("cannot create output directory " + req.out_dir + ": " + ec.message());
  RunOutcome out;
  out.scenario = scenario.name;
  out.controller = controller_name;
  out.backend = req.backend;
  out.log_path = (fs::path(req.out_dir) / "log.csv").string();
  out.summary_path = (fs::path(req.out_dir) / "summary.json").string();
  CsvFileSink sink(out.log_path);
  LogRing ring(std::max<std::size_t>(16, req.ring_capacity));
  LogWriterOptions wo;
  wo.fault_history = req.fault_history;
  wo.fault_dir = req.out_dir;
  LogWriter writer(ring, sink, wo);

  LoopConfig lc;
  lc.period_s = period;
  lc.realtime = !req.fast;
  lc.duration_s = scenario.duration_s;
  lc.geometry = setup.nominal.geometry;
  lc.wait_for_log = req.fast;
  Loop loop(lc, *hw, *controller, *safety, trajectory ? &*trajectory : nullptr, &ring);

  // 3. Bring the robot up (configured: sensors read, vented; then active).
  std::string err;
  if (!loop.prepare(&err)) throw std::runtime_error(err);

  // 4. Threads first (they must not inherit a real-time priority), then the real-time setup of this thread.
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
          hooks.on_status(snapshot(loop.live()));
          next += std::chrono::duration_cast<std::chrono::steady_clock::duration>(
              std::chrono::duration<double>(std::max(0.02, req.status_interval_s)));
        }
        std::this_thread::sleep_for(tick);
      }
    });
  }
  bool fifo = false;
  if (!req.fast) {
    const RealtimeSetup rt = enable_realtime(req.realtime_setup, req.realtime_setup ? req.rt_priority : 0);
    fifo = rt.fifo;
    out.realtime_message = rt.message;
    if (hooks.on_message) hooks.on_message(rt.message);
  }
  if (hooks.on_start) hooks.on_start(loop);
  out.reason = loop.run();
  if (fifo) restore_normal_scheduling();
  if (hooks.on_end) hooks.on_end();
  done.store(true, std::memory_order_release);
  if (status.joinable()) status.join();
  if (hooks.on_status) hooks.on_status(snapshot(loop.live()));
  writer.stop();  // drains the ring to the last cycle and fsyncs
  if (hw->state() == HardwareState::kActive) hw->deactivate();

  out.stats = loop.stats();
  out.health = hw->health();
  out.log = writer.stats();
  out.ring_dropped = ring.dropped();
  out.fault_reports = writer.fault_reports();
  if (out.reason == StopReason::kFault) {
    out.fault = safety->fault_name()[0] != '\0' ? safety->fault_name() : hw->fault_reason();
  } else if (safety->state() != SafetyLevel::kOk) {
    out.fault_during_stop = safety->fault_name();  // raised while the stop ramp was running, not yet latched
  }
  hw->shutdown();  // a last vent to the box
  if (const auto* udp = dynamic_cast<const UdpBackend*>(hw.get())) out.link = udp->link();  // that vent included

  nlohmann::json j;
  j["scenario"] = scenario.name;
  j["scenario_file"] = scenario.file;
  j["backend"] = req.backend;
  j["controller"] = controller_name;
  j["mode"] = req.fast ? "fast" : "real-time";
  j["period_s"] = period;
  j["comm_watchdog_periods"] = comm_periods >= 0 ? comm_periods : SupervisorConfig{}.comm_max_lost_cycles;
  j["duration_s"] = scenario.duration_s;
  j["stop_reason"] = to_string(out.reason);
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
              {"records_dropped", out.ring_dropped},
              {"flushes", out.log.flushes},
              {"errors", out.log.sink_errors}};
  j["fault_reports"] = out.fault_reports;
  const HardwareHealth& h = out.health;
  j["hardware"] = {{"reads", h.reads},   {"stale_reads", h.stale_reads},     {"writes", h.writes},
                   {"vented_writes", h.vented_writes}, {"write_failures", h.write_failures}, {"faults", h.faults}};
  if (out.link) {
    const UdpLinkStats& l = *out.link;
    nlohmann::json by_status = nlohmann::json::object();
    for (std::size_t i = 0; i < l.rejected_by_status.size(); ++i) {
      if (l.rejected_by_status[i] > 0) by_status[to_string(static_cast<FrameStatus>(i))] = l.rejected_by_status[i];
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
  }
  j["stop"] = {{"started_s", s.stop_started_s}, {"vented_s", s.vented_at_s},
               {"ramp_s", s.stop_started_s >= 0.0 && s.vented_at_s >= 0.0 ? s.vented_at_s - s.stop_started_s : -1.0}};
  out.summary_json = j.dump(2);
  std::ofstream f(out.summary_path, std::ios::trunc);
  f << out.summary_json << "\n";
  if (!f) throw std::runtime_error("cannot write " + out.summary_path);
  return out;
}

}  // namespace softankle::runtime
