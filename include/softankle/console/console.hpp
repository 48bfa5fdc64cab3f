#pragma once
// The therapist's console (docs/console.md): a local web application served by the softankle binary on top of the
// session layer. The page asks, the supervisor decides: every motion is a session or an assessment of the session
// layer, run through the one loop and its supervisor; the console only starts them and passes pause, resume, stop
// and the e-stop to the loop (atomic flags, never a lock in the cycle). The live stream leaves the loop through a
// lock-free ring (runtime::LogRing, one record in 20): a slow browser loses stream samples, never loop cycles.
//
// One job (a session or an assessment) runs at a time, on its own thread. While it runs the page that started it
// must be seen: it sends a heartbeat every 250 ms, and when none came for `page_timeout_s` (tab closed, page
// reloaded, network gone) the robot pauses and holds on its path; a page resumes it (and becomes its owner). A session
// left paused that way for `abandon_s` is stopped (protective stop: ramp and vent).
#include <cstddef>
#include <memory>
#include <string>

#include "softankle/session/database.hpp"
#include "softankle/session/patient.hpp"

namespace softankle::console {

struct ConsoleOptions {
  std::string data_dir;                  ///< "" = session::default_data_dir()
  std::string listen = "127.0.0.1:8080"; ///< HOST:PORT; port 0 = any free port
  std::string backend = "sim";           ///< "sim" (the simulated robot and patient) or "udp://HOST:PORT"
  int subject = 1;                       ///< the simulated patient (config/subjects.yaml, 1 to 5), sim only
  double simulated_strength = -1.0;      ///< the simulated patient's strength (< 0: subjects.yaml's), sim only
  std::string web_dir;                   ///< the pages; "" = default_web_dir()
  double page_timeout_s = 1.0;           ///< no heartbeat from the owning page for this long: pause [s]
  double abandon_s = 60.0;               ///< paused because the page was lost for this long: stop [s]
  double comm_timeout_ms = 0.0;          ///< the I/O link's watchdog (experiment::RunRequest)
  bool realtime_setup = true;            ///< mlockall + SCHED_FIFO for the loop's thread
  /// A CPU for the loop's thread alone (experiment::RunRequest::cpu): the console's own threads (web server,
  /// stream) are kept off it from the start; -1: wherever the kernel puts them.
  int cpu = -1;
  std::size_t max_body_bytes = 16 * 1024;  ///< larger requests are refused (413)
  int max_streams = 4;                   ///< live streams at once (more: 503)
  /// The access token of a non-loopback listener ("" = a random one). Never logged; ignored on loopback.
  std::string token;
};

/// The installed pages: $SOFTANKLE_WEB_DIR, else the checkout's web/, else PREFIX/share/softankle/web.
std::string default_web_dir();

/// A patient's fields as the page sends them (a JSON object: code, side, mass_kg, ..., rom_<direction>_deg,
/// limit_<direction>_deg, peak_speed_deg_s, peak_assistance_nm, peak_interaction_nm, notes; each the command line's
/// option of the same name). Sets *code when the body has one. Throws softankle::Error with one problem per field that
/// is not JSON, not a value of its type, or not a field; the values' ranges are session::validate()'s to check.
session::PatientChanges patient_fields(const std::string& json_text, std::string* code);

/// A patient as the API sends it (GET /api/patients: code, side, mass_kg, ..., rom_<direction>_deg,
/// limit_<direction>_deg, peak_*, notes, created_at, updated_at), JSON text: the fields patient_fields() reads.
std::string patient_json_text(const session::Patient& p);
/// A patient's record as GET /api/patients/CODE sends it ({"patient", "sessions", "assessments"}), JSON text.
/// Throws softankle::Error naming the code when there is no such patient.
std::string patient_record_json_text(const session::Database& db, const std::string& code);

/// Whether a listen host is loopback only ("127.0.0.1", "127.x.y.z", "::1", "localhost").
bool is_loopback(const std::string& host);

class Console {
 public:
  /// Opens the database, loads the pages, binds the socket. Throws softankle::Error for bad options (listen address,
  /// subject, backend, a folder without the pages, a port in use).
  explicit Console(ConsoleOptions options);
  ~Console();  ///< shutdown()
  Console(const Console&) = delete;
  Console& operator=(const Console&) = delete;

  /// The page's address, "http://HOST:PORT/" (with "?token=..." when one is needed).
  std::string url() const;
  /// The access token ("" when listening on loopback only).
  const std::string& token() const;
  int port() const;
  /// Serves on the calling thread until shutdown().
  void serve();
  /// A protective stop of the running job (waits for it to end and be recorded), then the server stops. Idempotent;
  /// from any thread but the one serving.
  void shutdown();

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace softankle::console
