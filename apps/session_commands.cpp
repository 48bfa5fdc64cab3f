// patient add|list|show|edit, session run: the clinic's side of softankle (docs/sessions.md).
#include <fmt/format.h>
#include <signal.h>

#include <atomic>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <optional>

#include "commands.hpp"
#include "validators.hpp"
#include "softankle/session/assessment.hpp"
#include "softankle/session/database.hpp"
#include "softankle/session/progress.hpp"
#include "softankle/session/session.hpp"

namespace softankle::apps {

namespace {

using session::Patient;

// The options of a patient that add and edit share (session::PatientChanges); edit changes only what is given.
struct PatientOptions {
  std::string code;
  std::optional<std::string> side;
  session::PatientChanges changes;

  void declare(CLI::App* sub, bool adding) {
    sub->add_option("--code", code, "the patient's pseudonymous code (1-32 of A-Z a-z 0-9 - _; no name needed)")
        ->required(adding);
    auto* s = sub->add_option("--side", side, "the foot on the platform")->check(CLI::IsMember({"left", "right"}));
    if (adding) s->required();
    auto num = [&](const char* name, std::optional<double>& v, const char* what) {
      return sub->add_option(name, v, what)->check(kFiniteNumber);
    };
    auto* m = num("--mass-kg", changes.mass_kg, "body mass [kg] (20 to 250)");
    auto* h = num("--height-m", changes.height_m, "body height [m] (1 to 2.3)");
    if (adding) {
      m->required();
      h->required();
    }
    num("--foot-length-m", changes.foot_length_m, "heel to toe [m] (0.15 to 0.35; default 0.152 x height, Winter)");
    const auto& names = session::direction_names();
    for (int i = 0; i < 4; ++i) {
      num(fmt::format("--rom-{}-deg", names[i]).c_str(), changes.rom[i],
          fmt::format("passive range of motion, {} [deg] (0 to 90; default {})", names[i],
                      session::AnatomicalRange{}[i])
              .c_str());
    }
    for (int i = 0; i < 4; ++i) {
      num(fmt::format("--limit-{}-deg", names[i]).c_str(), changes.limit[i],
          fmt::format("the therapist's limit, {} [deg] (within the ROM and the robot's reach; default 80 % of "
                      "the ROM, within the reach)",
                      names[i])
              .c_str());
    }
    num("--peak-speed-deg-s", changes.peak_speed_deg_s, "the therapist's peak speed [deg/s] (1 to 60; default 30)");
    num("--peak-assistance-nm", changes.peak_assistance_nm,
        "the therapist's peak assistance torque [N m] (0 to 30; default 10)");
    num("--peak-interaction-nm", changes.peak_interaction_nm,
        "the supervisor's interaction-torque budget for this patient [N m] (5 to 40; default 25)");
    sub->add_option("--notes", changes.notes, "free text (at most 4000 characters; no names)");
  }

  void apply(Patient* p, bool adding) {
    if (side) {
      session::Side sd = session::Side::kRight;
      session::parse_side(*side, &sd);
      changes.side = sd;
    }
    changes.apply(p, adding);
  }
};

nlohmann::json range_json(const session::AnatomicalRange& r) {
  nlohmann::json j;
  for (int i = 0; i < 4; ++i) j[session::direction_names()[i]] = r[i];
  return j;
}

nlohmann::json patient_json(const Patient& p) {
  return {{"code", p.code},
          {"side", session::to_string(p.side)},
          {"mass_kg", p.mass_kg},
          {"height_m", p.height_m},
          {"foot_length_m", p.foot_length_m},
          {"rom_deg", range_json(p.rom)},
          {"limits", {{"range_deg", range_json(p.limits.range)},
                      {"peak_speed_deg_s", p.limits.peak_speed_deg_s},
                      {"peak_assistance_nm", p.limits.peak_assistance_nm},
                      {"peak_interaction_nm", p.limits.peak_interaction_nm}}},
          {"notes", p.notes},
          {"created_at", p.created_at},
          {"updated_at", p.updated_at}};
}

nlohmann::json session_json(const session::SessionRecord& s) {
  nlohmann::json j{{"id", s.id},           {"protocol", s.protocol},   {"status", session::to_string(s.status)},
                   {"started_at", s.started_at}, {"ended_at", s.ended_at}, {"backend", s.backend},
                   {"detail", s.detail},   {"directory", s.directory}, {"log", s.log_file}};
  if (!s.rule.empty()) j["rule"] = s.rule;
  if (s.simulated_subject) j["simulated_subject"] = *s.simulated_subject;
  j["metrics"] = nlohmann::json::parse(s.metrics_json, nullptr, false);
  return j;
}

void print_patient(const Patient& p) {
  fmt::print("{} ({} foot), {:g} kg, {:g} m, foot {:.3f} m\n", p.code, session::to_string(p.side), p.mass_kg,
             p.height_m, p.foot_length_m);
  const auto& names = session::direction_names();
  fmt::print("  {:<16}{:>10}{:>10}\n", "direction", "ROM", "limit");
  for (int i = 0; i < 4; ++i) fmt::print("  {:<16}{:>8.1f} °{:>8.1f} °\n", names[i], p.rom[i], p.limits.range[i]);
  fmt::print("  peak speed {:g} °/s, peak assistance {:g} N m, interaction budget {:g} N m\n",
             p.limits.peak_speed_deg_s, p.limits.peak_assistance_nm, p.limits.peak_interaction_nm);
  if (!p.notes.empty()) fmt::print("  notes: {}\n", p.notes);
}

// ---- session run: signals ----------------------------------------------------------------------------------------
// SIGINT / SIGTERM: protective stop (ramp and vent); SIGUSR1: the emergency stop (latched by the supervisor);
// SIGTSTP (Ctrl-Z): pause; SIGCONT: resume. `softankle session pause|resume|stop|estop` sends them. Atomic stores
// only (async-signal-safe).
std::atomic<runtime::Loop*> g_session_loop{nullptr};
std::atomic<bool> g_session_stop{false};
std::atomic<bool> g_session_estop{false};
std::atomic<bool> g_session_pause{false};

extern "C" void on_session_signal(int sig) {
  runtime::Loop* l = g_session_loop.load(std::memory_order_relaxed);
  if (sig == SIGUSR1) {
    g_session_estop.store(true, std::memory_order_relaxed);
    if (l != nullptr) l->set_estop(true);
    return;
  }
  if (sig == SIGTSTP || sig == SIGCONT) {
    g_session_pause.store(sig == SIGTSTP, std::memory_order_relaxed);
    if (l != nullptr) l->set_paused(sig == SIGTSTP);
    return;
  }
  g_session_stop.store(true, std::memory_order_relaxed);
  if (l != nullptr) l->request_stop();
}

// `session pause|resume|stop|estop`: the signal to the process running the session.
int cmd_session_control(const std::string& data_dir, const std::string& code, const std::string& what, bool json) {
  session::Database db(data_dir);
  std::int64_t patient_id = 0;
  if (!code.empty()) patient_id = db.patient(code).id;
  std::vector<session::SessionRecord> running;
  for (auto& s : db.running_sessions()) {
    if (patient_id == 0 || s.patient_id == patient_id) running.push_back(std::move(s));
  }
  if (running.empty()) {
    throw Error(Problem{db.file(), "", "", "", 0,
                        "no session is running" + (code.empty() ? std::string() : " for patient " + code)});
  }
  if (running.size() > 1 && code.empty()) {
    throw Error(Problem{"", "--patient", "", "the patient whose session is meant", 0,
                        fmt::format("{} sessions are running", running.size())});
  }
  const int sig = what == "pause" ? SIGTSTP : what == "resume" ? SIGCONT : what == "estop" ? SIGUSR1 : SIGTERM;
  const auto& s = running.front();
  if (s.pid <= 0 || ::kill(static_cast<pid_t>(s.pid), sig) != 0) {
    throw Error(Problem{db.file(), "", "", "", 0, fmt::format("cannot signal the process of session {}", s.id)});
  }
  if (json) {
    std::puts(nlohmann::json{{"session_id", s.id}, {"sent", what}, {"pid", s.pid}}.dump().c_str());
  } else {
    fmt::print("session {}: {} sent\n", s.id, what);
  }
  return 0;
}

int cmd_session_run(const session::SessionRequest& req, bool json) {
  install_signal_handler(on_session_signal, {SIGINT, SIGTERM, SIGUSR1, SIGTSTP, SIGCONT});
  session::SessionHooks hooks;
  hooks.on_start = [](runtime::Loop& loop) {
    g_session_loop.store(&loop, std::memory_order_relaxed);
    if (g_session_estop.load(std::memory_order_relaxed)) loop.set_estop(true);
    if (g_session_pause.load(std::memory_order_relaxed)) loop.set_paused(true);
    if (g_session_stop.load(std::memory_order_relaxed)) loop.request_stop();
  };
  hooks.on_end = [] { g_session_loop.store(nullptr, std::memory_order_relaxed); };
  if (!json) {
    hooks.on_message = [](const std::string& m) { std::fprintf(stderr, "session: %s\n", m.c_str()); };
  }
  const session::SessionOutcome out = session::run_session(req, hooks);
  const int rc = out.record.status == session::SessionStatus::kAborted ? 1 : 0;
  if (json) {
    std::puts(out.json.c_str());
    return rc;
  }
  const auto& m = out.metrics;
  fmt::print("session {} ({}) for {}: {}{}\n", out.record.id, out.record.protocol, req.patient,
             session::to_string(out.record.status), out.record.rule.empty() ? "" : " by " + out.record.rule);
  fmt::print("  {}\n", out.record.detail);
  fmt::print("  ran {:.1f} of {:.1f} s, {} repetitions planned; RMS error {:.2f}° dorsi/plantar, {:.2f}° inv/ev, "
             "max {:.2f}°\n",
             m.duration_s, m.planned_s, m.repetitions_planned, m.rms_error_deg[0], m.rms_error_deg[1],
             m.max_error_deg);
  fmt::print("  reached: dorsiflexion {:.1f}°, plantarflexion {:.1f}°, inversion {:.1f}°, eversion {:.1f}°\n",
             m.reached.dorsiflexion_deg, m.reached.plantarflexion_deg, m.reached.inversion_deg, m.reached.eversion_deg);
  fmt::print("  log: {}\n", out.record.log_file);
  return rc;
}

}  // namespace

void add_session_commands(CLI::App& app, Registry& reg) {
  static std::string data_dir;
  static bool json = false;
  auto data_option = [&](CLI::App* sub) {
    sub->add_option("--data", data_dir,
                    "the data folder (default $XDG_DATA_HOME/softankle, else ~/.local/share/softankle)");
  };

  CLI::App* patient = app.add_subcommand("patient", "the patients' records: add, list, show, edit");
  patient->require_subcommand(1);

  static PatientOptions add_opts;
  CLI::App* add = patient->add_subcommand("add", "add a patient");
  data_option(add);
  add_opts.declare(add, true);
  add->add_flag("--json", json, "print the stored patient as JSON");
  reg.on(add, [] {
    Patient p;
    p.code = add_opts.code;
    add_opts.apply(&p, /*adding=*/true);
    session::Database db(data_dir);
    const Patient stored = db.add_patient(p);
    if (json) {
      std::puts(patient_json(stored).dump(2).c_str());
    } else {
      fmt::print("added patient {} to {}\n", stored.code, db.file());
      print_patient(stored);
    }
    return 0;
  });

  static PatientOptions edit_opts;
  CLI::App* edit = patient->add_subcommand("edit", "change a patient's values (only those given)");
  data_option(edit);
  edit->add_option("CODE", edit_opts.code, "the patient's code")->required();
  edit_opts.declare(edit, false);
  edit->remove_option(edit->get_option("--code"));
  edit->add_flag("--json", json, "print the stored patient as JSON");
  reg.on(edit, [] {
    session::Database db(data_dir);
    Patient p = db.patient(edit_opts.code);
    edit_opts.apply(&p, /*adding=*/false);
    const Patient stored = db.update_patient(p);
    if (json) {
      std::puts(patient_json(stored).dump(2).c_str());
    } else {
      print_patient(stored);
    }
    return 0;
  });

  static std::string search;
  CLI::App* list = patient->add_subcommand("list", "list the patients");
  data_option(list);
  list->add_option("--search", search, "only codes or notes that contain this");
  list->add_flag("--json", json, "as JSON");
  reg.on(list, [] {
    session::Database db(data_dir);
    const auto ps = db.patients(search);
    if (json) {
      nlohmann::json j = nlohmann::json::array();
      for (const auto& p : ps) {
        nlohmann::json e = patient_json(p);
        e["sessions"] = db.sessions(p.id).size();
        j.push_back(e);
      }
      std::puts(j.dump(2).c_str());
      return 0;
    }
    if (ps.empty()) fmt::print("no patients{} in {}\n", search.empty() ? "" : " matching " + search, db.file());
    for (const auto& p : ps) {
      fmt::print("{:<20} {:<5} {:>6.1f} kg {:>5.2f} m  {} sessions\n", p.code, session::to_string(p.side), p.mass_kg,
                 p.height_m, db.sessions(p.id).size());
    }
    return 0;
  });

  static std::string show_code;
  CLI::App* show = patient->add_subcommand("show", "a patient's record, sessions and assessments");
  data_option(show);
  show->add_option("CODE", show_code, "the patient's code")->required();
  show->add_flag("--json", json, "as JSON");
  reg.on(show, [] {
    session::Database db(data_dir);
    const Patient p = db.patient(show_code);
    const auto sessions = db.sessions(p.id);
    const auto assessments = db.assessments(p.id);
    if (json) {
      nlohmann::json j = patient_json(p);
      j["sessions"] = nlohmann::json::array();
      for (const auto& s : sessions) j["sessions"].push_back(session_json(s));
      j["assessments"] = nlohmann::json::array();
      for (const auto& a : assessments) {
        j["assessments"].push_back({{"id", a.id},
                                    {"kind", a.kind},
                                    {"at", a.at},
                                    {"result", nlohmann::json::parse(a.result_json, nullptr, false)}});
      }
      std::puts(j.dump(2).c_str());
      return 0;
    }
    print_patient(p);
    fmt::print("  sessions: {}\n", sessions.size());
    for (const auto& s : sessions) {
      fmt::print("    {:>4} {} {:<16} {}{}\n", s.id, s.started_at, s.protocol, session::to_string(s.status),
                 s.rule.empty() ? "" : " (" + s.rule + ")");
    }
    fmt::print("  assessments: {}\n", assessments.size());
    return 0;
  });

  // ---- session
  CLI::App* sess = app.add_subcommand("session", "training sessions");
  sess->require_subcommand(1);
  static session::SessionRequest run_req;
  CLI::App* run = sess->add_subcommand(
      "run", "run a protocol for a patient (Ctrl-C: protective stop; Ctrl-Z: pause; session pause|resume|stop|estop)");
  run->add_option("PROTOCOL", run_req.protocol, "a protocol file, or a shipped one's name (passive-rom, ...)")
      ->required();
  run->add_option("--patient", run_req.patient, "the patient's code")->required();
  data_option(run);
  run->add_option("--backend", run_req.backend, "sim (the simulated robot and patient) or udp://HOST:PORT");
  run->add_option("--subject", run_req.subject, "the simulated patient (config/subjects.yaml, 1 to 5)")
      ->check(CLI::Range(1, 5));
  run->add_flag("--fast", run_req.fast, "simulated time, as fast as possible (sim backend)");
  run->add_option("--cpu", run_req.cpu, kCpuHelp)->type_name("N");
  run->add_option("--patient-strength", run_req.simulated_strength,
                  "the simulated patient's voluntary strength, a fraction of a healthy peak (0 to 1; default "
                  "config/subjects.yaml's)")
      ->check(kFiniteNumber);
  run->add_option("--comm-timeout-ms", run_req.comm_timeout_ms, "the I/O link's watchdog (2 to 20 ms)")
      ->check(kFiniteNumber);
  run->add_option("--range-fraction", run_req.adjust.range_fraction,
                  "of the therapist's limit in each direction moved (0.1 to 1; default the protocol's)");
  run->add_option("--speed-deg-s", run_req.adjust.peak_speed_deg_s,
                  "fastest motion (1 to 60 deg/s, at most the patient's; default the protocol's)");
  run->add_option("--repetitions", run_req.adjust.repetitions, "full cycles after the warm-up (1 to 500)");
  run->add_option("--assistance-level", run_req.adjust.assistance_level,
                  "assist-as-needed: the initial assistance level (within the protocol's levels, 0 to 1)");
  run->add_flag("--json", json, "print the outcome as JSON");
  reg.on(run, [] {
    run_req.data_dir = data_dir;
    return cmd_session_run(run_req, json);
  });
  // ---- progress
  static std::string progress_patient, progress_out;
  static bool progress_overwrite = false;
  CLI::App* prog = app.add_subcommand("progress", "a patient's course: ROM, stiffness, tracking (PNG and Markdown)");
  prog->add_option("--patient", progress_patient, "the patient's code")->required();
  data_option(prog);
  prog->add_option("--out", progress_out, "the output folder (new or empty; --overwrite to reuse)")->required();
  prog->add_flag("--overwrite", progress_overwrite, "replace what an earlier progress wrote there");
  prog->add_flag("--json", json, "print the series as JSON");
  reg.on(prog, [] {
    const auto r = session::write_progress(data_dir, progress_patient, progress_out, progress_overwrite);
    if (json) {
      std::puts(r.json.c_str());
      return 0;
    }
    fmt::print("{}\n", r.markdown_path);
    for (const auto& f : r.figures) fmt::print("{}\n", f);
    for (const auto& n : r.notes) fmt::print("  note: {}\n", n);
    return 0;
  });

  // ---- assess
  CLI::App* assess = app.add_subcommand("assess", "assessments: the patient's range of motion and passive stiffness");
  assess->require_subcommand(1);
  static session::AssessRequest assess_req;
  for (const char* kind : {"rom", "stiffness"}) {
    const bool rom = std::string(kind) == "rom";
    CLI::App* a = assess->add_subcommand(
        kind, rom ? "range of motion: outward along each direction until the patient resists (threshold) or the limit"
                  : "passive stiffness: slow sweeps through the therapist's range, torque against angle, fitted");
    a->add_option("--patient", assess_req.run.patient, "the patient's code")->required();
    data_option(a);
    a->add_option("--backend", assess_req.run.backend, "sim (the simulated robot and patient) or udp://HOST:PORT");
    a->add_option("--subject", assess_req.run.subject, "the simulated patient (config/subjects.yaml, 1 to 5)")
        ->check(CLI::Range(1, 5));
    a->add_flag("--fast", assess_req.run.fast, "simulated time, as fast as possible (sim backend)");
    a->add_option("--comm-timeout-ms", assess_req.run.comm_timeout_ms, "the I/O link's watchdog (2 to 20 ms)")
        ->check(kFiniteNumber);
    a->add_option("--controller", assess_req.controller, "the controller (default: abs-smc for rom, pid for stiffness)")
        ->check(CLI::IsMember({"abs-smc", "bs-smc", "pid"}));
    a->add_option("--speed-deg-s", assess_req.speed_deg_s,
                  rom ? "speed outward [deg/s] (1 to 10; default 5)" : "sweep speed [deg/s] (1 to 10; default 5)")
        ->check(kFiniteNumber);
    if (rom) {
      a->add_option("--threshold-nm", assess_req.threshold_nm,
                    "resistance torque that ends a direction [N m] (0.5 to 10; default 2)")
          ->check(kFiniteNumber);
      a->add_flag("--update-patient", assess_req.update_patient,
                  "store the measured ROM as the patient's (the limits held inside it)");
    } else {
      a->add_option("--sweeps", assess_req.sweeps, "full sweeps per axis (1 to 5; default 2)");
    }
    a->add_flag("--json", json, "print the result as JSON");
    reg.on(a, [rom] {
      assess_req.run.data_dir = data_dir;
      install_stop_signal_handler(on_session_signal);
      session::SessionHooks hooks;
      hooks.on_start = [](runtime::Loop& loop) {
        g_session_loop.store(&loop, std::memory_order_relaxed);
        if (g_session_stop.load(std::memory_order_relaxed)) loop.request_stop();
      };
      hooks.on_end = [] { g_session_loop.store(nullptr, std::memory_order_relaxed); };
      if (rom) {
        const auto r = session::assess_rom(assess_req, hooks);
        if (json) {
          std::puts(r.json.c_str());
        } else {
          fmt::print("ROM assessment of {} (session {}): {}\n  {}\n", assess_req.run.patient, r.session_id,
                     session::to_string(r.status), r.detail);
          for (int i = 0; i < 4; ++i) {
            fmt::print("  {:<16}{:>7.1f} °  at {:.2f} N m ({}){}\n", session::direction_names()[i], r.rom_deg[i],
                       r.torque_nm[i], r.ended_by[i],
                       r.truth_rom_deg ? fmt::format("   model: {:.1f} °", (*r.truth_rom_deg)[i]) : "");
          }
        }
        return r.status == session::SessionStatus::kAborted ? 1 : 0;
      }
      const auto r = session::assess_stiffness(assess_req, hooks);
      if (json) {
        std::puts(r.json.c_str());
      } else {
        fmt::print("stiffness assessment of {} (session {}): {}\n  {}\n", assess_req.run.patient, r.session_id,
                   session::to_string(r.status), r.detail);
        const char* names[2] = {"dorsi-plantarflexion", "inversion-eversion"};
        for (int k = 0; k < 2; ++k) {
          const auto& f = r.axis[k];
          fmt::print("  {:<22} K = {:.2f} N m/rad (95 % {:.2f} to {:.2f}), R² {:.4f}{}\n", names[k],
                     f.stiffness_nm_per_rad, f.ci95[0], f.ci95[1], f.r_squared,
                     f.truth_stiffness_nm_per_rad ? fmt::format("; simulated: {:.2f} (ankle {:.2f} + strap)",
                                                                *f.truth_stiffness_nm_per_rad,
                                                                *f.model_stiffness_nm_per_rad)
                                   : "");
        }
      }
      return r.status == session::SessionStatus::kAborted ? 1 : 0;
    });
  }

  static std::string control_patient;
  for (const char* what : {"pause", "resume", "stop", "estop"}) {
    const std::string help = std::string(what) == "pause"    ? "pause the running session (the path slows to rest)"
                             : std::string(what) == "resume" ? "resume a paused session"
                             : std::string(what) == "stop"   ? "stop the running session (protective: ramp and vent)"
                                                             : "emergency stop of the running session (latched)";
    CLI::App* c = sess->add_subcommand(what, help);
    data_option(c);
    c->add_option("--patient", control_patient, "the patient whose session is meant (when several run)");
    c->add_flag("--json", json, "as JSON");
    const std::string w = what;
    reg.on(c, [w] { return cmd_session_control(data_dir, control_patient, w, json); });
  }
}

}  // namespace softankle::apps
