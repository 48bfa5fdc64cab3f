#pragma once
// The fault-injection matrix (docs/safety.md, "Fault matrix"): each scenario runs the one closed loop (loop.hpp) on
// simulated time, with the simulated robot and a subject behind a fault injector (fault_injector.hpp), a controller
// tracking the paper's sine and the loop's own supervisor, and injects one fault: a sensor fault on one channel,
// lost/late/reordered/corrupt frames, an actuator fault, a loop overrun (a stalled cycle), a spasm, an unsafe
// trajectory, a faulty controller (a decorator on the controller) or the e-stop. Each scenario states what it must
// show (detect within a bound, or ride through without a fault) and the largest excursion of the true platform
// beyond the subject's range of motion that it tolerates; the result says whether it did.
#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "softankle/model/subject.hpp"
#include "softankle/runtime/supervisor.hpp"
#include "softankle/sim/plant.hpp"
#include "softankle/sim/sensors.hpp"

namespace softankle::runtime {

/// What a scenario must show.
enum class Expectation : std::uint8_t {
  kDetect,       ///< a fault latches within the bound, the muscles end vented
  kRideThrough,  ///< no fault latches
  kEither,       ///< detection not required (undetectable or harmless); if a fault latches, it ends vented
};
const char* to_string(Expectation e) noexcept;  ///< "detect", "ride-through", "either"

enum class ReferenceFault : std::uint8_t { kNone, kBeyondRom, kTooFast };
enum class ControllerFault : std::uint8_t { kNone, kNaN, kRunaway, kChatter, kCreep, kWrongTarget };

/// One scenario of the matrix. Times on the run's clock [s] (0 = start of the 2 s approach to the sine).
struct FaultScenario {
  std::string name;
  std::string group;        ///< "nominal", "sensor", "comm", "actuator", "timing", "subject", "trajectory", ...
  std::string description;  ///< what is injected
  Expectation expect = Expectation::kDetect;
  double onset_s = 3.0;           ///< when the fault starts
  double end_s = 8.0;             ///< end of the run
  double detect_bound_s = 0.05;   ///< kDetect: latency bound, onset to latch [s]
  double tolerance_deg = 0.0;     ///< allowed peak true excursion beyond the range of motion [deg]
  bool within_limits = false;     ///< also required: the platform never passes the supervisor's angle limits
  int subject_id = -1;            ///< -1: the options' subject; 0: no subject; 1..5: a paper subject
  // sensors
  std::vector<sim::SensorFault> sensor_faults;
  // actuators (switched on at the onset)
  bool actuator_fault = false;
  sim::ActuatorFaults actuator;
  // communication
  int lost_cycles = 0;            ///< consecutive frames lost from the onset (not refreshed, comm_ok false)
  int late_cycles = 0;            ///< frames delivered this many periods late, for late_window_s
  double late_window_s = 0.0;
  double reorder_window_s = 0.0;  ///< every other frame replaced by an older one (out of order)
  int corrupt_frames = 0;         ///< consecutive frames with a flipped exponent bit in theta (no integrity check)
  // timing: from the onset, for overrun_window_s, each cycle lasts overrun_factor periods (its I/O stalls)
  double overrun_factor = 1.0;
  double overrun_window_s = 0.0;
  // subject
  std::optional<model::TorqueProfile> subject_torque;
  // reference, controller, e-stop, acknowledge
  ReferenceFault reference = ReferenceFault::kNone;
  ControllerFault controller = ControllerFault::kNone;  ///< from the onset on
  double creep_v_per_s = 0.0;     ///< kCreep: added to valve 2's command per second since the onset [V/s]
  double target_rate_rad_s = 0.0; ///< kWrongTarget: the controller tracks theta_ref + this x time since the onset
  double estop_duration_s = 0.0;  ///< e-stop pressed from the onset for this long
  std::vector<double> acknowledge_at_s;   ///< the loop calls acknowledge() at these times...
  std::vector<bool> acknowledge_expect;   ///< ...and expects these answers (and resets the controller on true)
  /// How the scenario passes (filled by fault_scenarios(); a generated sentence when empty).
  std::string criterion;
};

struct FaultMatrixOptions {
  int subject_id = 1;          ///< paper subject 1..5 for the scenarios that take the default subject
  std::uint64_t seed = 1;      ///< plant, truth offsets, subject impedance
  bool sensor_noise = true;
  std::string only;            ///< run only the scenarios whose name contains this ("" = all)
};

struct FaultCaseResult {
  std::string name, group, description, criterion;
  Expectation expect = Expectation::kDetect;
  bool passed = false;
  std::string why;                 ///< "" when passed, else what failed
  bool detected = false;           ///< a fault latched
  std::string fault = "none";      ///< the rule that latched
  std::string signal;              ///< what tripped it
  long detect_cycles = -1;         ///< periods from the onset to the latch (1 = the onset period); -1: none
  long detect_bound_cycles = 0;    ///< the bound for kDetect
  double excursion_deg = 0.0;      ///< peak true angle beyond the range of motion, onset to end [deg]
  double limit_excursion_deg = 0.0;  ///< ... beyond the supervisor's angle limits (ROM - margin) [deg]
  double tolerance_deg = 0.0;
  double peak_torque_nm = 0.0;     ///< peak |subject's torque on the platform| (truth), onset to end [N m]
  double max_error_deg = 0.0;      ///< peak |q_true - q_ref| while the supervisor was kOk, after the onset [deg]
  std::string final_state;         ///< to_string(SafetyState) at the end
  double final_pressure_bar = 0.0; ///< highest true pressure at the end among valves that are not stuck [bar]
  double simulated_s = 0.0;
  /// Supervisor::peak_ratio() of every rule over the run (index = FaultCode; headroom of the nominal runs).
  std::array<double, kFaultCodeCount> peak_ratio{};
};

struct FaultMatrixResult {
  std::vector<FaultCaseResult> cases;
  int passed = 0;
  int total = 0;
};

/// The control period of every scenario's loop [s]; detection bounds and latencies are counted in it.
inline constexpr double kFaultMatrixPeriodS = 1e-3;

/// The matrix's catalogue (fault_catalogue.cpp): at least 30 scenarios (per sensor channel drop-out, stuck, NaN,
/// +-Inf, spike, drift; 1, 3, 10, 100 lost cycles; late and reordered frames; supply loss, leaks, a burst muscle, a
/// stuck valve; overruns 1.5x, 2x, 10x; a spasm; unsafe trajectory files; faulty controllers; the e-stop; nominal
/// runs of every subject).
std::vector<FaultScenario> fault_scenarios();
/// The scenarios of fault_scenarios() whose name contains `only` ("" = all), in the catalogue's order.
std::vector<FaultScenario> fault_scenarios_matching(const std::string& only);
/// How a scenario passes when its criterion is empty: the sentence generated from its expectation, detection bound
/// and tolerance.
std::string default_criterion(const FaultScenario& scenario);
/// Runs one scenario (allocates: setup and the trajectory; the loop itself does not).
FaultCaseResult run_fault_scenario(const FaultScenario& scenario, const FaultMatrixOptions& options = {});
/// Runs every scenario of fault_scenarios_matching(options.only); progress(done, total) after each.
FaultMatrixResult run_fault_matrix(const FaultMatrixOptions& options = {},
                                   const std::function<void(std::size_t, std::size_t)>& progress = {});
/// Finds a scenario by name; throws std::invalid_argument if there is none.
FaultScenario find_fault_scenario(const std::string& name);
/// {"scenarios": [{"name", "group", "description", "passed", "expected", "detected", "fault", "signal",
/// "detect_cycles", "detect_bound_cycles", "excursion_deg", "limit_excursion_deg", "tolerance_deg", "peak_torque_nm",
/// "max_error_deg", "final_state", "final_pressure_bar", "criterion", "why", "peak_ratio": {rule: value / limit}},
/// ...], "passed": n, "total": n}; detect_cycles is -1 when no fault latched.
std::string fault_matrix_json(const FaultMatrixResult& result);

/// The supervisor configuration the matrix uses for a robot and subject (the defaults; no subject: the default
/// range of motion and no F/T stuck check).
SupervisorConfig matrix_supervisor_config(const model::RobotParams& nominal, const model::Subject* subject);

}  // namespace softankle::runtime
