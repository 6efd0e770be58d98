#include "kincal/sensor_plugin.hpp"

#include "kincal/error.hpp"

namespace kincal {

SimulatedSession SensorPlugin::simulate(const ModelDescription&, const nlohmann::json&, const std::string& where) const {
  throw PluginError(where + ": this sensor plugin reads recordings and cannot simulate; expected a simulator "
                            "(hint: use \"virtual_subject\")");
}

}  // namespace kincal
