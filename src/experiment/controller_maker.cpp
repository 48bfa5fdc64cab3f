#include "softankle/control/factory.hpp"
#include "softankle/experiment/simulate.hpp"

namespace softankle::experiment {

runtime::ControllerMaker default_controller_maker() {
  return [](const std::string& name, const std::string& controller_file,
            const sim::RunSetup& setup) -> std::unique_ptr<control::Controller> {
    const control::ControllerConfig cfg = controller_file.empty() ? control::load_named_controller_config(name)
                                                                  : control::load_controller_config(controller_file);
    // An oracle is handed the plant's true robot (with the subject's foot left out: it stays a disturbance).
    const bool oracle = cfg.oracle || (name.size() > 7 && name.compare(name.size() - 7, 7, "-oracle") == 0);
    return control::make_controller(name, cfg, oracle ? setup.truth : setup.nominal);
  };
}

}  // namespace softankle::experiment
