// libFuzzer harness: the bytes as the body of the console's POST /api/patients (console::patient_fields()), then, when
// it parses, applied to a new patient and validated as the server does (session::validate()). A refused body or
// patient is a softankle::Error; anything else escaping, a crash or a sanitizer report is a finding.
#include <cstddef>
#include <cstdint>
#include <string>

#include "softankle/console/console.hpp"
#include "softankle/session/patient.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    std::string code;
    const softankle::session::PatientChanges c =
        softankle::console::patient_fields(std::string(reinterpret_cast<const char*>(data), size), &code);
    softankle::session::Patient p;
    p.code = code;
    c.apply(&p, /*adding=*/true);
    softankle::session::validate(p);
  } catch (const softankle::Error&) {
  }
  return 0;
}
