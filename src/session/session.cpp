#include "softankle/session/session.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "softankle/config/loader.hpp"
#include "softankle/experiment/output.hpp"
#include "softankle/runtime/loop.hpp"
#include "interaction_script.hpp"
#include "recorded_run.hpp"

namespace softankle::session {

namespace fs = std::filesystem;

// ---- the log ----------------------------------------------------------------------------------------------------


SessionMetrics session_metrics(const std::string& log_csv, const ExercisePlan& plan, double approach_s, Side side) {
  SessionMetrics m;
  m.planned_s = approach_s + plan.duration_s;
  m.repetitions_planned = plan.repetitions;
  m.planned = plan.reached;
  m.reached = {0.0, 0.0, 0.0, 0.0};
  const auto c = read_log_columns(log_csv, {"t_s", "theta_deg", "phi_deg", "theta_d_deg", "phi_d_deg", "clip_flags"});
  const std::size_t n = c[0].size();
  m.cycles = n;
  double sum[2] = {0.0, 0.0};
  std::size_t used = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const double t = c[0][k];
    m.duration_s = std::max(m.duration_s, t);
    if (c[5][k] != 0.0) ++m.clipped_cycles;
    const AnatomicalPose q = to_anatomical(side, Vec2(deg2rad(c[1][k]), deg2rad(c[2][k])));
    const AnatomicalPose qd = to_anatomical(side, Vec2(deg2rad(c[3][k]), deg2rad(c[4][k])));
    m.reached.plantarflexion_deg = std::max(m.reached.plantarflexion_deg, q.plantarflexion_deg);
    m.reached.dorsiflexion_deg = std::max(m.reached.dorsiflexion_deg, -q.plantarflexion_deg);
    m.reached.inversion_deg = std::max(m.reached.inversion_deg, q.inversion_deg);
    m.reached.eversion_deg = std::max(m.reached.eversion_deg, -q.inversion_deg);
    if (t < approach_s || t > approach_s + plan.duration_s) continue;
    const double e0 = qd.plantarflexion_deg - q.plantarflexion_deg;
    const double e1 = qd.inversion_deg - q.inversion_deg;
    sum[0] += e0 * e0;
    sum[1] += e1 * e1;
    m.max_error_deg = std::max({m.max_error_deg, std::abs(e0), std::abs(e1)});
    ++used;
  }
  for (int i = 0; i < 2; ++i) m.rms_error_deg[i] = used > 0 ? std::sqrt(sum[i] / static_cast<double>(used)) : 0.0;
  return m;
}

namespace {

nlohmann::json range_json(const AnatomicalRange& r) {
  nlohmann::json j;
  for (int i = 0; i < 4; ++i) j[direction_names()[i]] = r[i];
  return j;
}

nlohmann::json metrics_json(const SessionMetrics& m) {
  return {{"duration_s", m.duration_s},
          {"planned_s", m.planned_s},
          {"repetitions_planned", m.repetitions_planned},
          {"rms_error_deg", {{"dorsi_plantarflexion", m.rms_error_deg[0]}, {"inversion_eversion", m.rms_error_deg[1]}}},
          {"max_error_deg", m.max_error_deg},
          {"reached_deg", range_json(m.reached)},
          {"planned_deg", range_json(m.planned)},
          {"cycles", m.cycles},
          {"clipped_cycles", m.clipped_cycles}};
}

// Folder name of a session: the patient's code and the UTC time to the millisecond, without ':' (portable).
std::string session_folder_name(const std::string& code) {
  std::string t = now_utc();
  t.erase(std::remove(t.begin(), t.end(), ':'), t.end());
  return code + "-" + t;
}

// The supervisor holds the patient's limits: the angle limits are the therapist's range (the supervisor's margin
// is taken off the range it is given, so it is given the range plus the margin), never beyond the robot's own
// limits; the desired speed is held to the patient's peak speed (10 % above it for the interpolation of the path),
// the measured speed to twice that (tracking transients), neither above the robot's.
void add_patient_limits(const Patient& p, runtime::SupervisorConfig* sc) {
  // The therapist's range is within the robot's reach (validate()), so it is the supervisor's range as it stands.
  const model::RangeOfMotion lim = session_rom(p);
  const double m = sc->angle_margin_rad;
  model::RangeOfMotion& r = sc->rom;
  r.inversion_rad = lim.inversion_rad + m;
  r.eversion_rad = lim.eversion_rad + m;
  r.plantarflexion_rad = lim.plantarflexion_rad + m;
  r.dorsiflexion_rad = lim.dorsiflexion_rad + m;
  const double v = deg2rad(p.limits.peak_speed_deg_s);
  sc->reference_speed_limit_rad_s = std::min(sc->reference_speed_limit_rad_s, 1.1 * v);
  sc->velocity_limit_rad_s = std::min(sc->velocity_limit_rad_s, 2.0 * v);
  sc->interaction_torque_budget_nm = p.limits.peak_interaction_nm;
  sc->disturbance_budget_nm = p.limits.peak_interaction_nm;
}

}  // namespace

namespace detail {

void check_request(const SessionRequest& req) {
  const bool sim = experiment::backend_scheme(req.backend) == "sim";
  std::vector<Problem> p;
  if (sim && !(req.subject >= 1 && req.subject <= 5)) {
    p.push_back(Problem{"", "--subject", fmt::format("{}", req.subject), "1 to 5 (config/subjects.yaml)"});
  }
  if (req.simulated_strength >= 0.0 && !sim) {
    p.push_back(Problem{"", "--patient-strength", fmt::format("{}", req.simulated_strength),
                        "the sim backend (it sets the simulated patient's strength)"});
  }
  if (!(req.simulated_strength < 0.0 || req.simulated_strength <= 1.0)) {
    p.push_back(Problem{"", "--patient-strength", fmt::format("{}", req.simulated_strength), "0 to 1"});
  }
  if (!p.empty()) throw Error(std::move(p));
  runtime::check_loop_cpu(req.cpu);
}

RecordedRun run_recorded(Database& db, const Patient& patient, const RunPieces& pieces, const SessionRequest& req,
                         const SessionHooks& hooks) {
  RecordedRun out;
  const bool sim = experiment::backend_scheme(req.backend) == "sim";
  out.dir = (fs::path(db.data_dir()) / "sessions" / session_folder_name(patient.code)).string();
  // Held until the outcome is recorded (finish()); its absence after a crash marks the session interrupted.
  out.lock = std::make_unique<SessionLock>(out.dir);
  sim::Scenario sc;
  sc.name = pieces.name;
  sc.file = pieces.protocol_file;
  sc.description = pieces.description;
  sc.seed = pieces.seed;
  sc.controller = pieces.controller;
  sc.duration_s = pieces.approach_s + pieces.duration_s;
  sc.evaluate_from_s = pieces.approach_s;
  if (sim) sc.subject_id = req.subject;
  sc.trajectory = pieces.spec;
  if (std::holds_alternative<control::SampledParams>(sc.trajectory->params)) {
    const std::string csv = (fs::path(out.dir) / "trajectory.csv").string();
    write_plan_csv(*pieces.plan, csv);
    std::get<control::SampledParams>(sc.trajectory->params).file = csv;
  }
  if (!pieces.protocol_file.empty()) {
    fs::copy_file(pieces.protocol_file, fs::path(out.dir) / "protocol.yaml", fs::copy_options::overwrite_existing);
  }
  out.setup = config::prepare_run(sc);
  if (out.setup.subject && patient.side == Side::kLeft) {
    // The simulated patient's values describe a right foot: a left one is its mirror image in theta.
    std::swap(out.setup.subject->rom.inversion_rad, out.setup.subject->rom.eversion_rad);
    out.setup.subject->impedance.neutral[0] = -out.setup.subject->impedance.neutral[0];
    out.setup.subject->ankle_offset[1] = -out.setup.subject->ankle_offset[1];
  }
  if (out.setup.subject && req.simulated_strength >= 0.0) {
    out.setup.subject->effort.strength_fraction = req.simulated_strength;
  }
  if (pieces.before_run) pieces.before_run(out.setup);

  experiment::RunRequest rr;
  rr.backend = req.backend;
  rr.out_dir = out.dir;
  rr.overwrite = true;  // the folder is new; it holds the lock, the protocol and the planned path
  rr.fast = req.fast;
  rr.comm_timeout_ms = req.comm_timeout_ms;
  rr.realtime_setup = req.realtime_setup;
  rr.cpu = req.cpu;

  SessionRecord& rec = out.record;
  rec.patient_id = patient.id;
  rec.protocol = pieces.name;
  rec.protocol_file = pieces.protocol_file;
  rec.backend = req.backend;
  if (sim) rec.simulated_subject = req.subject;
  rec.directory = out.dir;
  rec.log_file = (fs::path(out.dir) / "log.csv").string();
  experiment::RunHooks h = hooks;
  h.on_plan = [&](runtime::RunPlan& plan) {
    add_patient_limits(patient, &plan.supervisor);
    if (!pieces.impose_path) plan.supervisor.tracking_error_limit_rad = 0.0;
    if (hooks.on_plan) hooks.on_plan(plan);
    rec.id = db.begin_session(rec);  // recorded as running before the robot is brought up
  };
  if (pieces.script != nullptr) {
    h.on_start = [&](runtime::Loop& loop) {
      loop.set_script(pieces.script);
      if (hooks.on_start) hooks.on_start(loop);
    };
  }
  try {
    runtime::ControllerMaker maker = config::default_controller_maker();
    if (pieces.make_controller) {
      maker = [&pieces](const std::string&, const std::string&, const sim::RunSetup& setup) {
        return pieces.make_controller(setup);
      };
    }
    out.run = experiment::run_setup(out.setup, rr, maker, experiment::default_backends(), h);
  } catch (const std::exception& e) {
    if (rec.id != 0) {
      db.finish_session(rec.id, SessionStatus::kAborted, "not-ready", std::string("could not start: ") + e.what(), "{}");
    }
    throw;
  }

  // How it ended.
  switch (out.run.reason) {
    case runtime::StopReason::kDuration:
      out.detail = "the protocol ran to its end";
      break;
    case runtime::StopReason::kRequested:
      if (pieces.finished_by_script && pieces.finished_by_script()) {
        out.detail = "the assessment ran to its end";
        break;
      }
      out.status = SessionStatus::kStopped;
      out.detail = fmt::format("stopped by the operator at {:.2f} s (protective stop: ramp and vent)",
                               out.run.stats.stop_started_s);
      break;
    default:
      out.status = SessionStatus::kAborted;
      out.rule = out.run.supervisor.rule;
      out.detail = out.run.fault.empty() ? std::string(runtime::to_string(out.run.reason)) : out.run.fault;
      break;
  }
  return out;
}

void finish(Database& db, RecordedRun* r, const std::string& metrics_json) {
  db.finish_session(r->record.id, r->status, r->rule, r->detail, metrics_json);
  r->record = *db.session(r->record.id);
  r->lock.reset();
}

}  // namespace detail

void adjust_protocol(const ProtocolAdjust& a, config::Protocol* protocol) {
  std::vector<Problem> p;
  const bool sine = protocol->kind == config::ProtocolKind::kPaperSine;
  const auto bad = [&](const char* key, const std::string& value, const std::string& expected) {
    p.push_back(Problem{protocol->file, key, value, expected});
  };
  const auto path_only = [&](const char* key, const std::string& value) {
    bad(key, value, fmt::format("a protocol with a path ({} has the paper's sine)", protocol->name));
  };
  if (a.range_fraction) {
    const double v = *a.range_fraction;
    if (sine) path_only("--range-fraction", fmt::format("{}", v));
    else if (!(v >= 0.1 && v <= 1.0)) bad("--range-fraction", fmt::format("{}", v), "0.1 to 1");
    else protocol->passive.range_fraction = v;
  }
  if (a.peak_speed_deg_s) {
    const double v = *a.peak_speed_deg_s;
    if (sine) path_only("--speed-deg-s", fmt::format("{}", v));
    else if (!(v >= 1.0 && v <= 60.0)) bad("--speed-deg-s", fmt::format("{}", v), "1 to 60 deg/s");
    else protocol->passive.peak_speed_deg_s = v;
  }
  if (a.repetitions) {
    const int v = *a.repetitions;
    if (sine) path_only("--repetitions", fmt::format("{}", v));
    else if (!(v >= 1 && v <= 500)) bad("--repetitions", fmt::format("{}", v), "1 to 500");
    else protocol->passive.repetitions = v;
  }
  if (a.assistance_level) {
    const double v = *a.assistance_level;
    const config::AssistanceSpec& as = protocol->assistance;
    if (protocol->kind != config::ProtocolKind::kAssistAsNeeded) {
      bad("--assistance-level", fmt::format("{}", v), "an assist-as-needed protocol");
    } else if (!(v >= as.min_level && v <= as.max_level)) {
      bad("--assistance-level", fmt::format("{}", v), fmt::format("{} to {} (the protocol's levels)", as.min_level,
                                                                   as.max_level));
    } else {
      protocol->assistance.initial_level = v;
    }
  }
  if (!p.empty()) throw Error(std::move(p));
}

SessionOutcome run_session(const SessionRequest& req, const SessionHooks& hooks) {
  // Everything that can be wrong, before anything is recorded or moves.
  Database db(req.data_dir);
  const Patient patient = db.patient(req.patient);
  const std::string protocol_file = config::resolve_protocol(req.protocol);
  config::Protocol protocol = config::load_protocol(protocol_file);
  adjust_protocol(req.adjust, &protocol);
  detail::check_request(req);
  SessionOutcome out;
  out.plan = plan_exercise(protocol, patient);
  detail::RunPieces pieces;
  pieces.name = protocol.name;
  pieces.protocol_file = protocol_file;
  pieces.description = protocol.description;
  pieces.seed = protocol.seed;
  pieces.controller = protocol.controller;
  pieces.approach_s = protocol.approach_s;
  pieces.duration_s = out.plan.duration_s;
  pieces.spec = out.plan.spec;
  pieces.plan = &out.plan;
  // Active training: the interaction controller the protocol describes, and the script that adapts and measures it.
  const bool assist = protocol.kind == config::ProtocolKind::kAssistAsNeeded;
  const bool interaction = assist || protocol.kind == config::ProtocolKind::kActiveResist;
  std::unique_ptr<detail::InteractionScript> script;
  if (interaction) {
    script = std::make_unique<detail::InteractionScript>(protocol, out.plan, protocol.approach_s);
    pieces.script = script.get();
    pieces.impose_path = false;
    pieces.make_controller = [&](const sim::RunSetup& setup) -> std::unique_ptr<control::Controller> {
      control::InteractionConfig c;
      c.mode = assist ? control::InteractionMode::kAssist : control::InteractionMode::kResist;
      const double k = assist ? protocol.assistance.stiffness_nm_per_rad : protocol.resistance.stiffness_nm_per_rad;
      const double d = assist ? protocol.assistance.damping_nms_per_rad : protocol.resistance.damping_nms_per_rad;
      c.stiffness_nm_per_rad = {k, k};
      c.damping_nms_per_rad = {d, d};
      c.level = assist ? protocol.assistance.initial_level : 1.0;
      c.peak_torque_nm = patient.limits.peak_assistance_nm;
      auto ctl = std::make_unique<control::InteractionController>(c, setup.nominal);
      script->attach(ctl.get());
      return ctl;
    };
  }
  detail::RecordedRun r = detail::run_recorded(db, patient, pieces, req, hooks);
  out.run = r.run;
  const SessionStatus status = r.status;
  const std::string rule = r.rule;
  const std::string dir = r.dir;
  const SessionRecord rec = r.record;
  const bool sim = rec.simulated_subject.has_value();
  try {
    out.metrics = session_metrics(rec.log_file, out.plan, protocol.approach_s, patient.side);
  } catch (const Error& e) {
    r.detail += std::string("; metrics unavailable: ") + e.what();
  }
  nlohmann::json mj = metrics_json(out.metrics);
  mj["log_complete"] = out.run.log_complete();
  if (script) {
    nlohmann::json reps = nlohmann::json::array();
    std::vector<double> levels;
    double assist_sum = 0.0;
    for (const auto& rep : script->repetitions()) {
      reps.push_back({{"rms_error_deg", rep.rms_error_deg},
                      {"level", rep.level},
                      {"mean_abs_assistance_nm", rep.mean_abs_assist_nm},
                      {"patient_work_j", rep.patient_work_j},
                      {"robot_work_j", rep.robot_work_j}});
      levels.push_back(rep.level);
      assist_sum += rep.mean_abs_assist_nm;
    }
    // The patient's share of the work: of the positive net works, the patient's part.
    const double wp = std::max(0.0, script->patient_work_j()), wr = std::max(0.0, script->robot_work_j());
    const std::size_t n = script->repetitions().size();
    mj["assistance"] = {{"mode", assist ? "assist-as-needed" : "active-resist"},
                        {"levels", levels},
                        {"final_level", levels.empty() ? 0.0 : levels.back()},
                        {"mean_abs_assistance_nm", n > 0 ? assist_sum / static_cast<double>(n) : 0.0},
                        {"patient_work_j", script->patient_work_j()},
                        {"robot_work_j", script->robot_work_j()},
                        {"active_share", wp + wr > 0.0 ? wp / (wp + wr) : 0.0},
                        {"repetitions", reps}};
  }
  detail::finish(db, &r, mj.dump());
  out.record = r.record;

  nlohmann::json j;
  j["session_id"] = rec.id;
  j["patient"] = patient.code;
  j["side"] = to_string(patient.side);
  j["protocol"] = protocol.name;
  j["status"] = to_string(status);
  if (!rule.empty()) j["rule"] = rule;
  j["detail"] = r.detail;
  j["backend"] = req.backend;
  if (sim) j["simulated_subject"] = req.subject;
  j["mode"] = req.fast ? "fast" : "real-time";
  j["metrics"] = mj;
  j["limits"] = {{"range_deg", range_json(patient.limits.range)},
                 {"peak_speed_deg_s", patient.limits.peak_speed_deg_s},
                 {"peak_assistance_nm", patient.limits.peak_assistance_nm},
                 {"peak_interaction_nm", patient.limits.peak_interaction_nm}};
  j["directory"] = dir;
  j["log"] = rec.log_file;
  j["summary"] = out.run.summary_path;
  out.json = j.dump(2);
  return out;
}

}  // namespace softankle::session
