#pragma once
// The JSON of the console's API (docs/console.md): patients in the form's flat fields (each the command line's
// option: mass_kg is --mass-kg), problems per field, sessions and assessments as stored.
#include <string>

#include <nlohmann/json.hpp>

#include "softankle/core/error.hpp"
#include "softankle/session/database.hpp"

namespace softankle::console::detail {

/// A patient as the page's form has it: code, side, mass_kg, ..., rom_<direction>_deg, limit_<direction>_deg, ...
nlohmann::json patient_json(const session::Patient& p);
/// The changes a form sends (only the fields present). Throws Error (one problem per field that is not a value of its
/// type, or not a field) with the field's name as the key.
session::PatientChanges patient_changes(const nlohmann::json& body, std::string* code);
/// {"error": first line, "problems": [{"field", "key", "value", "expected", "message"}]}: each problem's key as the
/// field's name ("--limit-inversion-deg" -> "limit_inversion_deg").
nlohmann::json problems_json(const Error& e);
/// "--peak-speed-deg-s" -> "peak_speed_deg_s".
std::string field_of_key(const std::string& key);
nlohmann::json session_json(const session::SessionRecord& s);
nlohmann::json assessment_json(const session::AssessmentRecord& a);

}  // namespace softankle::console::detail
