// serve-sim: the simulated robot served over UDP on loopback, as an I/O box (docs/protocol.md), for
// `softankle run --backend udp://127.0.0.1:PORT`. Exit 0 after a session, 1 when no client came.
#include <fmt/format.h>
#include <signal.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "commands.hpp"
#include "softankle/runtime/link_key.hpp"
#include "validators.hpp"
#include "softankle/runtime/loop.hpp"
#include "softankle/runtime/sim_server.hpp"
#include "softankle/config/loader.hpp"
#include "softankle/sim/scenario.hpp"

namespace softankle::apps {

namespace {

std::atomic<runtime::SimServer*> g_server{nullptr};

extern "C" void on_serve_stop_signal(int) {
  if (runtime::SimServer* s = g_server.load(std::memory_order_relaxed)) s->request_stop();
}

struct ServeRequest {
  std::string scenario_path;
  int port = 0;
  double loss = 0.0;
  int delay_ticks = 0;
  double reorder = 0.0;
  double duration_s = -1.0;  // < 0: until Ctrl-C
  double rate_hz = 0.0;      // 0: the robot's control rate
  long long seed = -1;       // < 0: the scenario's seed
  int hold_ticks = 20;
  int session_timeout_ticks = -1;  // < 0: max(1000, hold_ticks)
  bool json = false;
  bool realtime = true;      // lock memory, SCHED_FIFO for the serving thread
  int cpu = -1;              // >= 0: the serving thread pinned to this CPU
  std::string key_file;      // "" = no key
};

std::uint64_t by_status(const runtime::SimServerStats& s, runtime::FrameStatus st) {
  return s.rejected_by_status[static_cast<std::size_t>(st)];
}

// The same period rule as `softankle run --rate` (sub-steps of at most 0.5 ms).
void set_period(model::RobotParams* r, double period) {
  r->integrator.control_period_s = period;
  r->integrator.substeps = std::max(2, static_cast<int>(std::ceil(period / 0.5e-3 - 1e-9)));
}

int cmd_serve_sim(const ServeRequest& req) {
  runtime::check_loop_cpu(req.cpu);
  sim::Scenario scenario;
  if (!req.scenario_path.empty()) {
    scenario = config::load_scenario(req.scenario_path);
  } else {
    scenario.name = "serve-sim";
    scenario.description = "the shipped robot, no subject";
  }
  sim::RunSetup setup = config::prepare_run(scenario);
  if (req.rate_hz > 0.0) {
    set_period(&setup.truth, 1.0 / req.rate_hz);
    set_period(&setup.nominal, 1.0 / req.rate_hz);
  }
  runtime::SimServerOptions o;
  o.port = static_cast<std::uint16_t>(req.port);
  o.impairment.loss_probability = req.loss;
  o.impairment.delay_ticks = req.delay_ticks;
  o.impairment.reorder_probability = req.reorder;
  o.impairment.seed = req.seed >= 0 ? static_cast<std::uint64_t>(req.seed) : scenario.seed;
  o.hold_ticks = static_cast<std::uint32_t>(req.hold_ticks);
  o.session_timeout_ticks = static_cast<std::uint32_t>(req.session_timeout_ticks >= 0 ? req.session_timeout_ticks
                                                                                     : std::max(1000, req.hold_ticks));
  if (req.duration_s >= 0.0) o.duration_s = req.duration_s;
  std::unique_ptr<runtime::SimServer> server;
  try {
    if (!req.key_file.empty()) o.key = std::make_shared<const runtime::LinkKey>(runtime::load_link_key(req.key_file));
    server = std::make_unique<runtime::SimServer>(setup, o);
  } catch (const std::invalid_argument& e) {
    throw Error(std::string("serve-sim: ") + e.what());
  }
  std::string err;
  if (!server->open(&err)) throw std::runtime_error(err);

  g_server.store(server.get(), std::memory_order_relaxed);
  install_stop_signal_handler(on_serve_stop_signal);

  // The first line names the address (a script may read the port from it when --port 0 chose one).
  fmt::print("serve-sim: {} on {} at {:g} Hz; loss {:g}, delay {} ticks, reorder {:g}, hold {} ticks, session "
             "timeout {} ticks; {}; waiting for a client (Ctrl-C stops)\n",
             scenario.name, server->address(), 1.0 / server->period_s(), req.loss, req.delay_ticks, req.reorder,
             req.hold_ticks, o.session_timeout_ticks, o.key ? "frames authenticated (HMAC-SHA256, key " + req.key_file + ")"
                                   : std::string("no key (frames not authenticated)"));
  std::fflush(stdout);
  // The box's thread at a real-time priority just below the loop's (run asks for 80): on one machine, a box that
  // waits behind other work starves the loop of samples, which a real I/O box would not do.
  // --cpu: the box's thread on a CPU of its own, so that the loop's (run --cpu, another CPU) never waits behind it.
  const runtime::RealtimeSetup rt = req.realtime ? runtime::enable_realtime(true, 79, req.cpu)
                                  : req.cpu >= 0 ? runtime::enable_realtime(false, 0, req.cpu)
                                                 : runtime::RealtimeSetup{};
  if ((req.realtime || req.cpu >= 0) && !req.json) std::fprintf(stderr, "serve-sim: %s\n", rt.message.c_str());
  const bool served = server->serve();
  if (rt.fifo) runtime::restore_normal_scheduling();
  g_server.store(nullptr, std::memory_order_relaxed);

  const runtime::SimServerStats s = server->stats();
  if (req.json) {
    nlohmann::json j;
    j["address"] = server->address();
    j["scenario"] = scenario.name;
    j["served"] = served;
    j["rate_hz"] = 1.0 / server->period_s();
    j["cpu"] = rt.cpu;  // -1: not pinned
    j["impairment"] = {{"loss", req.loss}, {"delay_ticks", req.delay_ticks}, {"reorder", req.reorder},
                       {"seed", o.impairment.seed}};
    j["ticks"] = s.ticks;
    j["plant_periods"] = s.plant_periods;
    j["late_ticks"] = s.late_ticks;
    j["max_tick_late_us"] = static_cast<double>(s.max_tick_late_ns) * 1e-3;
    j["frames_sent"] = s.frames_sent;
    j["dropped"] = s.dropped;
    j["delayed"] = s.delayed;
    j["reordered"] = s.reordered;
    j["send_failures"] = s.send_failures;
    j["authenticated"] = o.key != nullptr;
    j["hellos"] = s.hellos;
    j["sessions"] = s.sessions;
    j["session_timeouts"] = s.session_timeouts;
    j["commands"] = s.commands;
    j["stale_commands"] = s.stale_commands;
    j["rejected"] = s.rejected;
    j["hello_refused"] = s.hello_refused;
    j["foreign_rejected"] = s.foreign_rejected;
    j["expired_rejected"] = s.expired_rejected;
    j["discarded"] = s.discarded;
    nlohmann::json statuses = nlohmann::json::object();
    for (std::size_t i = 0; i < s.rejected_by_status.size(); ++i) {
      if (s.rejected_by_status[i] > 0) statuses[runtime::to_string(static_cast<runtime::FrameStatus>(i))] = s.rejected_by_status[i];
    }
    j["rejected_by_status"] = statuses;
    j["holding_ticks"] = s.holding_ticks;
    j["vented_ticks"] = s.vented_ticks;
    std::puts(j.dump().c_str());
  } else if (!served) {
    fmt::print("serve-sim: no client came\n");
  } else {
    fmt::print("serve-sim: {} ticks ({} late, the latest {:.0f} us after its deadline), {} plant periods; sent {} frames "
               "(dropped {}, delayed {}, reordered {}, send failures {})\n",
               s.ticks, s.late_ticks, static_cast<double>(s.max_tick_late_ns) * 1e-3, s.plant_periods, s.frames_sent,
               s.dropped, s.delayed, s.reordered, s.send_failures);
    fmt::print("  received {} commands ({} stale), {} hellos, {} sessions ({} timed out); held {} ticks, vented {} "
               "ticks\n",
               s.commands, s.stale_commands, s.hellos, s.sessions, s.session_timeouts, s.holding_ticks, s.vented_ticks);
    using runtime::FrameStatus;
    const std::uint64_t auth = by_status(s, FrameStatus::kBadMac) + by_status(s, FrameStatus::kNoMac) +
                               by_status(s, FrameStatus::kUnexpectedMac);
    std::uint64_t malformed = 0;
    for (const std::uint64_t n : s.rejected_by_status) malformed += n;
    malformed -= auth + by_status(s, FrameStatus::kBadVersion);
    fmt::print("  refused {} datagrams: {} hellos while a session was live, {} commands from another sender or "
               "session, {} of a timed-out session, {} failed authentication, {} of another protocol version, {} "
               "malformed\n",
               s.rejected, s.hello_refused, s.foreign_rejected, s.expired_rejected, auth,
               by_status(s, FrameStatus::kBadVersion), malformed);
  }
  return served ? 0 : 1;
}

}  // namespace

void add_serve_sim_command(CLI::App& app, Registry& reg) {
  auto* sub = app.add_subcommand("serve-sim", "serve the simulated robot over UDP on 127.0.0.1 in real time, as an "
                                              "I/O box (for run --backend udp://127.0.0.1:PORT)");
  auto req = std::make_shared<ServeRequest>();
  sub->add_option("--port", req->port, "UDP port on 127.0.0.1 (0: any free port, printed)")->check(kFiniteNumber)
      ->required()
      ->check(CLI::Range(0, 65535));
  sub->add_option("--scenario", req->scenario_path, "scenario file: the robot, subject, seed, pose and events "
                                                    "(default: the shipped robot, no subject)")
      ->check(CLI::ExistingFile);
  sub->add_option("--loss", req->loss, "probability that a measurement frame is dropped")
      ->check(kFiniteNumber)
      ->check(CLI::Range(0.0, 1.0));
  sub->add_option("--delay-ticks", req->delay_ticks, "every measurement frame sent this many periods late")
      ->check(kFiniteNumber)
      ->check(CLI::Range(0, 1000));
  sub->add_option("--reorder", req->reorder, "probability that a frame is sent after the next one")
      ->check(kFiniteNumber)
      ->check(CLI::Range(0.0, 1.0));
  sub->add_option("--duration-s", req->duration_s, "serve this long after the first client's hello, and wait at "
                                                   "most this long for it [s] (default: until Ctrl-C)")
      ->check(kFiniteNumber)
      ->check(CLI::Range(0.001, 1e6));
  sub->add_option("--rate", req->rate_hz, "control rate [Hz] (default: the robot's, 1000); run's --rate must match")
      ->check(kFiniteNumber)
      ->check(CLI::Range(100.0, 10000.0));
  sub->add_option("--seed", req->seed, "seed of the loss and reorder draws (default: the scenario's)")
      ->check(kFiniteNumber)
      ->check(CLI::Range(0LL, 2147483647LL));
  sub->add_option("--hold-ticks", req->hold_ticks, "periods the last command is held without a new one, then the "
                                                   "valves vent")->check(kFiniteNumber)
      ->check(CLI::Range(0, 100000));
  sub->add_option("--session-timeout-ticks", req->session_timeout_ticks,
                  "periods without a command after which the session ends and another client may say hello; at "
                  "least --hold-ticks (default: 1000, or the hold if longer)")
      ->check(kFiniteNumber)
      ->check(CLI::Range(0, 1000000));
  sub->add_option("--key", req->key_file, "authenticate every frame with HMAC-SHA256 and the key in FILE (64 hex "
                                          "digits, mode 0600; docs/protocol.md); run must be given the same key")
      ->type_name("FILE");
  sub->add_flag("--json", req->json, "print the counters as one JSON object at the end");
  sub->add_option("--cpu", req->cpu, "the serving thread pinned to this CPU (one of those this process may use, "
                                     "leaving another; for run --cpu give run a different one)")
      ->type_name("N");
  sub->add_flag("--no-rt", [req](std::int64_t) { req->realtime = false; },
                "do not ask for locked memory and a real-time priority (SCHED_FIFO 79)");
  reg.on(sub, [req] { return cmd_serve_sim(*req); });
}

}  // namespace softankle::apps
