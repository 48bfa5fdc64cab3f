#include "softankle/console/console.hpp"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <optional>
#include <random>
#include <sstream>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "api_json.hpp"
#include "softankle/config/loader.hpp"
#include "softankle/config/protocol.hpp"
#include "softankle/core/error.hpp"
#include "softankle/runtime/loop.hpp"
#include "softankle/runtime/supervisor.hpp"
#include "softankle/session/assessment.hpp"
#include "softankle/session/progress.hpp"
#include "softankle/session/session.hpp"
#include "stream.hpp"

// Last: it brings <resolv.h>, whose _res macro breaks Eigen's headers included after it.
#include <httplib.h>
#undef _res

namespace softankle::console {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

std::string default_web_dir() {
  if (const char* env = std::getenv("SOFTANKLE_WEB_DIR"); env != nullptr && *env != '\0') return env;
  std::error_code ec;
#ifdef SOFTANKLE_SOURCE_DIR
  const fs::path source = fs::path(SOFTANKLE_SOURCE_DIR) / "web";
  if (fs::is_regular_file(source / "index.html", ec)) return source.string();
#endif
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return (exe.parent_path() / ".." / "share" / "softankle" / "web").lexically_normal().string();
}

bool is_loopback(const std::string& host) {
  return host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
}

namespace {

// ---- the pages: every file of the web folder read once at start; a request names one of them or gets 404, so no
// path (.., %2e%2e, a symlink) can reach anything else.
struct StaticFile {
  std::string content, type;
};

const char* content_type(const fs::path& p) {
  const std::string ext = p.extension().string();
  if (ext == ".html") return "text/html; charset=utf-8";
  if (ext == ".js") return "text/javascript; charset=utf-8";
  if (ext == ".css") return "text/css; charset=utf-8";
  if (ext == ".svg") return "image/svg+xml";
  if (ext == ".png") return "image/png";
  if (ext == ".ico") return "image/x-icon";
  return "application/octet-stream";
}

std::string read_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::map<std::string, StaticFile> load_pages(const std::string& dir, std::vector<std::string>* notes) {
  std::map<std::string, StaticFile> files;
  std::error_code ec;
  if (!fs::is_regular_file(fs::path(dir) / "index.html", ec)) {
    throw Error(Problem{dir, "--web", dir, "the console's pages (a folder with index.html)", 0,
                        "no index.html there"});
  }
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (!e.is_regular_file() || e.is_symlink()) continue;
    const std::string name = e.path().filename().string();
    if (name.rfind("package", 0) == 0 || name[0] == '.') continue;
    files["/" + name] = StaticFile{read_file(e.path()), content_type(e.path())};
  }
  // uPlot: installed under web/vendor/, in a checkout from npm's node_modules (scripts/install-deps.sh).
  for (const char* v : {"uPlot.iife.min.js", "uPlot.min.css"}) {
    fs::path p = fs::path(dir) / "vendor" / v;
    if (!fs::is_regular_file(p, ec)) p = fs::path(dir) / "node_modules" / "uplot" / "dist" / v;
    if (fs::is_regular_file(p, ec)) {
      files[std::string("/vendor/") + v] = StaticFile{read_file(p), content_type(p)};
    } else {
      notes->push_back(fmt::format("{} not found under {} (run scripts/install-deps.sh): the page draws no plots", v,
                                   dir));
    }
  }
  files["/"] = files["/index.html"];
  return files;
}

std::string random_token() {
  std::random_device rd;  // getrandom(2)
  std::string t;
  for (int i = 0; i < 4; ++i) t += fmt::format("{:08x}", rd());
  return t;
}

bool same_token(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned char d = 0;
  for (std::size_t i = 0; i < a.size(); ++i) d = static_cast<unsigned char>(d | (a[i] ^ b[i]));
  return d == 0;
}

void reply(httplib::Response& res, int status, const json& body) {
  res.status = status;
  res.set_content(body.dump(), "application/json");
}

double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

const char* supervisor_words(const std::string& state) {
  if (state == "ok") return "All clear";
  if (state == "limiting") return "Limiting the command";
  if (state == "stopping") return "Stopping: the valves ramp down";
  if (state == "estop") return "STOPPED: emergency stop";
  return "STOPPED: a safety rule tripped";
}

// A protocol the page may name: one of the shipped files (never a path).
bool shipped_protocol(const std::string& name) {
  if (name.empty() || name.size() > 64) return false;
  for (const char c : name) {
    if (!((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '-')) return false;
  }
  std::error_code ec;
  return fs::is_regular_file(fs::path(config::default_protocol_dir()) / (name + ".yaml"), ec);
}

// `softankle progress --json`'s series as the page plots them: ROM per direction, tracking per session, stiffness.
json progress_for_page(const json& p) {
  json rom = json::array(), tracking = json::array(), stiffness = json::array();
  for (const auto& r : p["rom"]) {
    json e{{"at", r["at"]}};
    for (const auto& d : session::direction_names()) e[d + "_deg"] = r["rom_deg"].value(d, 0.0);
    rom.push_back(e);
  }
  for (const auto& s : p["sessions"]) {
    if (!s.contains("rms_error_deg")) continue;
    tracking.push_back({{"session", s["id"]},
                        {"at", s["started_at"]},
                        {"rms_error_deg", {s["rms_error_deg"].value("dorsi_plantarflexion", 0.0),
                                           s["rms_error_deg"].value("inversion_eversion", 0.0)}}});
  }
  for (const auto& s : p["stiffness"]) {
    stiffness.push_back({{"at", s["at"]},
                         {"dorsi_plantarflexion_nm_per_rad", s["dorsi_plantarflexion_nm_per_rad"]},
                         {"inversion_eversion_nm_per_rad", s["inversion_eversion_nm_per_rad"]}});
  }
  return {{"rom", rom}, {"tracking", tracking}, {"stiffness", stiffness}};
}

}  // namespace

// ---- one job: a session or an assessment, on its own thread
struct Job {
  std::string kind;       // "session", "rom", "stiffness"
  std::string patient, protocol, client;
  session::Side side = session::Side::kRight;
  std::int64_t session_id = 0;
  std::string status = "starting";  // starting, running, completed, stopped, aborted, failed
  std::string detail, rule;
  double approach_s = 0.0, planned_s = 0.0;
  int repetitions = 0;
  std::vector<double> repetition_end_s;
  std::string paused_reason;  // "", "operator", "page-lost"
  Clock::time_point paused_at{};
  runtime::Loop* loop = nullptr;  // between on_start and on_end
  bool estop_pending = false;     // an e-stop before the loop existed
  bool estop_sent = false;        // the e-stop was pressed on this job
  bool done = false;
  std::thread thread;
};

struct Console::Impl {
  ConsoleOptions opt;
  std::string host, token;
  int port = 0;
  std::map<std::string, StaticFile> pages;
  httplib::Server server;
  std::mutex db_mu;
  std::unique_ptr<session::Database> db;

  runtime::LogRing ring{1024};
  detail::StreamTap tap{ring, 20};  // 50 Hz of a 1 kHz loop
  detail::Broadcast broadcast{256};
  std::atomic<int> streams{0};

  std::mutex job_mu;  // guards job and last; the loop thread takes it only in on_start / on_end, outside the cycle
  std::unique_ptr<Job> job;
  json last = nullptr;
  std::map<std::string, Clock::time_point> heartbeats;  // client -> last seen (under job_mu)

  std::atomic<bool> stopping{false};
  std::mutex serve_mu;  // serve() and shutdown() may race: a stop before the listener runs must still end it
  bool shut_down = false, serve_entered = false;
  std::atomic<bool> serve_returned{false};
  std::unique_ptr<runtime::CpuReservation> cpu_reservation;  // before any thread of the console's starts
  std::thread pump;
  std::once_flag shut;

  // ---------------------------------------------------------------------------------------------------- status
  // Under job_mu.
  json job_json(const Job& j) const {
    json s{{"id", j.session_id == 0 ? json(nullptr) : json(j.session_id)},
           {"kind", j.kind},
           {"patient", j.patient},
           {"protocol", j.protocol},
           {"status", j.status},
           {"paused_reason", j.paused_reason},
           {"detail", j.detail},
           {"rule", j.rule},
           {"t_s", nullptr},
           {"planned_s", j.planned_s > 0 ? json(j.planned_s) : json(nullptr)},
           {"time_left_s", nullptr},
           {"repetition", nullptr},
           {"repetitions", j.repetitions > 0 ? json(j.repetitions) : json(nullptr)}};
    if (j.loop != nullptr) {
      const runtime::LiveStatus& live = j.loop->live();
      const double path_t = live.path_t_s.load(std::memory_order_relaxed);
      s["t_s"] = live.t_s.load(std::memory_order_relaxed);
      if (live.paused.load(std::memory_order_relaxed)) s["status"] = "paused";
      if (live.stopping.load(std::memory_order_relaxed)) s["status"] = "stopping";
      if (j.planned_s > 0) s["time_left_s"] = std::max(0.0, j.planned_s - path_t);
      if (j.repetitions > 0) {
        const double t = path_t - j.approach_s;
        int rep = 1;
        for (const double e : j.repetition_end_s) rep += t >= e ? 1 : 0;
        s["repetition"] = std::min(rep, static_cast<int>(j.repetition_end_s.size()));
      }
    }
    return s;
  }

  json status_json() {
    std::lock_guard<std::mutex> lock(job_mu);
    std::string robot = "ready", robot_text = "Ready: nothing moves, the valves are vented";
    std::string sup = "ok", rule;
    json sess = nullptr;
    if (job && !job->done) {
      sess = job_json(*job);
      robot = "starting";
      robot_text = "Starting: bringing the robot up";
      if (job->loop != nullptr) {
        const runtime::LiveStatus& live = job->loop->live();
        const auto safety = static_cast<runtime::SafetyState>(live.safety_state.load(std::memory_order_relaxed));
        // Not LiveStatus::fault: its text is the supervisor's buffer, written on the loop's thread without a barrier
        // the web side could wait for. The rule that tripped is in `last` once the job is recorded.
        const std::uint32_t clips = tap.take_clips();
        if (safety != runtime::SafetyState::kOk) {
          sup = job->estop_sent ? "estop" : safety == runtime::SafetyState::kRampDown ? "stopping" : "fault";
          rule = job->estop_sent ? "estop" : "";
          robot = "stopped";
          robot_text = "Stopped by the safety supervisor";
        } else if (live.stopping.load(std::memory_order_relaxed)) {
          sup = "stopping";
          robot = "stopping";
          robot_text = "Stopping: the valves ramp down and vent";
        } else if (live.paused.load(std::memory_order_relaxed)) {
          robot = "paused";
          robot_text = job->paused_reason == "page-lost"
                           ? "Paused: the console lost the page that ran the session; press Resume to continue"
                           : "Paused: holding the foot on its path";
        } else {
          robot = "moving";
          robot_text = fmt::format("Moving: {} for patient {}", job->kind == "session" ? job->protocol
                                                                   : job->kind == "rom" ? "range-of-motion assessment"
                                                                                        : "stiffness assessment",
                                   job->patient);
        }
        if (sup == "ok" && clips != 0) sup = "limiting";
      }
    }
    json words{{"state", sup}, {"rule", rule},
               {"text", rule.empty() ? std::string(supervisor_words(sup))
                                     : fmt::format("{} ({})", supervisor_words(sup), rule)}};
    const session::RobotLimits robot_limits;
    json range;
    for (int i = 0; i < 4; ++i) range[session::direction_names()[i] + "_deg"] = robot_limits.range[i];
    return {{"robot_state", robot},
            {"robot_text", robot_text},
            {"supervisor", words},
            {"session", sess},
            {"last", last},
            {"stream", {{"dropped", ring.dropped()}, {"clients", streams.load()}}},
            {"robot", {{"range", range},
                       {"peak_speed_deg_s", robot_limits.peak_speed_deg_s},
                       {"peak_assistance_nm", robot_limits.peak_assistance_nm},
                       {"peak_interaction_nm", robot_limits.peak_interaction_nm}}}};
  }

  // ------------------------------------------------------------------------------------- the pump and the watchdog
  // Drains the loop's ring into the broadcast, publishes the status at 5 Hz, and pauses a job whose page is gone.
  void pump_main() {
    std::vector<runtime::LogRecord> batch(256);
    auto next_status = Clock::now();
    session::Side side = session::Side::kRight;
    while (!stopping.load()) {
      const std::size_t n = ring.pop(batch.data(), batch.size());
      if (n > 0) {
        double loop_now = -1.0;  // the loop's time now: each sample's age [s]
        {
          std::lock_guard<std::mutex> lock(job_mu);
          if (job) side = job->side;
          if (job && job->loop != nullptr) loop_now = job->loop->live().t_s.load(std::memory_order_relaxed);
        }
        const double wall_ms = std::chrono::duration<double, std::milli>(
                                   std::chrono::system_clock::now().time_since_epoch()).count();
        std::string events;
        for (std::size_t i = 0; i < n; ++i) events += sample_event(batch[i], side, loop_now, wall_ms);
        broadcast.publish(std::move(events));
      }
      if (Clock::now() >= next_status) {
        next_status += std::chrono::milliseconds(200);
        broadcast.publish("event: status\ndata: " + status_json().dump() + "\n\n");
      }
      watch_pages();
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }

  static std::string sample_event(const runtime::LogRecord& r, session::Side side, double loop_now, double wall_ms) {
    const session::AnatomicalPose a = session::to_anatomical(side, Vec2(r.q[0], r.q[1]));
    const session::AnatomicalPose d = session::to_anatomical(side, Vec2(r.q_d[0], r.q_d[1]));
    const double mirror = side == session::Side::kLeft ? -1.0 : 1.0;
    // Torques in anatomical order [plantarflexion (phi), inversion (theta, mirrored for a left foot)].
    const auto anat = [&](const std::array<double, 2>& t) { return json::array({t[1], mirror * t[0]}); };
    json j{{"t_s", r.t_s},
           {"desired", {{"plantarflexion_deg", d.plantarflexion_deg}, {"inversion_deg", d.inversion_deg}}},
           {"actual", {{"plantarflexion_deg", a.plantarflexion_deg}, {"inversion_deg", a.inversion_deg}}},
           {"error_deg", std::max(std::abs(d.plantarflexion_deg - a.plantarflexion_deg),
                                  std::abs(d.inversion_deg - a.inversion_deg))},
           {"pressure_bar", {r.p[0] / 1e5, r.p[1] / 1e5, r.p[2] / 1e5}},
           {"robot_torque_nm", anat(r.tau)},
           {"patient_torque_nm", anat(r.tau_d_hat)}};
    if (r.has_truth) j["patient_torque_true_nm"] = anat(r.tau_human);
    // For the page's latency figure: the sample's age when sent (loop clock) and when it was sent (wall clock).
    j["age_ms"] = loop_now >= r.t_s ? (loop_now - r.t_s) * 1e3 : 0.0;
    j["wall_ms"] = wall_ms;
    return "event: sample\ndata: " + j.dump() + "\n\n";
  }

  void watch_pages() {
    std::lock_guard<std::mutex> lock(job_mu);
    if (!job || job->loop == nullptr || job->done) return;
    const auto hb = heartbeats.find(job->client);
    const double quiet = hb == heartbeats.end() ? 1e9 : seconds_since(hb->second);
    if (job->paused_reason.empty() && quiet > opt.page_timeout_s) {
      job->loop->set_paused(true);
      job->paused_reason = "page-lost";
      job->paused_at = Clock::now();
    } else if (job->paused_reason == "page-lost" && seconds_since(job->paused_at) > opt.abandon_s) {
      job->loop->request_stop();
      job->detail = fmt::format("no page came back within {:g} s of losing it: stopped", opt.abandon_s);
    }
  }

  // ----------------------------------------------------------------------------------------------------- jobs
  session::SessionHooks hooks_for(Job* j) {
    session::SessionHooks h;
    h.tap = &tap;
    h.on_start = [this, j](runtime::Loop& loop) {
      std::lock_guard<std::mutex> lock(job_mu);
      j->loop = &loop;
      j->status = "running";
      if (j->estop_pending) loop.set_estop(true);
      std::lock_guard<std::mutex> dblock(db_mu);
      for (const auto& s : db->running_sessions()) {
        if (s.pid == static_cast<std::int64_t>(::getpid())) j->session_id = s.id;
      }
    };
    h.on_end = [this, j] {
      std::lock_guard<std::mutex> lock(job_mu);
      j->loop = nullptr;
    };
    return h;
  }

  session::SessionRequest base_request(const std::string& patient) const {
    session::SessionRequest r;
    r.data_dir = opt.data_dir;
    r.patient = patient;
    r.backend = opt.backend;
    r.subject = opt.subject;
    r.simulated_strength = opt.simulated_strength;
    r.comm_timeout_ms = opt.comm_timeout_ms;
    r.realtime_setup = opt.realtime_setup;
    r.cpu = opt.cpu;
    return r;
  }

  // Starts `work` on a job's thread; 409 when one runs. Under nothing; takes job_mu.
  bool launch(std::unique_ptr<Job> j, std::function<void(Job*)> work, json* out) {
    std::lock_guard<std::mutex> lock(job_mu);
    if (job && !job->done) return false;
    if (job && job->thread.joinable()) job->thread.join();
    j->estop_pending = false;
    heartbeats[j->client] = Clock::now();
    Job* raw = j.get();
    job = std::move(j);
    raw->thread = std::thread([this, raw, work = std::move(work)] {
      std::string status, detail, rule;
      try {
        work(raw);
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> l(job_mu);
        raw->status = "failed";
        raw->detail = e.what();
      }
      std::lock_guard<std::mutex> l(job_mu);
      raw->done = true;
      raw->loop = nullptr;
      last = job_json(*raw);
    });
    *out = job_json(*raw);
    return true;
  }

  void finish(Job* j, const session::SessionRecord& rec) {
    std::lock_guard<std::mutex> l(job_mu);
    j->session_id = rec.id;
    j->status = session::to_string(rec.status);
    if (j->detail.empty()) j->detail = rec.detail;
    j->rule = rec.rule;
  }

  void start_session(const httplib::Request& req, httplib::Response& res) {
    const json b = json::parse(req.body, nullptr, false);
    if (!b.is_object() || !b.contains("client") || !b["client"].is_string() || !b.contains("patient") ||
        !b["patient"].is_string() || !b.contains("protocol") || !b["protocol"].is_string()) {
      return reply(res, 400, {{"error", "the body must be JSON with client, patient and protocol (text)"}});
    }
    session::SessionRequest r = base_request(b["patient"].get<std::string>());
    const std::string protocol = b["protocol"].get<std::string>();
    if (!shipped_protocol(protocol)) {
      return reply(res, 400, detail::problems_json(Error(Problem{"", "protocol", protocol, "a shipped protocol's name"})));
    }
    r.protocol = protocol;
    std::vector<Problem> problems;
    const auto num = [&](const char* key, auto* out) {
      if (!b.contains(key) || b[key].is_null()) return;
      if (!b[key].is_number()) {
        problems.push_back(Problem{"", key, b[key].dump().substr(0, 40), "a number"});
        return;
      }
      *out = b[key].get<typename std::decay_t<decltype(*out)>::value_type>();
    };
    num("range_fraction", &r.adjust.range_fraction);
    num("peak_speed_deg_s", &r.adjust.peak_speed_deg_s);
    num("repetitions", &r.adjust.repetitions);
    num("assistance_level", &r.adjust.assistance_level);
    if (!problems.empty()) return reply(res, 400, detail::problems_json(Error(std::move(problems))));
    auto j = std::make_unique<Job>();
    j->kind = "session";
    j->patient = r.patient;
    j->protocol = protocol;
    j->client = b["client"].get<std::string>();
    try {  // the checks run_session makes, before anything moves: the page gets them beside its fields
      session::Patient p;
      {
        std::lock_guard<std::mutex> lock(db_mu);
        p = db->patient(r.patient);
      }
      config::Protocol pr = config::load_protocol(config::resolve_protocol(protocol));
      session::adjust_protocol(r.adjust, &pr);
      const session::ExercisePlan plan = session::plan_exercise(pr, p);
      j->side = p.side;
      j->approach_s = pr.approach_s;
      j->planned_s = pr.approach_s + plan.duration_s;
      j->repetitions = plan.repetitions;
      j->repetition_end_s = plan.repetition_end_s;
    } catch (const Error& e) {
      json pj = detail::problems_json(e);
      for (auto& p : pj["problems"]) {  // the page's names of the adjustments
        if (p["field"] == "speed_deg_s") p["field"] = "peak_speed_deg_s";
        if (p["field"] == "motion.peak_speed_deg_s") p["field"] = "peak_speed_deg_s";
      }
      return reply(res, 400, pj);
    }
    json out;
    const bool ok = launch(std::move(j),
                           [this, r](Job* job_) {
                             const session::SessionOutcome o = session::run_session(r, hooks_for(job_));
                             finish(job_, o.record);
                           },
                           &out);
    if (!ok) return reply(res, 409, {{"error", "a session is running: stop it first"}});
    reply(res, 200, {{"session", out}});
  }

  void start_assessment(const httplib::Request& req, httplib::Response& res) {
    const json b = json::parse(req.body, nullptr, false);
    if (!b.is_object() || !b.contains("client") || !b["client"].is_string() || !b.contains("patient") ||
        !b["patient"].is_string() || !b.contains("kind") || !b["kind"].is_string()) {
      return reply(res, 400, {{"error", "the body must be JSON with client, patient and kind (rom or stiffness)"}});
    }
    const std::string kind = b["kind"].get<std::string>();
    if (kind != "rom" && kind != "stiffness") {
      return reply(res, 400, detail::problems_json(Error(Problem{"", "kind", kind, "rom or stiffness"})));
    }
    session::AssessRequest a;
    a.run = base_request(b["patient"].get<std::string>());
    auto j = std::make_unique<Job>();
    j->kind = kind;
    j->patient = a.run.patient;
    j->protocol = kind == "rom" ? "range-of-motion assessment" : "stiffness assessment";
    j->client = b["client"].get<std::string>();
    try {
      std::lock_guard<std::mutex> lock(db_mu);
      j->side = db->patient(a.run.patient).side;
    } catch (const Error& e) {
      return reply(res, 404, detail::problems_json(e));
    }
    json out;
    const bool ok = launch(std::move(j),
                           [this, a, kind](Job* job_) {
                             const std::int64_t id = kind == "rom"
                                                         ? session::assess_rom(a, hooks_for(job_)).session_id
                                                         : session::assess_stiffness(a, hooks_for(job_)).session_id;
                             std::optional<session::SessionRecord> rec;
                             {
                               std::lock_guard<std::mutex> lock(db_mu);
                               rec = db->session(id);
                             }
                             if (rec) finish(job_, *rec);
                           },
                           &out);
    if (!ok) return reply(res, 409, {{"error", "a session is running: stop it first"}});
    reply(res, 200, {{"session", out}});
  }

  // pause / resume / stop: 409 when nothing runs.
  void control(const std::string& what, const httplib::Request& req, httplib::Response& res) {
    const json b = json::parse(req.body, nullptr, false);
    const std::string client = b.is_object() && b.contains("client") && b["client"].is_string()
                                   ? b["client"].get<std::string>()
                                   : std::string();
    std::lock_guard<std::mutex> lock(job_mu);
    if (!job || job->done || job->loop == nullptr) return reply(res, 409, {{"error", "no session is running"}});
    if (what == "pause") {
      job->loop->set_paused(true);
      job->paused_reason = "operator";
    } else if (what == "resume") {
      if (client.empty()) return reply(res, 400, {{"error", "resume needs the page's client id"}});
      job->client = client;  // the page that resumes watches the session from now on
      heartbeats[client] = Clock::now();
      job->loop->set_paused(false);
      job->paused_reason.clear();
    } else {
      job->loop->request_stop();
    }
    reply(res, 200, {{"session", job_json(*job)}});
  }

  // The e-stop: the loop's flag (read by the supervisor in its next cycle), then wait up to 100 ms to see it latched.
  void estop(httplib::Response& res) {
    const auto t0 = Clock::now();
    bool moving = false;
    {
      std::lock_guard<std::mutex> lock(job_mu);
      if (job && !job->done) {
        moving = true;
        job->estop_sent = true;
        if (job->loop != nullptr) job->loop->set_estop(true);
        else job->estop_pending = true;
      }
    }
    bool confirmed = !moving;
    while (moving && !confirmed && seconds_since(t0) < 0.1) {
      {
        std::lock_guard<std::mutex> lock(job_mu);
        if (!job || job->done || job->loop == nullptr) {
          confirmed = job && job->done;
        } else {
          const runtime::LiveStatus& live = job->loop->live();
          confirmed = live.safety_state.load() != static_cast<std::uint8_t>(runtime::SafetyState::kOk);
        }
      }
      if (!confirmed) std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
    reply(res, 200, {{"ok", true},
                     {"supervisor", moving ? "estop" : "idle"},
                     {"confirmed", confirmed},
                     {"elapsed_ms", seconds_since(t0) * 1e3}});
  }

  // ------------------------------------------------------------------------------------------------- patients
  void patient_problem(httplib::Response& res, const Error& e) {
    const std::string what = e.what();
    if (what.find("no patient") != std::string::npos || what.find("unknown patient") != std::string::npos) {
      return reply(res, 404, detail::problems_json(e));
    }
    if (what.find("already") != std::string::npos) return reply(res, 409, detail::problems_json(e));
    reply(res, 400, detail::problems_json(e));
  }

  void routes() {
    server.Get("/api/status", [this](const httplib::Request&, httplib::Response& res) {
      reply(res, 200, status_json());
    });
    server.Get("/api/patients", [this](const httplib::Request& req, httplib::Response& res) {
      const std::string search = req.has_param("search") ? req.get_param_value("search") : "";
      json list = json::array();
      std::lock_guard<std::mutex> lock(db_mu);
      for (const auto& p : db->patients(search)) list.push_back(detail::patient_json(p));
      reply(res, 200, {{"patients", list}});
    });
    server.Post("/api/patients", [this](const httplib::Request& req, httplib::Response& res) {
      const json b = json::parse(req.body, nullptr, false);
      try {
        std::string code;
        const session::PatientChanges c = detail::patient_changes(b, &code);
        session::Patient p;
        p.code = code;
        c.apply(&p, /*adding=*/true);
        std::lock_guard<std::mutex> lock(db_mu);
        if (db->find_patient(code)) {
          return reply(res, 409, detail::problems_json(Error(Problem{"", "code", code, "", 0,
                                                                     "a patient with this code exists already"})));
        }
        reply(res, 201, detail::patient_json(db->add_patient(p)));
      } catch (const Error& e) {
        patient_problem(res, e);
      }
    });
    server.Get(R"(/api/patients/([A-Za-z0-9_-]{1,32}))", [this](const httplib::Request& req, httplib::Response& res) {
      std::lock_guard<std::mutex> lock(db_mu);
      const auto p = db->find_patient(req.matches[1]);
      if (!p) return reply(res, 404, {{"error", "no patient " + std::string(req.matches[1])}});
      json sessions = json::array(), assessments = json::array();
      for (const auto& s : db->sessions(p->id)) sessions.push_back(detail::session_json(s));
      for (const auto& a : db->assessments(p->id)) assessments.push_back(detail::assessment_json(a));
      reply(res, 200, {{"patient", detail::patient_json(*p)}, {"sessions", sessions}, {"assessments", assessments}});
    });
    server.Put(R"(/api/patients/([A-Za-z0-9_-]{1,32}))", [this](const httplib::Request& req, httplib::Response& res) {
      const json b = json::parse(req.body, nullptr, false);
      try {
        std::string code = req.matches[1];
        const session::PatientChanges c = detail::patient_changes(b, &code);
        if (code != req.matches[1]) {
          throw Error(Problem{"", "code", code, std::string(req.matches[1]), 0, "a patient's code cannot change"});
        }
        std::lock_guard<std::mutex> lock(db_mu);
        const auto p0 = db->find_patient(code);
        if (!p0) return reply(res, 404, {{"error", "no patient " + code}});
        session::Patient p = *p0;
        c.apply(&p, /*adding=*/false);
        reply(res, 200, detail::patient_json(db->update_patient(p)));
      } catch (const Error& e) {
        patient_problem(res, e);
      }
    });
    server.Get(R"(/api/patients/([A-Za-z0-9_-]{1,32})/progress)",
               [this](const httplib::Request& req, httplib::Response& res) {
                 const std::string code = req.matches[1];
                 const std::string out = (fs::path(db->data_dir()) / "console" / "progress" / code).string();
                 try {
                   std::lock_guard<std::mutex> lock(db_mu);
                   const session::ProgressOutcome o = session::write_progress(db->data_dir(), code, out, true);
                   reply(res, 200, progress_for_page(json::parse(o.json)));
                 } catch (const Error& e) {
                   patient_problem(res, e);
                 }
               });
    server.Get("/api/protocols", [](const httplib::Request&, httplib::Response& res) {
      json list = json::array();
      std::vector<fs::path> files;
      std::error_code ec;
      for (const auto& e : fs::directory_iterator(config::default_protocol_dir(), ec)) {
        if (e.path().extension() == ".yaml") files.push_back(e.path());
      }
      std::sort(files.begin(), files.end());
      for (const auto& f : files) {
        try {
          const config::Protocol p = config::load_protocol(f.string());
          const bool sine = p.kind == config::ProtocolKind::kPaperSine;
          list.push_back({{"name", f.stem().string()},
                          {"title", p.name},
                          {"description", p.description},
                          {"kind", config::to_string(p.kind)},
                          {"axis", sine ? json(nullptr) : json(config::to_string(p.passive.axis))},
                          {"range_fraction", sine ? json(nullptr) : json(p.passive.range_fraction)},
                          {"peak_speed_deg_s", sine ? json(nullptr) : json(p.passive.peak_speed_deg_s)},
                          {"repetitions", sine ? json(nullptr) : json(p.passive.repetitions)},
                          {"initial_level", p.kind == config::ProtocolKind::kAssistAsNeeded
                                                ? json(p.assistance.initial_level)
                                                : json(nullptr)},
                          {"min_level", p.assistance.min_level},
                          {"max_level", p.assistance.max_level}});
        } catch (const Error&) {
          // a broken protocol file is not offered (softankle session run names its problems)
        }
      }
      reply(res, 200, {{"protocols", list}});
    });
    server.Post("/api/session/start", [this](const httplib::Request& q, httplib::Response& s) { start_session(q, s); });
    server.Post("/api/assess/start", [this](const httplib::Request& q, httplib::Response& s) { start_assessment(q, s); });
    for (const char* what : {"pause", "resume", "stop"}) {
      server.Post(std::string("/api/session/") + what,
                  [this, w = std::string(what)](const httplib::Request& q, httplib::Response& s) { control(w, q, s); });
    }
    server.Post("/api/estop", [this](const httplib::Request&, httplib::Response& s) { estop(s); });
    server.Post("/api/heartbeat", [this](const httplib::Request& req, httplib::Response& res) {
      const json b = json::parse(req.body, nullptr, false);
      if (!b.is_object() || !b.contains("client") || !b["client"].is_string() || b["client"].get<std::string>().empty() ||
          b["client"].get<std::string>().size() > 64) {
        return reply(res, 400, {{"error", "the body must be JSON with the page's client id (1 to 64 characters)"}});
      }
      std::lock_guard<std::mutex> lock(job_mu);
      if (heartbeats.size() > 256) {  // pages long gone
        for (auto it = heartbeats.begin(); it != heartbeats.end();) {
          it = seconds_since(it->second) > 10.0 ? heartbeats.erase(it) : std::next(it);
        }
      }
      heartbeats[b["client"].get<std::string>()] = Clock::now();
      reply(res, 200, json::object());
    });
    server.Get("/api/stream", [this](const httplib::Request&, httplib::Response& res) {
      if (streams.fetch_add(1) >= opt.max_streams) {
        streams.fetch_sub(1);
        return reply(res, 503, {{"error", fmt::format("at most {} live streams at once", opt.max_streams)}});
      }
      auto cursor = std::make_shared<std::uint64_t>(broadcast.next());
      res.set_header("Cache-Control", "no-cache");
      res.set_chunked_content_provider(
          "text/event-stream",
          [this, cursor](std::size_t, httplib::DataSink& sink) {
            std::string out;
            broadcast.read(cursor.get(), &out, 200);
            if (stopping.load() || broadcast.closed()) {
              sink.done();
              return true;
            }
            if (out.empty()) out = ": keep-alive\n\n";
            return sink.write(out.data(), out.size());
          },
          [this](bool) { streams.fetch_sub(1); });
    });
    server.Get(".*", [this](const httplib::Request& req, httplib::Response& res) {
      const auto f = pages.find(req.path);
      if (f == pages.end()) return reply(res, 404, {{"error", "not found"}});
      res.set_content(f->second.content, f->second.type.c_str());
      res.set_header("Cache-Control", "no-cache");
    });
    server.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
      return guard(req, res) ? httplib::Server::HandlerResponse::Unhandled : httplib::Server::HandlerResponse::Handled;
    });
    server.set_post_routing_handler([](const httplib::Request&, httplib::Response& res) {
      res.set_header("X-Content-Type-Options", "nosniff");
      res.set_header("X-Frame-Options", "DENY");
      res.set_header("Content-Security-Policy",
                     "default-src 'self'; script-src 'self' 'unsafe-inline'; style-src 'self' 'unsafe-inline'; "
                     "img-src 'self' data:");
    });
  }

  // The door: the Host a browser sent must be ours (DNS rebinding), a state-changing request must come from our own
  // origin (CSRF) as JSON, and beyond loopback every /api/ request carries the token. False: answered here.
  bool guard(const httplib::Request& req, httplib::Response& res) {
    const bool api = req.path.rfind("/api/", 0) == 0;
    if (!token.empty() && api) {
      const std::string given = req.has_header("X-Softankle-Token") ? req.get_header_value("X-Softankle-Token")
                                : req.has_param("token")              ? req.get_param_value("token")
                                                                      : std::string();
      if (!same_token(given, token)) {
        reply(res, 401, {{"error", "this console needs its access token (printed when it started)"}});
        return false;
      }
    }
    if (token.empty() && req.has_header("Host")) {
      const std::string h = req.get_header_value("Host");
      const std::string name = h.substr(0, h.rfind(':'));
      if (!is_loopback(name) && name != "[::1]") {
        reply(res, 403, {{"error", "this console answers only on its loopback address"}});
        return false;
      }
    }
    if (req.method != "GET" && req.method != "HEAD") {
      if (req.has_header("Origin")) {
        const std::string origin = req.get_header_value("Origin");
        const std::string own = "http://" + req.get_header_value("Host");
        if (origin != own) {
          reply(res, 403, {{"error", "refused: the request came from another site (" + origin + ")"}});
          return false;
        }
      }
      const std::string type = req.get_header_value("Content-Type");
      if (api && type.rfind("application/json", 0) != 0) {
        reply(res, 415, {{"error", "state-changing requests must be application/json"}});
        return false;
      }
    }
    return true;
  }

  void stop_all() {
    stopping.store(true);
    std::thread t;
    {
      std::lock_guard<std::mutex> lock(job_mu);
      if (job) {
        if (job->loop != nullptr) job->loop->request_stop();
        t = std::move(job->thread);
      }
    }
    // A job still setting up gets to its loop and is stopped there.
    while (t.joinable()) {
      {
        std::lock_guard<std::mutex> lock(job_mu);
        if (job->loop != nullptr) job->loop->request_stop();
        if (job->done) break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    if (t.joinable()) t.join();
    broadcast.close();
    if (pump.joinable()) pump.join();
    bool entered = false;
    {
      std::lock_guard<std::mutex> lock(serve_mu);
      shut_down = true;
      entered = serve_entered;
    }
    if (entered) {
      while (!server.is_running() && !serve_returned.load()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
      server.stop();
    }
  }
};

Console::Console(ConsoleOptions options) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.opt = std::move(options);
  const std::string& listen = m.opt.listen;
  const auto colon = listen.rfind(':');
  int port = -1;
  if (colon != std::string::npos && colon > 0) {
    try {
      std::size_t used = 0;
      port = std::stoi(listen.substr(colon + 1), &used);
      if (used != listen.size() - colon - 1) port = -1;
    } catch (const std::exception&) {
      port = -1;
    }
  }
  if (port < 0 || port > 65535) throw Error(Problem{"", "--listen", listen, "HOST:PORT (port 0 to 65535)"});
  m.host = listen.substr(0, colon);
  if (m.host.size() > 2 && m.host.front() == '[' && m.host.back() == ']') m.host = m.host.substr(1, m.host.size() - 2);
  if (experiment::backend_scheme(m.opt.backend) == "sim" && !(m.opt.subject >= 1 && m.opt.subject <= 5)) {
    throw Error(Problem{"", "--subject", fmt::format("{}", m.opt.subject), "1 to 5 (config/subjects.yaml)"});
  }
  if (experiment::backend_scheme(m.opt.backend).empty()) {
    throw Error(Problem{"", "--backend", m.opt.backend, "sim or udp://HOST:PORT"});
  }
  m.cpu_reservation = std::make_unique<runtime::CpuReservation>(m.opt.cpu);  // checks --cpu
  if (!is_loopback(m.host)) m.token = m.opt.token.empty() ? random_token() : m.opt.token;
  std::vector<std::string> notes;
  m.pages = load_pages(m.opt.web_dir.empty() ? default_web_dir() : m.opt.web_dir, &notes);
  for (const auto& n : notes) std::fprintf(stderr, "console: %s\n", n.c_str());
  m.db = std::make_unique<session::Database>(m.opt.data_dir);
  m.opt.data_dir = m.db->data_dir();
  m.server.new_task_queue = [] { return new httplib::ThreadPool(12); };
  m.server.set_payload_max_length(m.opt.max_body_bytes);
  m.server.set_read_timeout(5, 0);
  m.server.set_write_timeout(1, 0);  // a stalled browser loses its stream, not a server thread
  m.routes();
  if (port == 0) {
    m.port = m.server.bind_to_any_port(m.host);
    if (m.port <= 0) throw Error(Problem{"", "--listen", listen, "an address of this machine", 0, "cannot listen"});
  } else {
    if (!m.server.bind_to_port(m.host, port)) {
      throw Error(Problem{"", "--listen", listen, "a free port on an address of this machine", 0,
                          "cannot listen there (in use, or not this machine's address)"});
    }
    m.port = port;
  }
  m.pump = std::thread([&m] { m.pump_main(); });
}

Console::~Console() { shutdown(); }

std::string Console::url() const {
  const std::string host = impl_->host == "0.0.0.0" ? "127.0.0.1" : impl_->host;
  const std::string shown = host.find(':') != std::string::npos ? "[" + host + "]" : host;
  std::string u = fmt::format("http://{}:{}/", shown, impl_->port);
  if (!impl_->token.empty()) u += "?token=" + impl_->token;
  return u;
}
const std::string& Console::token() const { return impl_->token; }
int Console::port() const { return impl_->port; }

void Console::serve() {
  {
    std::lock_guard<std::mutex> lock(impl_->serve_mu);
    if (impl_->shut_down) return;
    impl_->serve_entered = true;
  }
  impl_->server.listen_after_bind();
  impl_->serve_returned.store(true);
}

void Console::shutdown() {
  std::call_once(impl_->shut, [this] { impl_->stop_all(); });
}

}  // namespace softankle::console
