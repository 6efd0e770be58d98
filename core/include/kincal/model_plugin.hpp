/// @file
/// The model plugin kind: a plugin that describes a body.
#pragma once

#include <nlohmann/json.hpp>

#include "kincal/model.hpp"
#include "kincal/plugin.hpp"

namespace kincal {

/// A model plugin returns the description of its body model. `options` is the config's
/// `model.options` object (empty for the built-in models; the table for `dh_table`); `where`
/// is the JSON pointer or file to name in errors. Throws ConfigError on bad options.
class KINCAL_API ModelPlugin : public Plugin {
 public:
  virtual ModelDescription describe(const nlohmann::json& options, const std::string& where) const = 0;
};

}  // namespace kincal
