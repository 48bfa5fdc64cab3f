// softankle command line: thin; each subcommand parses, calls the library, prints.
// Exit codes: 0 success, 1 a check failed (gains-check, faults), 2 bad input (arguments, files, values).
#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>

#include "commands.hpp"
#include "softankle/core/error.hpp"

int main(int argc, char** argv) {
  CLI::App app{"softankle: the compliant ankle rehabilitation robot (model, simulated robot, controllers, "
               "experiments)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", softankle::apps::version());
  // CLI11's own errors (a bad or missing option) start with "error: " as every other error of the command line.
  app.failure_message(
      [](const CLI::App* a, const CLI::Error& e) { return "error: " + CLI::FailureMessage::simple(a, e); });
  softankle::apps::Registry reg;
  softankle::apps::add_model_commands(app, reg);
  softankle::apps::add_sim_commands(app, reg);
  softankle::apps::add_control_commands(app, reg);
  softankle::apps::add_experiment_commands(app, reg);
  softankle::apps::add_runtime_commands(app, reg);
  softankle::apps::add_faults_command(app, reg);
  softankle::apps::add_serve_sim_command(app, reg);
  softankle::apps::add_session_commands(app, reg);
  softankle::apps::add_console_command(app, reg);
  softankle::apps::add_study_commands(app, reg);
  softankle::apps::add_tune_commands(app, reg);
  softankle::apps::add_identify_commands(app, reg);
  softankle::apps::add_calibrate_commands(app, reg);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  try {
    return reg.run();
  } catch (const softankle::Error& e) {
    const bool several = e.problems().size() > 1;
    std::fprintf(stderr, "error:%s%s\n", several ? "\n" : " ", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  }
}
