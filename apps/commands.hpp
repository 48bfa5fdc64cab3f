#pragma once
// Subcommand registration for the softankle command line. Each add_* function declares its subcommands and sets
// what runs when one is chosen; main() runs it after parsing, so that errors map to exit codes in one place.
#include <CLI/CLI.hpp>

#include "softankle/core/error.hpp"
#include <functional>
#include <initializer_list>
#include <stdexcept>
#include <string>

namespace softankle::apps {

/// A bad argument or value given on the command line is a softankle::Error (exit code 2), as is every bad input.
using softankle::Error;

/// Holds the action of the chosen subcommand.
struct Registry {
  std::function<int()> action;
  int run() const { return action ? action() : 0; }
  /// Registers `fn` to run when `sub` is chosen.
  void on(CLI::App* sub, std::function<int()> fn) {
    sub->callback([this, fn]() { action = fn; });
  }
};

/// Calls `handler` on each of `signals` (interrupted system calls restart).
void install_signal_handler(void (*handler)(int), std::initializer_list<int> signals);
/// Calls `handler` on SIGINT and SIGTERM.
void install_stop_signal_handler(void (*handler)(int));

std::string version();
void add_model_commands(CLI::App& app, Registry& reg);  ///< ik, fk, workspace
void add_sim_commands(CLI::App& app, Registry& reg);    ///< simulate
void add_control_commands(CLI::App& app, Registry& reg);     ///< gains-check
void add_experiment_commands(CLI::App& app, Registry& reg);  ///< reproduce, sweep
void add_runtime_commands(CLI::App& app, Registry& reg);     ///< run, serve-sim, faults
void add_faults_command(CLI::App& app, Registry& reg);       ///< faults (the fault-injection matrix)
void add_serve_sim_command(CLI::App& app, Registry& reg);    ///< serve-sim (the simulated robot over UDP)
void add_session_commands(CLI::App& app, Registry& reg);    ///< patient add/list/show/edit, session run
void add_console_command(CLI::App& app, Registry& reg);     ///< console (the therapist's console)
void add_study_commands(CLI::App& app, Registry& reg);      ///< study run/collect/report, robustness
void add_tune_commands(CLI::App& app, Registry& reg);       ///< tune
void add_identify_commands(CLI::App& app, Registry& reg);   ///< identify
void add_calibrate_commands(CLI::App& app, Registry& reg);  ///< calibrate

}  // namespace softankle::apps
