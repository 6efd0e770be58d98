// The dh_table model: a body model described in the config (or in a JSON file it names), so a lab
// can try its own DH table without compiling anything. Options:
//   {"table": { ...model description... }}   or   {"file": "path/to/model.json"}
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "kincal/error.hpp"
#include "kincal/input_file.hpp"
#include "kincal/model_plugin.hpp"

namespace {

class DhTableModel final : public kincal::ModelPlugin {
 public:
  kincal::ModelDescription describe(const nlohmann::json& options, const std::string& where) const override {
    if (!options.is_object()) {
      throw kincal::ConfigError(where + ": dh_table needs options {\"table\": {...}} or {\"file\": \"model.json\"}");
    }
    for (const auto& item : options.items()) {
      if (item.key() != "table" && item.key() != "file") {
        throw kincal::ConfigError(where + "/" + item.key() + ": unknown option; allowed: table, file");
      }
    }
    const bool has_table = options.contains("table");
    const bool has_file = options.contains("file");
    if (has_table == has_file) {
      throw kincal::ConfigError(where + ": dh_table needs exactly one of \"table\" and \"file\"; got " +
                                (has_table ? "both" : "neither"));
    }
    if (has_table) return kincal::modelDescriptionFromJson(options["table"], where + "/table");
    if (!options["file"].is_string()) {
      throw kincal::ConfigError(where + "/file: expected a file name, got " + options["file"].dump());
    }
    const std::string file = options["file"].get<std::string>();
    std::ifstream in(file);
    if (!in) throw kincal::IoError(file + ": cannot open the model description");
    return kincal::modelDescriptionFromJson(kincal::readJsonFile(file, "a model description"), file);
  }
};

}  // namespace

KINCAL_PLUGIN(DhTableModel, "model", "dh_table", "1.0.0",
              "a body model read from the config's DH table (options: table or file)")
