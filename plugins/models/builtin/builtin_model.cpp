// One source for the four shipped models; CMake builds it once per model with
// KINCAL_BUILTIN_MODEL set to its name (dh12, dh11, dh6, dh4).
#include <nlohmann/json.hpp>

#include "builtin_models.hpp"
#include "kincal/error.hpp"
#include "kincal/model_plugin.hpp"

#ifndef KINCAL_BUILTIN_MODEL
#error "KINCAL_BUILTIN_MODEL must name the model"
#endif
#define KINCAL_STR2(x) #x
#define KINCAL_STR(x) KINCAL_STR2(x)

namespace {

class BuiltinModel final : public kincal::ModelPlugin {
 public:
  kincal::ModelDescription describe(const nlohmann::json& options, const std::string& where) const override {
    if (!options.is_null() && !(options.is_object() && options.empty())) {
      std::string keys;
      if (options.is_object()) {
        for (const auto& item : options.items()) keys += (keys.empty() ? "" : ", ") + item.key();
      }
      throw kincal::ConfigError(where + ": model \"" KINCAL_STR(KINCAL_BUILTIN_MODEL) "\" takes no options; got " +
                                (keys.empty() ? options.dump() : keys) +
                                " (hint: use the dh_table model to change the table)");
    }
    return kincal::builtin::KINCAL_BUILTIN_MODEL();
  }
};

}  // namespace

KINCAL_PLUGIN(BuiltinModel, "model", KINCAL_STR(KINCAL_BUILTIN_MODEL), "1.0.0",
              "shipped body model " KINCAL_STR(KINCAL_BUILTIN_MODEL) " (see kincal fk --model "
              KINCAL_STR(KINCAL_BUILTIN_MODEL) ")")
