// runtime subcommands of the softankle command line: run (and, next to it, serve-sim).
// Each subcommand is one add_* function below, registered in add_runtime_commands() at the end of the file.
#include <fmt/format.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <memory>
#include <string>

#include <filesystem>

#include "softankle/config/loader.hpp"
#include "commands.hpp"
#include "validators.hpp"
#include "softankle/experiment/simulate.hpp"
#include "softankle/experiment/run.hpp"

namespace softankle::apps {

namespace {

// ---- run --------------------------------------------------------------------------------------------------------

// SIGINT / SIGTERM: a protective stop of the running loop (an atomic store: async-signal-safe). A signal that comes
// before the loop has started is remembered and honoured as soon as it starts.
// A third signal, if the stop itself hangs (e.g. a backend blocked in I/O), ends the process the default way; the log
// stays readable up to the last drained cycle.
std::atomic<runtime::Loop*> g_loop{nullptr};
std::atomic<int> g_stop_signal{0};
std::atomic<int> g_signal_count{0};

extern "C" void on_stop_signal(int sig) {
  g_stop_signal.store(sig, std::memory_order_relaxed);
  if (runtime::Loop* l = g_loop.load(std::memory_order_relaxed)) l->request_stop();
  if (g_signal_count.fetch_add(1, std::memory_order_relaxed) + 1 >= 2) {
    struct sigaction dfl {};
    dfl.sa_handler = SIG_DFL;
    sigemptyset(&dfl.sa_mask);
    sigaction(sig, &dfl, nullptr);
  }
}

void install_stop_handlers() { install_stop_signal_handler(on_stop_signal); }

const char* signal_name(int sig) { return sig == SIGINT ? "SIGINT" : sig == SIGTERM ? "SIGTERM" : "signal"; }

/// The live status line on stderr (only when stderr is a terminal, or with SOFTANKLE_PROGRESS=1).
class StatusLine {
 public:
  explicit StatusLine(bool quiet) {
    const char* env = std::getenv("SOFTANKLE_PROGRESS");
    enabled_ = !quiet && (::isatty(STDERR_FILENO) != 0 || (env != nullptr && env[0] == '1'));
  }
  bool enabled() const { return enabled_; }
  void show(const experiment::RunStatus& s) {
    if (!enabled_) return;
    const std::string state = s.safety != runtime::SafetyState::kOk
                                  ? fmt::format("{} ({})", runtime::to_string(s.safety), s.fault)
                                  : std::string(s.stopping ? "stopping" : runtime::to_string(s.hw));
    std::fprintf(stderr, "\r%9.3f s  %-22s  err %6.3f deg (max %6.3f)  p %5.3f %5.3f %5.3f bar  overruns %llu ",
                 s.t_s, state.c_str(), s.error_deg, s.max_error_deg, s.pressure_bar[0], s.pressure_bar[1],
                 s.pressure_bar[2], static_cast<unsigned long long>(s.overruns));
    std::fflush(stderr);
    shown_ = true;
  }
  void done() {
    if (shown_) std::fputs("\n", stderr);
  }

 private:
  bool enabled_ = false;
  bool shown_ = false;
};

/// The backends `run --backend` accepts, by scheme: the in-process simulated robot ("sim"), and each one added here.
experiment::BackendMakers backends() {
  experiment::BackendMakers b = experiment::default_backends();
  // udp://HOST:PORT (the robot, or `softankle serve-sim`, across the network) is among the defaults.
  return b;
}

/// A fresh directory for a run without --out: runs/<scenario>-<YYYYmmdd-HHMMSS>[-N] (never one an earlier run used).
std::string fresh_run_dir(const std::string& scenario_path) {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  localtime_r(&now, &tm);
  char stamp[32];
  std::strftime(stamp, sizeof stamp, "%Y%m%d-%H%M%S", &tm);
  const std::string base = "runs/" + std::filesystem::path(scenario_path).stem().string() + "-" + stamp;
  std::string dir = base;
  for (int k = 2; std::filesystem::exists(dir); ++k) dir = base + "-" + std::to_string(k);
  return dir;
}

int cmd_run(experiment::RunRequest req, bool quiet, bool json) {
  if (req.out_dir.empty()) req.out_dir = fresh_run_dir(req.scenario_path);
  StatusLine line(quiet);
  experiment::RunHooks hooks;
  hooks.on_start = [](runtime::Loop& loop) {
    g_loop.store(&loop, std::memory_order_relaxed);
    if (g_stop_signal.load(std::memory_order_relaxed) != 0) loop.request_stop();
  };
  hooks.on_end = [] { g_loop.store(nullptr, std::memory_order_relaxed); };
  if (line.enabled()) hooks.on_status = [&line](const experiment::RunStatus& s) { line.show(s); };
  hooks.on_message = [](const std::string& m) { std::fprintf(stderr, "%s\n", m.c_str()); };
  install_stop_handlers();

  const experiment::RunOutcome out =
      experiment::run(req, config::default_controller_maker(), backends(), hooks);
  line.done();
  if (json) {
    std::puts(out.summary_json.c_str());
  } else {
    const auto& s = out.stats;
    fmt::print("{}: {} on {} ({}), {} cycles, {} overruns, {} records dropped\n", out.scenario, out.controller,
               out.backend, req.fast ? "fast mode" : "real time", s.cycles, s.overruns, out.ring_dropped);
    if (out.controller != "open-loop") fmt::print("  max |q - q_d| {:.3f} deg\n", rad2deg(s.max_abs_error_rad));
    if (out.link) {
      const auto& l = *out.link;
      fmt::print("  link: {} measurement frames, {} lost, {} reordered, {} duplicates, {} rejected; {} stale reads; "
                 "oldest sample {} periods\n",
                 l.measurements, l.lost, l.reordered, l.duplicates, l.rejected, out.health.stale_reads,
                 l.max_age_cycles);
    }
    const int sig = g_stop_signal.load();
    if (out.reason == runtime::StopReason::kFault) {
      const auto& sv = out.supervisor;
      fmt::print("  stopped on a fault: {}, detected at {:.3f} s (cycle {}), valves vented at {:.3f} s; report: {}\n",
                 out.fault, sv.t_s, out.stats.first_fault.detect_cycle, sv.vented_t_s,
                 out.fault_reports.empty() ? std::string("none written") : out.fault_reports.front());
    } else {
      const char* why = out.reason == runtime::StopReason::kRequested && sig != 0 ? signal_name(sig) : "end of run";
      fmt::print("  protective stop ({}): muscles ramped down in {:.3f} s, valves vented\n", why,
                 s.vented_at_s - s.stop_started_s);
      if (!out.fault_during_stop.empty()) {
        fmt::print("  the supervisor raised a fault during the stop: {}\n", out.fault_during_stop);
      }
    }
    if (out.log_complete()) {
      fmt::print("  log: {} ({} cycles, complete)\n  summary: {}\n", out.log_path, out.log.written, out.summary_path);
    } else {
      fmt::print("  log: {}: INCOMPLETE: {} of {} cycles written ({} lost in a failed write, {} dropped by a full "
                 "ring){}\n",
                 out.log_path, out.log.written, out.stats.cycles, out.log.lost, out.ring_dropped,
                 out.log.first_error.empty() ? "" : "; " + out.log.first_error);
      if (!out.summary_error.empty()) {
        fmt::print("  summary: NOT WRITTEN: {}\n", out.summary_error);
      } else {
        fmt::print("  summary: {}\n", out.summary_path);
      }
    }
  }
  if (out.reason == runtime::StopReason::kFault) return 1;
  return out.log_complete() ? 0 : 1;
}

void add_run(CLI::App& app, Registry& reg) {
  auto* sub = app.add_subcommand("run", "drive a robot through the fixed-rate loop (default: the simulated robot, in "
                                        "real time at 1 kHz); Ctrl-C is a protective stop");
  auto req = std::make_shared<experiment::RunRequest>();
  auto quiet = std::make_shared<bool>(false);
  auto json = std::make_shared<bool>(false);
  auto no_rt = std::make_shared<bool>(false);
  auto key_file = std::make_shared<std::string>();
  sub->add_option("scenario", req->scenario_path, "scenario file (YAML)")->required()->check(CLI::ExistingFile);
  sub->add_option("--backend", req->backend, "sim (in-process simulated robot) or udp://HOST:PORT")
      ->default_str("sim");
  sub->add_option("--controller", req->controller, "controller name (default: the scenario's)");
  sub->add_option("--controller-config", req->controller_file,
                  "controller gains (default: config/controllers/NAME.yaml)");
  sub->add_option("--out", req->out_dir, "output directory, new or empty (log.csv, summary.json, fault reports; "
                                         "default: a fresh runs/<scenario>-<date>-<time>)");
  sub->add_flag("--overwrite", req->overwrite, "replace an earlier run in the --out directory");
  sub->add_option("--rate", req->rate_hz, "loop rate [Hz] (default: the robot's control rate, 1000)")
      ->check(kFiniteNumber)
      ->check(CLI::Range(100.0, 10000.0));
  sub->add_option("--duration", req->duration_s, "run length [s] (default: the scenario's)")->check(kFiniteNumber)
      ->check(CLI::Range(0.0, 1e6));
  sub->add_flag("--fast", req->fast, "fast mode: simulated time, no sleeping (sim backend only)");
  sub->add_flag("--no-rt", *no_rt, "do not ask for locked memory and a real-time priority");
  sub->add_option("--cpu", req->cpu, kCpuHelp)->type_name("N");
  sub->add_flag("--quiet", *quiet, "no status line");
  sub->add_flag("--json", *json, "print the summary as one JSON object");
  sub->add_option("--comm-timeout-ms", req->comm_timeout_ms,
                  "comm watchdog: fault after more than this without a fresh sample, in whole periods (default: 5 "
                  "periods, 5 ms at 1 kHz); accepted 2 to 20 ms (docs/safety.md)")
      ->check(CLI::Range(2.0, 20.0));
  sub->add_option("--key", *key_file, "udp backend: authenticate every frame with the key in FILE, as the box does "
                                      "(same as udp://HOST:PORT?key=FILE; docs/protocol.md)")
      ->type_name("FILE");
  reg.on(sub, [=] {
    experiment::RunRequest r = *req;
    r.realtime_setup = !*no_rt;
    if (!key_file->empty()) {
      if (experiment::backend_scheme(r.backend) != "udp") {
        throw Error("--key " + *key_file + ": only the udp backend takes a key (--backend udp://HOST:PORT)");
      }
      if (r.backend.find('?') != std::string::npos) {
        throw Error("--key " + *key_file + ": the backend '" + r.backend + "' has options already; give the "
                         "key once");
      }
      r.backend += "?key=" + *key_file;
    }
    return cmd_run(r, *quiet, *json);
  });
}

}  // namespace

void install_signal_handler(void (*handler)(int), std::initializer_list<int> signals) {
  struct sigaction sa {};
  sa.sa_handler = handler;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESTART;
  for (const int s : signals) sigaction(s, &sa, nullptr);
}

void install_stop_signal_handler(void (*handler)(int)) { install_signal_handler(handler, {SIGINT, SIGTERM}); }

void add_runtime_commands(CLI::App& app, Registry& reg) {
  add_run(app, reg);
  // serve-sim (the simulated robot behind the udp backend) is registered by add_serve_sim_command.
}

}  // namespace softankle::apps
