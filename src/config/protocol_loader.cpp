// protocols/*.yaml (docs/sessions.md): exercise protocols, read with the validating reader of every other file.
#include <cstdlib>
#include <filesystem>

#include "softankle/config/loader.hpp"
#include "softankle/config/protocol.hpp"
#include "yaml_reader.hpp"

namespace softankle::config {

const char* to_string(ProtocolKind k) noexcept {
  switch (k) {
    case ProtocolKind::kPassiveRom: return "passive-rom";
    case ProtocolKind::kPaperSine: return "paper-sine";
    case ProtocolKind::kAssistAsNeeded: return "assist-as-needed";
    case ProtocolKind::kActiveResist: return "active-resist";
  }
  return "?";
}

const char* to_string(ExerciseAxis a) noexcept {
  switch (a) {
    case ExerciseAxis::kDorsiPlantarflexion: return "dorsi-plantarflexion";
    case ExerciseAxis::kInversionEversion: return "inversion-eversion";
    case ExerciseAxis::kCircumduction: return "circumduction";
  }
  return "?";
}

const char* to_string(Waveform w) noexcept { return w == Waveform::kSine ? "sine" : "minimum-jerk"; }

Protocol load_protocol(const std::string& path) {
  YamlReader r(path);
  const Node root = r.root();
  Protocol p;
  p.file = path;
  p.name = r.text(root, "name");
  p.description = r.has(root, "description") ? r.text(root, "description") : "";
  const std::string kind = r.choice(root, "kind", {"passive-rom", "paper-sine", "assist-as-needed", "active-resist"});
  p.kind = kind == "paper-sine"         ? ProtocolKind::kPaperSine
           : kind == "assist-as-needed" ? ProtocolKind::kAssistAsNeeded
           : kind == "active-resist"    ? ProtocolKind::kActiveResist
                                        : ProtocolKind::kPassiveRom;
  const bool interaction = p.kind == ProtocolKind::kAssistAsNeeded || p.kind == ProtocolKind::kActiveResist;
  if (interaction) {
    // The robot's side of active training is the interaction controller the protocol describes.
    p.controller = r.choice_or(root, "controller", {"interaction"}, "interaction");
  } else {
    p.controller = r.choice_or(root, "controller", {"abs-smc-bounded", "abs-smc", "bs-smc", "pid"}, "abs-smc-bounded");
  }
  p.approach_s = r.number_or(root, "approach_s", closed(0.5, 30.0), 3.0);
  p.seed = static_cast<std::uint64_t>(r.integer_or(root, "seed", 0, 2147483647, 1));
  if (kind != "paper-sine") {
    const Node m = r.map(root, "motion");
    PassiveRomMotion& v = p.passive;
    const std::string axis = r.choice(m, "axis", {"dorsi-plantarflexion", "inversion-eversion", "circumduction"});
    v.axis = axis == "inversion-eversion" ? ExerciseAxis::kInversionEversion
             : axis == "circumduction"    ? ExerciseAxis::kCircumduction
                                          : ExerciseAxis::kDorsiPlantarflexion;
    const std::string wave = r.choice_or(m, "waveform", {"minimum-jerk", "sine"}, "minimum-jerk");
    v.waveform = wave == "sine" ? Waveform::kSine : Waveform::kMinimumJerk;
    if (v.axis == ExerciseAxis::kCircumduction && v.waveform != Waveform::kSine) {
      r.problem(m, "waveform", "sine for circumduction (a closed path has no ends to stop at)");
    }
    v.range_fraction = r.number_or(m, "range_fraction", closed(0.1, 1.0), 0.9);
    v.peak_speed_deg_s = r.number_or(m, "peak_speed_deg_s", closed(1.0, 60.0), 0.0);
    v.repetitions = r.integer_or(m, "repetitions", 1, 500, 5);
    v.hold_s = r.number_or(m, "hold_s", closed(0.0, 30.0), 1.0);
    if (r.has(m, "warm_up")) {
      const Node w = r.map(m, "warm_up");
      v.warm_up_repetitions = r.integer_or(w, "repetitions", 0, 20, 1);
      v.warm_up_range_fraction = r.number_or(w, "range_fraction", closed(0.1, 1.0), 0.5);
    }
    if (p.kind == ProtocolKind::kAssistAsNeeded) {
      const Node a = r.map(root, "assistance");
      AssistanceSpec& s = p.assistance;
      s.stiffness_nm_per_rad = r.number_or(a, "stiffness_nm_per_rad", closed(0.0, 200.0), 40.0);
      s.damping_nms_per_rad = r.number_or(a, "damping_nms_per_rad", closed(0.0, 20.0), 1.0);
      s.initial_level = r.number_or(a, "initial_level", closed(0.0, 1.0), 0.5);
      s.min_level = r.number_or(a, "min_level", closed(0.0, 1.0), 0.0);
      s.max_level = r.number_or(a, "max_level", closed(0.0, 1.0), 1.0);
      s.target_error_deg = r.number_or(a, "target_error_deg", closed(0.1, 20.0), 2.0);
      s.adapt_gain = r.number_or(a, "adapt_gain", closed(0.0, 2.0), 0.3);
      if (s.min_level > s.max_level) r.problem(a, "min_level", "at most max_level");
      if (s.initial_level < s.min_level || s.initial_level > s.max_level) {
        r.problem(a, "initial_level", "between min_level and max_level");
      }
    }
    if (p.kind == ProtocolKind::kActiveResist) {
      const Node a = r.map(root, "resistance");
      p.resistance.stiffness_nm_per_rad = r.number_or(a, "stiffness_nm_per_rad", closed(0.0, 100.0), 10.0);
      p.resistance.damping_nms_per_rad = r.number_or(a, "damping_nms_per_rad", closed(0.0, 10.0), 0.5);
    }
  } else {
    const Node s = r.map(root, "sine");
    p.sine.amplitude_deg = r.number_or(s, "amplitude_deg", closed(1.0, 20.0), 10.0);
    p.sine.frequency_hz = r.number_or(s, "frequency_hz", closed(0.01, 0.5), 0.1);
    p.sine.cycles = r.integer_or(s, "cycles", 1, 100, 4);
  }
  r.throw_if_problems();
  return p;
}

std::string default_protocol_dir() {
  if (const char* env = std::getenv("SOFTANKLE_PROTOCOL_DIR"); env != nullptr && *env != '\0') return env;
  return (std::filesystem::path(default_config_dir()).parent_path() / "protocols").string();
}

std::string resolve_protocol(const std::string& arg) {
  namespace fs = std::filesystem;
  std::error_code ec;
  // Anything that exists by that name is the file meant (the loader says what is wrong with a folder or a device).
  if (fs::exists(fs::symlink_status(arg, ec))) return arg;
  const std::string shipped = (fs::path(default_protocol_dir()) / (arg + ".yaml")).string();
  if (arg.find('/') == std::string::npos && fs::is_regular_file(shipped, ec)) return shipped;
  std::string names;
  for (const auto& e : fs::directory_iterator(default_protocol_dir(), ec)) {
    if (e.path().extension() == ".yaml") names += (names.empty() ? "" : ", ") + e.path().stem().string();
  }
  throw Error(Problem{"", "PROTOCOL", arg,
                      "a protocol file, or the name of a shipped one (" + (names.empty() ? "none found" : names) + ")",
                      0, "no such file"});
}

}  // namespace softankle::config
