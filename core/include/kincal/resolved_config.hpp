/// @file
/// A parsed run config written out again with every key of each of its stages, defaults filled
/// in: the document `kincal config --defaults` prints and `/provenance` keeps as `config_resolved`.
/// `kincal run` takes it, to the same result.
#pragma once

#include <nlohmann/json.hpp>

#include "kincal/config.hpp"

namespace kincal {

/// The resolved config of `config`; `doc` (the document it was parsed from) gives the `notes`.
nlohmann::ordered_json resolvedConfig(const RunConfig& config, const nlohmann::json& doc);

}  // namespace kincal
