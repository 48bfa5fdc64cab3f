// The console's server over a real socket (docs/console.md): its API, its door (token, other origins, other hosts,
// paths out of its folder, oversized requests) and the page-lost rule on a session of the simulated robot in real
// time. The browser's side is tests/console/browser_test.py.
#include <gtest/gtest.h>
#include <sched.h>

#include <atomic>
#include <set>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <thread>

#include <nlohmann/json.hpp>

#include "softankle/console/console.hpp"
#include "softankle/runtime/loop.hpp"
#include "softankle/session/database.hpp"
#include "support/temp_dir.hpp"

// Last: <resolv.h>'s _res macro breaks Eigen's headers included after it.
#include <httplib.h>
#undef _res

namespace softankle::console {
namespace {

using nlohmann::json;

struct Served {
  test::TempDir dir{"softankle-console"};
  std::unique_ptr<Console> console;
  std::thread thread;
  explicit Served(const std::string& listen = "127.0.0.1:0", double page_timeout_s = 1.0, double abandon_s = 60.0,
                  int cpu = -1) {
    ConsoleOptions o;
    o.data_dir = dir.str();
    o.listen = listen;
    o.page_timeout_s = page_timeout_s;
    o.abandon_s = abandon_s;
    o.realtime_setup = false;
    // Without a real-time priority, on a 2-core machine busy with other tests: the comm watchdog at its widest
    // (20 ms), so that a scheduling stall does not stop a session the test watches (CI once saw 6 stale frames).
    o.comm_timeout_ms = 20.0;
    o.cpu = cpu;
    console = std::make_unique<Console>(o);
    thread = std::thread([this] { console->serve(); });
  }
  ~Served() {
    console->shutdown();
    thread.join();
  }
  httplib::Client client() const {
    httplib::Client c("127.0.0.1", console->port());
    c.set_connection_timeout(2, 0);
    c.set_read_timeout(5, 0);
    return c;
  }
};

json body(const httplib::Result& r) { return json::parse(r->body); }

httplib::Result post(httplib::Client& c, const std::string& path, const json& b, httplib::Headers h = {}) {
  return c.Post(path.c_str(), h, b.dump(), "application/json");
}

json patient(const std::string& code) {
  return {{"code", code}, {"side", "left"}, {"mass_kg", 72}, {"height_m", 1.75}, {"rom_plantarflexion_deg", 40}};
}

TEST(Console, ServesItsPageAndStatus) {
  Served s;
  auto c = s.client();
  auto page = c.Get("/");
  ASSERT_TRUE(page);
  EXPECT_EQ(page->status, 200);
  EXPECT_NE(page->body.find("<html"), std::string::npos);
  auto st = c.Get("/api/status");
  ASSERT_TRUE(st);
  ASSERT_EQ(st->status, 200);
  const json j = body(st);
  EXPECT_EQ(j["robot_state"], "ready");
  EXPECT_EQ(j["supervisor"]["state"], "ok");
  EXPECT_TRUE(j["session"].is_null());
  EXPECT_EQ(s.console->token(), "");
  EXPECT_EQ(s.console->url(), "http://127.0.0.1:" + std::to_string(s.console->port()) + "/");
}

TEST(Console, NoPathLeavesItsFolder) {
  Served s;
  auto c = s.client();
  for (const char* path : {"/../CMakeLists.txt", "/%2e%2e/CMakeLists.txt", "/..%2fCMakeLists.txt",
                           "/vendor/../../CMakeLists.txt", "/%2E%2E%2F%2E%2E%2Fetc%2Fpasswd", "/package.json",
                           "/node_modules/uplot/package.json", "//etc/passwd", "/index.html%00.js"}) {
    auto r = c.Get(path);
    ASSERT_TRUE(r) << path;
    EXPECT_TRUE(r->status == 404 || r->status == 400) << path << " -> " << r->status;
    EXPECT_EQ(r->body.find("project("), std::string::npos) << path;
    EXPECT_EQ(r->body.find("root:"), std::string::npos) << path;
  }
}

TEST(Console, PatientsAddEditSearchWithTheFieldsProblems) {
  Served s;
  auto c = s.client();
  auto r = post(c, "/api/patients", patient("P001"));
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 201) << r->body;
  EXPECT_EQ(body(r)["side"], "left");
  EXPECT_DOUBLE_EQ(body(r)["limit_plantarflexion_deg"].get<double>(), 30.0);  // 80 % of 40, within the reach
  // The same code again.
  r = post(c, "/api/patients", patient("P001"));
  EXPECT_EQ(r->status, 409);
  // Bad values: every problem, each with its field.
  json bad = patient("P002");
  bad["mass_kg"] = 500;
  bad["limit_inversion_deg"] = 80;
  bad["height_m"] = "tall";
  r = post(c, "/api/patients", bad);
  ASSERT_EQ(r->status, 400);
  std::set<std::string> fields;
  json answer = body(r);
  for (const auto& p : answer["problems"]) fields.insert(p["field"].get<std::string>());
  EXPECT_TRUE(fields.count("height_m")) << r->body;  // not a number: found before the ranges are checked
  bad["height_m"] = 1.7;
  r = post(c, "/api/patients", bad);
  ASSERT_EQ(r->status, 400);
  fields.clear();
  answer = body(r);
  for (const auto& p : answer["problems"]) fields.insert(p["field"].get<std::string>());
  EXPECT_EQ(fields, (std::set<std::string>{"mass_kg", "limit_inversion_deg"})) << r->body;
  EXPECT_NE(body(r)["problems"][0]["expected"].get<std::string>(), "");
  r = post(c, "/api/patients", json{{"code", "P003"}, {"side", "right"}, {"mass_kg", 60}, {"height_m", 1.6},
                                   {"favourite_colour", "blue"}});
  ASSERT_EQ(r->status, 400);
  EXPECT_EQ(body(r)["problems"][0]["field"], "favourite_colour");
  // Edit.
  r = c.Put("/api/patients/P001", json{{"notes", "left ankle sprain"}, {"peak_speed_deg_s", 20}}.dump(),
            "application/json");
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(body(r)["notes"], "left ankle sprain");
  EXPECT_DOUBLE_EQ(body(r)["peak_speed_deg_s"].get<double>(), 20.0);
  EXPECT_DOUBLE_EQ(body(r)["mass_kg"].get<double>(), 72.0);
  r = c.Put("/api/patients/P001", json{{"code", "P009"}}.dump(), "application/json");
  EXPECT_EQ(r->status, 400);
  r = c.Put("/api/patients/NOBODY", json{{"notes", "x"}}.dump(), "application/json");
  EXPECT_EQ(r->status, 404);
  // Search and a patient's page.
  ASSERT_EQ(post(c, "/api/patients", patient("Q777"))->status, 201);
  r = c.Get("/api/patients?search=sprain");
  ASSERT_EQ(body(r)["patients"].size(), 1u);
  EXPECT_EQ(body(r)["patients"][0]["code"], "P001");
  r = c.Get("/api/patients/P001");
  ASSERT_EQ(r->status, 200);
  EXPECT_TRUE(body(r)["sessions"].empty());
  EXPECT_EQ(c.Get("/api/patients/NOBODY")->status, 404);
}

TEST(Console, RefusesOtherOriginsOtherHostsNonJsonAndOversizedRequests) {
  Served s;
  auto c = s.client();
  const std::string own = "http://127.0.0.1:" + std::to_string(s.console->port());
  auto r = post(c, "/api/patients", patient("P001"), {{"Origin", "http://evil.example"}});
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 403);
  r = post(c, "/api/estop", json::object(), {{"Origin", "http://evil.example"}});
  EXPECT_EQ(r->status, 403);
  r = c.Post("/api/patients", patient("P001").dump(), "text/plain");  // a form another site could send
  EXPECT_EQ(r->status, 415);
  r = c.Get("/api/status", {{"Host", "attacker.example:80"}});  // DNS rebinding
  EXPECT_EQ(r->status, 403);
  r = post(c, "/api/patients", patient("P001"), {{"Origin", own}});
  EXPECT_EQ(r->status, 201) << r->body;
  json big = patient("P004");
  big["notes"] = std::string(64 * 1024, 'x');
  r = post(c, "/api/patients", big);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 413);
  // Nothing of the refused requests was stored.
  const session::Database db(s.dir.str());
  EXPECT_EQ(db.patients().size(), 1u);
}

TEST(Console, BeyondLoopbackEveryApiRequestNeedsTheToken) {
  Served s("0.0.0.0:0");
  const std::string token = s.console->token();
  ASSERT_EQ(token.size(), 32u);
  EXPECT_NE(s.console->url().find("?token=" + token), std::string::npos);
  auto c = s.client();
  EXPECT_EQ(c.Get("/api/status")->status, 401);
  EXPECT_EQ(c.Get("/api/status", {{"X-Softankle-Token", std::string(32, '0')}})->status, 401);
  EXPECT_EQ(post(c, "/api/estop", json::object())->status, 401);
  EXPECT_EQ(c.Get("/api/status", {{"X-Softankle-Token", token}})->status, 200);
  EXPECT_EQ(c.Get(("/api/status?token=" + token).c_str())->status, 200);
  EXPECT_EQ(c.Get("/")->status, 200);  // the page itself, which then sends the token
  // Two consoles beyond loopback get different tokens.
  Served other("0.0.0.0:0");
  EXPECT_NE(other.console->token(), token);
}

TEST(Console, BadOptionsAreErrors) {
  test::TempDir d("softankle-console");
  ConsoleOptions o;
  o.data_dir = d.str();
  o.listen = "localhost";
  EXPECT_THROW(Console{o}, Error);
  o.listen = "127.0.0.1:99999";
  EXPECT_THROW(Console{o}, Error);
  o.listen = "127.0.0.1:0";
  o.subject = 9;
  EXPECT_THROW(Console{o}, Error);
  o.subject = 1;
  o.cpu = CPU_SETSIZE + 5;
  EXPECT_THROW(Console{o}, Error);
  o.cpu = -1;
  o.web_dir = d.str();  // no pages there
  EXPECT_THROW(Console{o}, Error);
}

// --cpu N: every thread the console starts (the web server's, the stream's) stays off the loop's CPU; the thread
// that made the console gets its CPUs back when the console is gone.
TEST(Console, ALoopCpuKeepsTheConsolesOwnThreadsOffIt) {
  const std::vector<int> before = runtime::thread_cpus();
  if (before.size() < 2) GTEST_SKIP() << "one CPU: none to give the loop alone";
  const int cpu = before.back();
  std::set<std::string> older;
  for (const auto& e : std::filesystem::directory_iterator("/proc/self/task")) older.insert(e.path().filename());
  {
    Served s("127.0.0.1:0", 1.0, 60.0, cpu);
    auto c = s.client();
    auto st = c.Get("/api/status");  // the server's pool is up
    ASSERT_TRUE(st);
    int started = 0;
    for (const auto& e : std::filesystem::directory_iterator("/proc/self/task")) {
      if (older.count(e.path().filename()) != 0) continue;
      cpu_set_t set;
      CPU_ZERO(&set);
      if (sched_getaffinity(static_cast<pid_t>(std::stol(e.path().filename())), sizeof set, &set) != 0) continue;
      ++started;
      EXPECT_FALSE(CPU_ISSET(cpu, &set)) << "thread " << e.path().filename() << " may run on the loop's CPU";
    }
    EXPECT_GE(started, 3) << "the serving thread, the stream's pump and the server's pool";
  }
  EXPECT_EQ(runtime::thread_cpus(), before);
}

TEST(Console, SessionStartRefusesValuesOutsideThePatientsAndTheProtocolsRanges) {
  Served s;
  auto c = s.client();
  ASSERT_EQ(post(c, "/api/patients", patient("P001"))->status, 201);
  json b{{"client", "page-1"}, {"patient", "P001"}, {"protocol", "passive-rom"}};
  for (const auto& [field, value] : std::vector<std::pair<std::string, json>>{
           {"range_fraction", 1.5}, {"range_fraction", 0.0}, {"repetitions", 0}, {"peak_speed_deg_s", 200},
           {"assistance_level", 0.5}, {"peak_speed_deg_s", "fast"}}) {
    json x = b;
    x[field] = value;
    auto r = post(c, "/api/session/start", x);
    ASSERT_EQ(r->status, 400) << field << " " << value.dump() << " " << r->body;
    EXPECT_EQ(body(r)["problems"][0]["field"], field) << r->body;
  }
  // Faster than the patient's peak speed (30 deg/s) but within the protocol's range: the plan refuses it.
  json fast = b;
  fast["peak_speed_deg_s"] = 45;
  auto r = post(c, "/api/session/start", fast);
  EXPECT_EQ(r->status, 400) << r->body;
  for (const char* p : {"../config/robot", "/etc/passwd", "no-such-protocol"}) {
    json x = b;
    x["protocol"] = p;
    EXPECT_EQ(post(c, "/api/session/start", x)->status, 400) << p;
  }
  json nobody = b;
  nobody["patient"] = "NOBODY";
  EXPECT_EQ(post(c, "/api/session/start", nobody)->status, 400);
  EXPECT_EQ(post(c, "/api/session/start", json{{"patient", "P001"}})->status, 400);
  // Nothing was recorded or moved.
  const session::Database db(s.dir.str());
  EXPECT_TRUE(db.sessions(db.patient("P001").id).empty());
  EXPECT_EQ(post(c, "/api/session/pause", json{{"client", "page-1"}})->status, 409);
}

json status(httplib::Client& c) { return body(c.Get("/api/status")); }

// Waits up to `s` seconds for pred(status).
template <typename Pred>
bool wait_for(httplib::Client& c, double s, Pred pred) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(s);
  while (std::chrono::steady_clock::now() < end) {
    if (pred(status(c))) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

// A session that the machine itself stalled before the test saw what it waits for: the supervisor stopped it, as it
// must (a real-time loop without a real-time priority, on a 2-core machine that ctest -j2 keeps busy: CI saw a
// comm-watchdog of 21 stale frames against the widest limit, 20).
bool stalled_by_the_machine(const json& last) {
  if (last.is_null() || last.value("status", "") != "aborted") return false;
  const std::string rule = last.value("rule", "");
  return rule == "comm-watchdog" || rule == "loop-overrun";
}

// One run of the lost-page test below; *stalled (and nothing more checked) when the machine stalled the session.
void lost_page_run(bool* stalled) {
  Served s("127.0.0.1:0", 0.5);
  auto c = s.client();
  const auto machine_stalled = [&] {
    const json st = status(c);
    *stalled = st["session"].is_null() && stalled_by_the_machine(st["last"]);
    if (*stalled) std::fprintf(stderr, "the machine stalled the session (%s): once more\n", st["last"].dump().c_str());
    return *stalled;
  };
  ASSERT_EQ(post(c, "/api/patients", patient("P001"))->status, 201);
  std::jthread heart([&](const std::stop_token& stop) {  // joined however the test ends
    auto hc = s.client();
    while (!stop.stop_requested()) {
      post(hc, "/api/heartbeat", json{{"client", "page-1"}});
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  });
  auto r = post(c, "/api/session/start", json{{"client", "page-1"}, {"patient", "P001"}, {"protocol", "passive-rom"},
                                             {"repetitions", 1}, {"range_fraction", 0.3}});
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(post(c, "/api/session/start", json{{"client", "page-1"}, {"patient", "P001"}, {"protocol", "passive-rom"}})
                ->status,
            409);
  ASSERT_TRUE(wait_for(c, 10, [](const json& j) { return j["robot_state"] == "moving"; })) << status(c).dump();
  // While the page beats, the session runs.
  std::this_thread::sleep_for(std::chrono::milliseconds(800));
  if (machine_stalled()) return;
  EXPECT_EQ(status(c)["robot_state"], "moving");
  // The page goes: paused, on its path, with the reason.
  heart.request_stop();
  heart.join();
  const auto lost = std::chrono::steady_clock::now();
  ASSERT_TRUE(wait_for(c, 3, [](const json& j) { return j["robot_state"] == "paused" || j["session"].is_null(); }))
      << status(c).dump();
  if (machine_stalled()) return;
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - lost).count();
  EXPECT_GE(took, 0.3);  // not before the timeout
  EXPECT_EQ(status(c)["session"]["paused_reason"], "page-lost");
  // Another page resumes it and watches it from now on.
  ASSERT_EQ(post(c, "/api/heartbeat", json{{"client", "page-2"}})->status, 200);
  ASSERT_EQ(post(c, "/api/session/resume", json{{"client", "page-2"}})->status, 200);
  std::jthread heart2([&](const std::stop_token& stop) {
    auto hc = s.client();
    while (!stop.stop_requested()) {
      post(hc, "/api/heartbeat", json{{"client", "page-2"}});
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  });
  EXPECT_TRUE(wait_for(c, 3, [](const json& j) { return j["robot_state"] == "moving" || j["session"].is_null(); }))
      << status(c).dump();
  if (machine_stalled()) return;
  // The e-stop: confirmed by the supervisor, and the session aborted by it.
  r = post(c, "/api/estop", json::object());
  ASSERT_EQ(r->status, 200);
  EXPECT_EQ(body(r)["confirmed"], true) << r->body;
  EXPECT_EQ(body(r)["supervisor"], "estop");
  ASSERT_TRUE(wait_for(c, 20, [](const json& j) { return j["session"].is_null() && !j["last"].is_null(); }))
      << status(c).dump();
  heart2.request_stop();
  heart2.join();
  const json last = status(c)["last"];
  EXPECT_EQ(last["status"], "aborted") << last.dump();
  EXPECT_EQ(last["rule"], "estop") << last.dump();
  const session::Database db(s.dir.str());
  const auto sessions = db.sessions(db.patient("P001").id);
  ASSERT_EQ(sessions.size(), 1u);
  EXPECT_EQ(sessions[0].status, session::SessionStatus::kAborted);
  EXPECT_EQ(sessions[0].rule, "estop");
}

TEST(Console, ALostPagePausesTheSessionAnotherResumesItAndTheEstopAbortsIt) {
  constexpr int kStallAttempts = 3;  // runs in all, when the machine stalls one
  for (int attempt = 1; attempt <= kStallAttempts; ++attempt) {
    bool stalled = false;
    lost_page_run(&stalled);
    if (!stalled || HasFatalFailure()) return;
  }
  ADD_FAILURE() << "the machine stalled the session in each of " << kStallAttempts << " runs";
}

TEST(Console, ASessionWhosePageNeverComesBackIsStopped) {
  constexpr int kStallAttempts = 3;  // runs in all, when the machine stalls one
  for (int attempt = 1; attempt <= kStallAttempts; ++attempt) {
    Served s("127.0.0.1:0", 0.3, 1.0);
    auto c = s.client();
    ASSERT_EQ(post(c, "/api/patients", patient("P001"))->status, 201);
    auto r = post(c, "/api/session/start", json{{"client", "page-1"}, {"patient", "P001"}, {"protocol", "passive-rom"}});
    ASSERT_EQ(r->status, 200) << r->body;
    // No heartbeat ever: paused once the loop runs, then stopped a second later.
    const bool paused = wait_for(c, 10, [](const json& j) {
      return j["robot_state"] == "paused" || (j["session"].is_null() && !j["last"].is_null());
    });
    ASSERT_TRUE(paused) << status(c).dump();
    if (attempt < kStallAttempts && status(c)["session"].is_null() && stalled_by_the_machine(status(c)["last"])) {
      std::fprintf(stderr, "the machine stalled the session (%s): once more\n", status(c)["last"].dump().c_str());
      continue;
    }
    ASSERT_TRUE(wait_for(c, 15, [](const json& j) { return j["session"].is_null() && !j["last"].is_null(); }))
        << status(c).dump();
    const json last = status(c)["last"];
    EXPECT_EQ(last["paused_reason"], "page-lost") << last.dump();
    EXPECT_EQ(last["status"], "stopped") << last.dump();
    EXPECT_NE(last["detail"].get<std::string>().find("no page came back"), std::string::npos) << last.dump();
    return;
  }
}

}  // namespace
}  // namespace softankle::console
