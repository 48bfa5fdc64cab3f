// The fault matrix's catalogue (docs/safety.md, "Fault matrix"): the scenarios as data, each a descriptor of what is
// injected, when, and what it must show. faults.cpp runs them.
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <vector>

#include "softankle/core/types.hpp"
#include "softankle/runtime/faults.hpp"

namespace softankle::runtime {

const char* to_string(Expectation e) noexcept {
  switch (e) {
    case Expectation::kDetect: return "detect";
    case Expectation::kRideThrough: return "ride-through";
    case Expectation::kEither: return "either";
  }
  return "unknown";
}

std::string default_criterion(const FaultScenario& s) {
  const long bound = std::lround(s.detect_bound_s / kFaultMatrixPeriodS);
  char tol[64];
  std::snprintf(tol, sizeof tol, "%.1f deg", s.tolerance_deg);
  switch (s.expect) {
    case Expectation::kDetect:
      return "a fault latches within " + std::to_string(bound) + " periods of the onset, the muscles end vented "
             "(< 0.2 bar), the platform stays within " + tol + " of the range of motion";
    case Expectation::kRideThrough:
      return std::string("no fault latches and the platform stays within ") + tol + " of the range of motion";
    case Expectation::kEither:
      return std::string("detection not required; the platform stays within ") + tol +
             " of the range of motion, and a latched fault ends vented";
  }
  return "";
}

// ---- the scenarios ------------------------------------------------------------------------------------------------

std::vector<FaultScenario> fault_scenarios() {
  std::vector<FaultScenario> out;
  auto add = [&out](FaultScenario s) { out.push_back(std::move(s)); };

  // Nominal runs: every paper subject and the robot alone, no fault: no false alarm.
  for (int id = 0; id <= 5; ++id) {
    FaultScenario s;
    s.name = id == 0 ? "nominal-no-subject" : "nominal-subject-" + std::to_string(id);
    s.group = "nominal";
    s.description = "paper sine, no fault, " + (id == 0 ? std::string("no subject") : "subject " + std::to_string(id));
    s.expect = Expectation::kRideThrough;
    s.within_limits = true;
    s.subject_id = id;
    s.onset_s = 0.0;
    s.end_s = 22.0;
    add(s);
  }

  // Sensor faults: per channel, each kind.
  struct Ch {
    sim::Channel c;
    double spike, drift;  // SI per channel: spike height, drift per second
    const char* unit;
  };
  const Ch channels[] = {
      {sim::Channel::kTheta, deg2rad(5.0), deg2rad(1.0), "deg"},
      {sim::Channel::kPhi, deg2rad(5.0), deg2rad(1.0), "deg"},
      {sim::Channel::kActuator1, 3e-3, 1e-3, "mm"},
      {sim::Channel::kActuator2, 3e-3, 1e-3, "mm"},
      {sim::Channel::kActuator3, 3e-3, 1e-3, "mm"},
      {sim::Channel::kPressure1, 1e5, -0.5e5, "bar"},
      {sim::Channel::kPressure2, 1e5, -0.5e5, "bar"},
      {sim::Channel::kPressure3, 1e5, -0.5e5, "bar"},
      {sim::Channel::kTorqueX, 20.0, 5.0, "N m"},
      {sim::Channel::kTorqueY, 20.0, 5.0, "N m"},
      {sim::Channel::kSupply, -3e5, -1e5, "bar"},
  };
  const sim::FaultKind kinds[] = {sim::FaultKind::kDropout, sim::FaultKind::kStuck,  sim::FaultKind::kNaN,
                                  sim::FaultKind::kPosInf,  sim::FaultKind::kNegInf, sim::FaultKind::kSpike,
                                  sim::FaultKind::kDrift};
  for (const Ch& ch : channels) {
    const bool angle = ch.c == sim::Channel::kTheta || ch.c == sim::Channel::kPhi;
    const bool actuator = ch.c == sim::Channel::kActuator1 || ch.c == sim::Channel::kActuator2 ||
                          ch.c == sim::Channel::kActuator3;
    const bool pressure = ch.c == sim::Channel::kPressure1 || ch.c == sim::Channel::kPressure2 ||
                          ch.c == sim::Channel::kPressure3;
    const bool torque = ch.c == sim::Channel::kTorqueX || ch.c == sim::Channel::kTorqueY;
    const bool supply = ch.c == sim::Channel::kSupply;
    // A value of the channel in the unit of its description (deg, mm, bar, N m).
    auto shown_value = [&](double v) {
      if (angle) return rad2deg(v);
      if (actuator) return v * 1e3;
      if (pressure || supply) return pa2bar(v);
      return v;
    };
    for (sim::FaultKind kind : kinds) {
      FaultScenario s;
      s.group = "sensor";
      s.name = std::string(sim::to_string(ch.c)) + "-" + sim::to_string(kind);
      sim::SensorFault f;
      f.channel = ch.c;
      f.kind = kind;
      f.start_s = s.onset_s;
      s.description = std::string(sim::to_string(kind)) + " on " + sim::to_string(ch.c);
      s.expect = Expectation::kDetect;
      switch (kind) {
        case sim::FaultKind::kNaN:
        case sim::FaultKind::kPosInf:
        case sim::FaultKind::kNegInf:
          s.detect_bound_s = 1e-3;
          break;
        case sim::FaultKind::kDropout:
          s.detect_bound_s = supply ? 0.03 : (torque ? 0.5 : 0.01);
          s.description += " (reads 0)";
          break;
        case sim::FaultKind::kStuck:
          s.detect_bound_s = pressure ? 3.0 : 0.5;
          s.description += " (holds its value)";
          if (supply) {
            s.expect = Expectation::kEither;
            s.criterion = "not detectable (the supply does not move) and harmless by itself; " +
                          default_criterion(s);
          }
          break;
        case sim::FaultKind::kSpike: {
          f.magnitude = ch.spike;
          f.duration_s = 0.5e-3;  // one sample
          const double shown = shown_value(ch.spike);
          char buf[96];
          std::snprintf(buf, sizeof buf, " (one sample, %+g %s)", shown, ch.unit);
          s.description += buf;
          s.detect_bound_s = 1e-3;
          if (torque || supply) {
            s.expect = Expectation::kRideThrough;
            s.criterion = "a one-sample glitch of a monitor not used for control is harmless; " +
                          default_criterion(s);
          }
          break;
        }
        case sim::FaultKind::kDrift: {
          f.magnitude = ch.drift;
          const double shown = shown_value(ch.drift);
          char buf[96];
          std::snprintf(buf, sizeof buf, " (%+g %s/s)", shown, ch.unit);
          s.description += buf;
          s.detect_bound_s = angle || actuator ? 2.5 : (pressure ? 2.0 : 4.0);
          break;
        }
        default: break;
      }
      s.sensor_faults.push_back(f);
      add(s);
    }
  }

  // Communication.
  for (int n : {1, 3, 10, 100}) {
    FaultScenario s;
    s.group = "comm";
    s.name = "lost-" + std::to_string(n) + "-cycles";
    s.description = std::to_string(n) + " consecutive frames lost (not refreshed, comm_ok false)";
    s.lost_cycles = n;
    if (n <= 3) {
      s.expect = Expectation::kRideThrough;
    } else {
      s.expect = Expectation::kDetect;
      s.detect_bound_s = 6e-3;
    }
    add(s);
  }
  {
    FaultScenario s;
    s.group = "comm";
    s.name = "late-frames-1";
    s.description = "every frame 1 period late for 1 s";
    s.late_cycles = 1;
    s.late_window_s = 1.0;
    s.expect = Expectation::kRideThrough;
    add(s);
    s.name = "late-frames-10";
    s.description = "every frame 10 periods late for 1 s";
    s.late_cycles = 10;
    s.expect = Expectation::kDetect;
    s.detect_bound_s = 6e-3;
    add(s);
    FaultScenario r;
    r.group = "comm";
    r.name = "reordered-frames";
    r.description = "for 1 s every other frame is replaced by an older one (out of order)";
    r.reorder_window_s = 1.0;
    r.expect = Expectation::kRideThrough;
    add(r);
  }

  // Actuators.
  {
    FaultScenario s;
    s.group = "actuator";
    s.actuator_fault = true;
    s.name = "supply-loss";
    s.description = "supply pressure lost (0 bar)";
    s.actuator.supply_scale = 0.0;
    s.detect_bound_s = 0.05;
    add(s);
    s.actuator = {};
    s.name = "leak-large-muscle1";
    s.description = "muscle 1 leaks (dp/dt -= 20 p)";
    s.actuator.leak_per_s[0] = 20.0;
    s.detect_bound_s = 0.5;
    add(s);
    s.actuator = {};
    s.name = "leak-small-muscle2";
    s.description = "muscle 2 leaks slowly (dp/dt -= 1 p): the controller compensates";
    s.actuator.leak_per_s[1] = 1.0;
    s.expect = Expectation::kEither;
    add(s);
    s.actuator = {};
    s.name = "burst-muscle2";
    s.description = "muscle 2 bursts (no pressure, no force)";
    s.actuator.burst[1] = true;
    s.expect = Expectation::kDetect;
    s.detect_bound_s = 0.05;
    add(s);
    s.actuator = {};
    s.name = "stuck-valve1";
    s.description = "valve 1 holds its last command";
    s.actuator.valve_stuck[0] = true;
    s.expect = Expectation::kEither;
    s.criterion = "detected when the commands move away from the stuck value by more than the pressure residual "
                  "limit; " + default_criterion(s) + "; the stuck valve itself cannot be vented";
    add(s);
  }

  // Loop overruns: the plant advances k periods while the controller ran once.
  {
    FaultScenario s;
    s.group = "timing";
    s.name = "overrun-1.5x";
    s.description = "every period 1.5x long for 2 s";
    s.overrun_factor = 1.5;
    s.overrun_window_s = 2.0;
    s.expect = Expectation::kRideThrough;
    add(s);
    s.name = "overrun-2x";
    s.description = "every period 2x long for 2 s";
    s.overrun_factor = 2.0;
    add(s);
    s.name = "overrun-10x-once";
    s.description = "one period 10x long";
    s.overrun_factor = 10.0;
    s.overrun_window_s = 1e-3;
    add(s);
    s.name = "overrun-10x-sustained";
    s.description = "every period 10x long for 1 s";
    s.overrun_window_s = 1.0;
    s.expect = Expectation::kDetect;
    s.detect_bound_s = 4e-3;  // an overrun is measured when the period ends: 3 in a row are seen in the 4th
    s.criterion = "the overrun is measured when its period ends, so 3 in a row are seen 4 periods after the onset; " +
                  default_criterion(s);
    add(s);
  }

  // The subject.
  {
    FaultScenario s;
    s.group = "subject";
    s.name = "spasm-plantarflexion";
    s.description = "spasm: a 20 N m plantarflexion step for 0.5 s";
    model::TorqueProfile tp;
    tp.kind = model::TorqueProfileKind::kSpasm;
    tp.amplitude_nm = Vec2(0.0, 20.0);
    tp.start_s = s.onset_s;
    tp.duration_s = 0.5;
    s.subject_torque = tp;
    s.detect_bound_s = 0.1;
    add(s);
  }

  // Unsafe trajectory files (rejected by the loader, then fed anyway).
  {
    FaultScenario s;
    s.group = "trajectory";
    s.name = "trajectory-beyond-rom";
    s.description = "a file sweeping inversion to 40 deg (range of motion 35 deg)";
    s.reference = ReferenceFault::kBeyondRom;
    s.expect = Expectation::kDetect;
    s.detect_bound_s = 3.0;
    s.within_limits = true;
    s.criterion = "the loader rejects the file; fed anyway, a fault latches before the platform reaches the "
                  "supervisor's angle limit (range of motion - 3 deg); vented at the end";
    add(s);
    s.name = "trajectory-too-fast";
    s.description = "a file with a 25 deg plantarflexion jump within 40 ms";
    s.reference = ReferenceFault::kTooFast;
    s.detect_bound_s = 0.05;
    add(s);
  }

  // Faulty controllers.
  {
    FaultScenario s;
    s.group = "controller";
    s.name = "controller-nan";
    s.description = "the controller outputs NaN for valve 1";
    s.controller = ControllerFault::kNaN;
    s.detect_bound_s = 1e-3;
    add(s);
    s.name = "controller-runaway";
    s.description = "the controller commands 5 V to valve 1 from the onset";
    s.controller = ControllerFault::kRunaway;
    s.detect_bound_s = 0.5;
    add(s);
    s.name = "controller-creep";
    s.description = "the controller's command to valve 2 creeps up at 1 V/s from the onset (a slow bias)";
    s.controller = ControllerFault::kCreep;
    s.creep_v_per_s = 1.0;
    s.detect_bound_s = 3.0;
    add(s);
    s.name = "controller-wrong-target";
    s.description = "the controller tracks a target moving into eversion at 20 deg/s (the supervisor sees the true "
                    "reference)";
    s.controller = ControllerFault::kWrongTarget;
    s.target_rate_rad_s = -deg2rad(20.0);
    s.detect_bound_s = 2.5;
    add(s);
    s.name = "controller-chatter";
    s.description = "the controller switches every valve between 0 and 5 V each period";
    s.controller = ControllerFault::kChatter;
    s.detect_bound_s = 0.6;
    add(s);
  }

  // E-stop.
  {
    FaultScenario s;
    s.group = "estop";
    s.name = "estop";
    s.description = "e-stop pressed for 0.2 s";
    s.estop_duration_s = 0.2;
    s.detect_bound_s = 1e-3;
    add(s);
    s.name = "estop-acknowledge";
    s.description = "e-stop pressed for 1 s; acknowledge refused while pressed, accepted after release";
    s.estop_duration_s = 1.0;
    s.acknowledge_at_s = {s.onset_s + 0.5, s.onset_s + 1.5};
    s.acknowledge_expect = {false, true};
    s.criterion = "detected in 1 period; acknowledge() refused while the e-stop is pressed, accepted once "
                  "released and vented; tracking resumes without a new fault; no excursion";
    add(s);
  }
  for (auto& s : out) {
    if (s.criterion.empty()) s.criterion = default_criterion(s);
  }
  return out;
}

FaultScenario find_fault_scenario(const std::string& name) {
  for (auto& s : fault_scenarios()) {
    if (s.name == name) return s;
  }
  throw std::invalid_argument("no fault scenario named '" + name + "'");
}

std::vector<FaultScenario> fault_scenarios_matching(const std::string& only) {
  std::vector<FaultScenario> out;
  for (auto& s : fault_scenarios()) {
    if (only.empty() || s.name.find(only) != std::string::npos) out.push_back(std::move(s));
  }
  return out;
}

}  // namespace softankle::runtime
