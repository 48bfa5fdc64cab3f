#include "softankle/session/patient.hpp"

#include <fmt/format.h>

#include <cmath>

namespace softankle::session {

const char* to_string(Side s) noexcept { return s == Side::kLeft ? "left" : "right"; }

bool parse_side(const std::string& text, Side* out) {
  if (text == "right") {
    *out = Side::kRight;
    return true;
  }
  if (text == "left") {
    *out = Side::kLeft;
    return true;
  }
  return false;
}

double& AnatomicalRange::operator[](int i) {
  switch (i) {
    case 0: return dorsiflexion_deg;
    case 1: return plantarflexion_deg;
    case 2: return inversion_deg;
    default: return eversion_deg;
  }
}
double AnatomicalRange::operator[](int i) const { return const_cast<AnatomicalRange&>(*this)[i]; }

const std::vector<std::string>& direction_names() {
  static const std::vector<std::string> names{"dorsiflexion", "plantarflexion", "inversion", "eversion"};
  return names;
}

// docs/model.md: for a right foot theta > 0 is inversion and phi > 0 plantarflexion. A left foot on the same
// platform is the mirror image across the sagittal (X-Z) plane: plantarflexion is still phi > 0, inversion is theta < 0.
Vec2 to_robot(Side side, const AnatomicalPose& pose) noexcept {
  const double s = side == Side::kLeft ? -1.0 : 1.0;
  return {s * deg2rad(pose.inversion_deg), deg2rad(pose.plantarflexion_deg)};
}

AnatomicalPose to_anatomical(Side side, const Vec2& q) noexcept {
  const double s = side == Side::kLeft ? -1.0 : 1.0;
  return {rad2deg(q[1]), s * rad2deg(q[0])};
}

model::RangeOfMotion to_robot_rom(Side side, const AnatomicalRange& r) noexcept {
  model::RangeOfMotion rom;
  rom.plantarflexion_rad = deg2rad(r.plantarflexion_deg);
  rom.dorsiflexion_rad = deg2rad(r.dorsiflexion_deg);
  // theta's upper limit is inversion for a right foot, eversion for a left one.
  rom.inversion_rad = deg2rad(side == Side::kLeft ? r.eversion_deg : r.inversion_deg);
  rom.eversion_rad = deg2rad(side == Side::kLeft ? r.inversion_deg : r.eversion_deg);
  return rom;
}

AnatomicalRange to_anatomical(Side side, const model::RangeOfMotion& rom) noexcept {
  AnatomicalRange r;
  r.plantarflexion_deg = rad2deg(rom.plantarflexion_rad);
  r.dorsiflexion_deg = rad2deg(rom.dorsiflexion_rad);
  r.inversion_deg = rad2deg(side == Side::kLeft ? rom.eversion_rad : rom.inversion_rad);
  r.eversion_deg = rad2deg(side == Side::kLeft ? rom.inversion_rad : rom.eversion_rad);
  return r;
}

void PatientChanges::apply(Patient* p, bool adding, const RobotLimits& robot) const {
  if (side) p->side = *side;
  if (mass_kg) p->mass_kg = *mass_kg;
  if (height_m) p->height_m = *height_m;
  if (foot_length_m) p->foot_length_m = *foot_length_m;
  for (int i = 0; i < 4; ++i) {
    if (rom[i]) {
      const bool limit_was_default = p->limits.range[i] == default_limit(p->rom[i], robot.range[i]);
      p->rom[i] = *rom[i];
      if (!limit[i] && limit_was_default) p->limits.range[i] = default_limit(p->rom[i], robot.range[i]);
    }
    if (limit[i]) p->limits.range[i] = *limit[i];
    if (adding && !limit[i]) p->limits.range[i] = default_limit(p->rom[i], robot.range[i]);
  }
  if (peak_speed_deg_s) p->limits.peak_speed_deg_s = *peak_speed_deg_s;
  if (peak_assistance_nm) p->limits.peak_assistance_nm = *peak_assistance_nm;
  if (peak_interaction_nm) p->limits.peak_interaction_nm = *peak_interaction_nm;
  if (notes) p->notes = *notes;
}

double default_limit(double rom_deg, double reach_deg) noexcept {
  return std::min(std::round(8.0 * rom_deg) / 10.0, reach_deg);
}

bool valid_code(const std::string& code) noexcept {
  if (code.empty() || code.size() > 32) return false;
  for (const char c : code) {
    const bool ok = (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '-' || c == '_';
    if (!ok) return false;
  }
  return true;
}

namespace {
std::string num(double x) { return fmt::format("{}", x); }
// a number in [lo, hi] (finite)
bool in(double x, double lo, double hi) { return std::isfinite(x) && x >= lo && x <= hi; }
}  // namespace

void validate(const Patient& p, const RobotLimits& robot) {
  std::vector<Problem> problems;
  auto check = [&](const char* key, double x, double lo, double hi, const char* unit) {
    if (!in(x, lo, hi)) problems.push_back(Problem{"", key, num(x), fmt::format("{} to {} {}", lo, hi, unit)});
  };
  if (!valid_code(p.code)) {
    problems.push_back(Problem{"", "--code", p.code, "1 to 32 characters of A-Z a-z 0-9 - _ (a pseudonym; no name)"});
  }
  check("--mass-kg", p.mass_kg, 20.0, 250.0, "kg");
  check("--height-m", p.height_m, 1.0, 2.3, "m");
  if (p.foot_length_m != 0.0) check("--foot-length-m", p.foot_length_m, 0.15, 0.35, "m");
  const auto& names = direction_names();
  for (int i = 0; i < 4; ++i) {
    const std::string rom_key = "--rom-" + names[i] + "-deg";
    const std::string lim_key = "--limit-" + names[i] + "-deg";
    check(rom_key.c_str(), p.rom[i], 0.0, 90.0, "deg");
    const double hi = std::min(p.rom[i], robot.range[i]);
    if (!in(p.limits.range[i], 0.0, std::isfinite(hi) ? hi : 0.0)) {
      problems.push_back(Problem{
          "", lim_key, num(p.limits.range[i]),
          fmt::format("0 to {} deg (within the measured {} of {} deg and the robot's reach of {} deg)", hi, names[i],
                      num(p.rom[i]), num(robot.range[i]))});
    }
  }
  check("--peak-speed-deg-s", p.limits.peak_speed_deg_s, 1.0, robot.peak_speed_deg_s, "deg/s");
  check("--peak-assistance-nm", p.limits.peak_assistance_nm, 0.0, robot.peak_assistance_nm, "N m");
  check("--peak-interaction-nm", p.limits.peak_interaction_nm, 5.0, robot.peak_interaction_nm, "N m");
  if (p.notes.size() > 4000) problems.push_back(Problem{"", "--notes", "", "at most 4000 characters"});
  if (!problems.empty()) throw Error(std::move(problems));
}

model::RangeOfMotion session_rom(const Patient& p) noexcept { return to_robot_rom(p.side, p.limits.range); }

}  // namespace softankle::session
