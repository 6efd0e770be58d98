#include "kincal/error.hpp"

namespace kincal {

// Key functions: the vtables and type information of the errors live in the core library.
Error::~Error() = default;
InputError::~InputError() = default;
ConfigError::~ConfigError() = default;
IoError::~IoError() = default;
PluginError::~PluginError() = default;
IdentifiabilityError::~IdentifiabilityError() = default;
UnreachableError::~UnreachableError() = default;

}  // namespace kincal
