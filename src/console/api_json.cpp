#include "api_json.hpp"

#include <fmt/format.h>

#include "softankle/console/console.hpp"

namespace softankle::console::detail {

using nlohmann::json;
using session::direction_names;

json patient_json(const session::Patient& p) {
  json j{{"code", p.code},
         {"side", session::to_string(p.side)},
         {"mass_kg", p.mass_kg},
         {"height_m", p.height_m},
         {"foot_length_m", p.foot_length_m},
         {"peak_speed_deg_s", p.limits.peak_speed_deg_s},
         {"peak_assistance_nm", p.limits.peak_assistance_nm},
         {"peak_interaction_nm", p.limits.peak_interaction_nm},
         {"notes", p.notes},
         {"created_at", p.created_at},
         {"updated_at", p.updated_at}};
  for (int i = 0; i < 4; ++i) {
    j["rom_" + direction_names()[i] + "_deg"] = p.rom[i];
    j["limit_" + direction_names()[i] + "_deg"] = p.limits.range[i];
  }
  return j;
}

session::PatientChanges patient_changes(const json& body, std::string* code) {
  std::vector<Problem> problems;
  session::PatientChanges c;
  if (!body.is_object()) throw Error(Problem{"", "", body.dump().substr(0, 80), "a JSON object of the patient's fields"});
  const auto number = [&](const std::string& key, const json& v, std::optional<double>* out) {
    if (v.is_null()) return;  // an empty field: not given
    if (!v.is_number()) {
      problems.push_back(Problem{"", key, v.dump().substr(0, 40), "a number"});
      return;
    }
    *out = v.get<double>();
  };
  for (const auto& [key, v] : body.items()) {
    if (key == "code") {
      if (!v.is_string()) problems.push_back(Problem{"", key, v.dump().substr(0, 40), "text"});
      else if (code != nullptr) *code = v.get<std::string>();
    } else if (key == "side") {
      session::Side s = session::Side::kRight;
      if (!v.is_string() || !session::parse_side(v.get<std::string>(), &s)) {
        problems.push_back(Problem{"", key, v.dump().substr(0, 40), "right or left"});
      } else {
        c.side = s;
      }
    } else if (key == "mass_kg") {
      number(key, v, &c.mass_kg);
    } else if (key == "height_m") {
      number(key, v, &c.height_m);
    } else if (key == "foot_length_m") {
      number(key, v, &c.foot_length_m);
    } else if (key == "peak_speed_deg_s") {
      number(key, v, &c.peak_speed_deg_s);
    } else if (key == "peak_assistance_nm") {
      number(key, v, &c.peak_assistance_nm);
    } else if (key == "peak_interaction_nm") {
      number(key, v, &c.peak_interaction_nm);
    } else if (key == "notes") {
      if (v.is_null()) continue;
      if (!v.is_string()) problems.push_back(Problem{"", key, v.dump().substr(0, 40), "text"});
      else c.notes = v.get<std::string>();
    } else if (key == "created_at" || key == "updated_at") {
      continue;  // the database's, not the page's
    } else {
      bool known = false;
      for (int i = 0; i < 4; ++i) {
        if (key == "rom_" + direction_names()[i] + "_deg") {
          number(key, v, &c.rom[i]);
          known = true;
        } else if (key == "limit_" + direction_names()[i] + "_deg") {
          number(key, v, &c.limit[i]);
          known = true;
        }
      }
      if (!known) problems.push_back(Problem{"", key, "", "", 0, "not a field of a patient"});
    }
  }
  if (!problems.empty()) throw Error(std::move(problems));
  return c;
}

std::string field_of_key(const std::string& key) {
  std::string f = key.rfind("--", 0) == 0 ? key.substr(2) : key;
  for (char& ch : f) {
    if (ch == '-') ch = '_';
  }
  return f;
}

json problems_json(const Error& e) {
  json list = json::array();
  for (const Problem& p : e.problems()) {
    list.push_back({{"field", field_of_key(p.key)},
                    {"key", p.key},
                    {"value", p.value},
                    {"expected", p.expected},
                    {"message", p.message()}});
  }
  std::string first = e.what();
  if (const auto nl = first.find('\n'); nl != std::string::npos) first.resize(nl);
  return {{"error", first}, {"problems", list}};
}

json session_json(const session::SessionRecord& s) {
  json j{{"id", s.id},
         {"protocol", s.protocol},
         {"status", session::to_string(s.status)},
         {"started_at", s.started_at},
         {"ended_at", s.ended_at},
         {"backend", s.backend},
         {"rule", s.rule},
         {"detail", s.detail}};
  const json m = json::parse(s.metrics_json, nullptr, false);
  j["metrics"] = m.is_discarded() ? json::object() : m;
  return j;
}

json assessment_json(const session::AssessmentRecord& a) {
  json j{{"id", a.id}, {"kind", a.kind}, {"at", a.at}};
  if (a.session_id) j["session"] = *a.session_id;
  const json r = json::parse(a.result_json, nullptr, false);
  j["result"] = r.is_discarded() ? json::object() : r;
  return j;
}

}  // namespace softankle::console::detail

namespace softankle::console {

session::PatientChanges patient_fields(const std::string& json_text, std::string* code) {
  const nlohmann::json body = nlohmann::json::parse(json_text, nullptr, false);
  if (body.is_discarded()) throw Error(Problem{"", "", json_text.substr(0, 40), "a JSON object", 0, "not JSON"});
  return detail::patient_changes(body, code);
}

std::string patient_json_text(const session::Patient& p) { return detail::patient_json(p).dump(); }

std::string patient_record_json_text(const session::Database& db, const std::string& code) {
  const session::Patient p = db.patient(code);
  nlohmann::json sessions = nlohmann::json::array(), assessments = nlohmann::json::array();
  for (const auto& s : db.sessions(p.id)) sessions.push_back(detail::session_json(s));
  for (const auto& a : db.assessments(p.id)) assessments.push_back(detail::assessment_json(a));
  return nlohmann::json{{"patient", detail::patient_json(p)}, {"sessions", sessions}, {"assessments", assessments}}
      .dump();
}

}  // namespace softankle::console
