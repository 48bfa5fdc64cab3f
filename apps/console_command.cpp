// softankle console: the therapist's console in the browser (docs/console.md).
#include <csignal>
#include <cstdio>
#include <atomic>
#include <chrono>
#include <thread>

#include "commands.hpp"
#include "softankle/console/console.hpp"
#include "validators.hpp"

namespace softankle::apps {
namespace {

std::atomic<bool> g_console_stop{false};
extern "C" void on_console_signal(int) { g_console_stop.store(true, std::memory_order_relaxed); }

int cmd_console(const console::ConsoleOptions& opt) {
  console::Console c(opt);
  // The first line of stdout is the page's address (scripts read it); the token, only when one is needed.
  std::printf("%s\n", c.url().c_str());
  if (!c.token().empty()) {
    std::printf("token: %s\n", c.token().c_str());
    std::printf("listening beyond loopback: every /api/ request needs this token (the URL above carries it)\n");
  }
  std::printf("softankle console: open the address above in a browser; Ctrl-C stops (protective stop, then exit)\n");
  if (opt.cpu >= 0) std::printf("the loop runs on CPU %d alone; keep the browser off it (docs/runtime.md)\n", opt.cpu);
  std::fflush(stdout);
  install_stop_signal_handler(on_console_signal);
  std::thread watcher([&c] {
    while (!g_console_stop.load(std::memory_order_relaxed)) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    c.shutdown();
  });
  c.serve();
  g_console_stop.store(true);
  watcher.join();
  std::fprintf(stderr, "softankle console: stopped\n");
  return 0;
}

}  // namespace

void add_console_command(CLI::App& app, Registry& reg) {
  static console::ConsoleOptions opt;
  CLI::App* sub = app.add_subcommand(
      "console", "the therapist's console: a web page for patients, assessments and sessions (docs/console.md)");
  sub->add_option("--data", opt.data_dir, "the clinic's data folder (default $XDG_DATA_HOME/softankle)");
  sub->add_option("--listen", opt.listen, "HOST:PORT to serve on (default 127.0.0.1:8080; beyond loopback a token "
                                          "is printed and needed)");
  sub->add_option("--backend", opt.backend, "sim (the simulated robot and patient) or udp://HOST:PORT");
  sub->add_option("--subject", opt.subject, "the simulated patient (config/subjects.yaml, 1 to 5)");
  sub->add_option("--patient-strength", opt.simulated_strength,
                  "the simulated patient's voluntary strength (0 to 1; default config/subjects.yaml's)");
  sub->add_option("--comm-timeout-ms", opt.comm_timeout_ms, "the I/O link's watchdog (2 to 20 ms)");
  sub->add_option("--web", opt.web_dir, "the console's pages (default: the installed ones)");
  sub->add_option("--page-timeout-s", opt.page_timeout_s,
                  "pause the session when its page sent no heartbeat for this long (0.3 to 10 s; default 1)")
      ->check(CLI::Range(0.3, 10.0));
  sub->add_flag("!--no-realtime", opt.realtime_setup, "do not ask for mlockall and SCHED_FIFO");
  sub->add_option("--cpu", opt.cpu, kCpuHelp)->type_name("N");
  reg.on(sub, [] { return cmd_console(opt); });
}

}  // namespace softankle::apps
