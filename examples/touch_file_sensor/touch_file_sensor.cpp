// An example sensor plugin a lab would write: touches measured by other means (a motion-capture
// system, a goniometer) in a JSON file {"touches": [{"id", "target" (mm), "q" (rad)}, ...]} — the
// touch file of kincal identify — delivered as a Recording with touches and no swing.
#include <fstream>
#include <kincal/error.hpp>
#include <kincal/format.hpp>
#include <kincal/sensor_plugin.hpp>

namespace {

class TouchFile final : public kincal::SensorPlugin {
 public:
  kincal::Recording read(const kincal::ModelDescription& model, const nlohmann::json& options,
                         const std::string& where) const override {
    if (!options.is_object() || !options.contains("file") || !options["file"].is_string()) {
      throw kincal::ConfigError(where + "/file: expected the touch file's path (a string)");
    }
    for (const auto& item : options.items()) {
      if (item.key() != "file") throw kincal::ConfigError(where + "/" + item.key() + ": unknown key; known: file");
    }
    const std::string path = options["file"].get<std::string>();
    std::ifstream in(path);
    if (!in) throw kincal::IoError(path + ": cannot open the touch file");
    nlohmann::json doc = nlohmann::json::parse(in, nullptr, false);
    if (doc.is_discarded() || !doc.is_object() || !doc.contains("touches") || !doc["touches"].is_array()) {
      throw kincal::InputError(path + ": expected {\"touches\": [...]}");
    }
    kincal::Recording rec;
    rec.session = path;
    rec.subject = "touch_file";
    rec.model = model.name;
    for (const auto& j : model.joints) rec.joint_names.push_back(j.name);
    const auto dof = static_cast<Eigen::Index>(model.joints.size());
    for (std::size_t i = 0; i < doc["touches"].size(); ++i) {
      const nlohmann::json& t = doc["touches"][i];
      const std::string at = kincal::format("%s: /touches/%zu", path.c_str(), i);
      if (!t.contains("id") || !t["id"].is_string()) throw kincal::InputError(at + "/id: expected a string");
      if (!t.contains("target") || !t["target"].is_array() || t["target"].size() != 3) {
        throw kincal::InputError(at + "/target: expected 3 numbers (mm)");
      }
      if (!t.contains("q") || !t["q"].is_array() || static_cast<Eigen::Index>(t["q"].size()) != dof) {
        throw kincal::InputError(kincal::format("%s/q: expected %ld joint angles (rad)", at.c_str(), static_cast<long>(dof)));
      }
      kincal::Touch touch;
      touch.id = t["id"].get<std::string>();
      touch.point = touch.id;
      for (int a = 0; a < 3; ++a) touch.target_mm[a] = t["target"][static_cast<std::size_t>(a)].get<double>();
      touch.q.resize(dof);
      for (Eigen::Index k = 0; k < dof; ++k) touch.q[k] = t["q"][static_cast<std::size_t>(k)].get<double>();
      if (t.contains("q_spread")) {
        touch.q_spread.resize(dof);
        for (Eigen::Index k = 0; k < dof; ++k) touch.q_spread[k] = t["q_spread"][static_cast<std::size_t>(k)].get<double>();
      }
      touch.position_sigma_mm = t.value("position_sigma_mm", 0.0);
      touch.wrist_at_home = t.value("wrist_at_home", false);
      rec.touches.push_back(std::move(touch));
    }
    rec.files.push_back({path, ""});
    return rec;
  }
};

}  // namespace

KINCAL_PLUGIN(TouchFile, "sensor", "touch_file", "1.0.0",
              "example: touches from a JSON touch file (built out of tree)")
