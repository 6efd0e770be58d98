/// @file
/// kincal's exception hierarchy. Every message has the shape
/// `<where>: <what>; expected <x>, got <y> (hint: <fix>)` where those parts apply.
#pragma once

#include <stdexcept>
#include <string>

#include <boost/config.hpp>

namespace kincal {

/// Base of every error kincal throws on bad input, I/O or plugin problems.
/// The classes are exported and their destructors defined in the core library, so their vtables
/// live there: an error thrown by a plugin stays valid after the plugin's library is unloaded.
class BOOST_SYMBOL_VISIBLE Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
  ~Error() override;
};

/// Bad values given by the user: a parameter, a posture, a file's content.
class BOOST_SYMBOL_VISIBLE InputError : public Error {
 public:
  using Error::Error;
  ~InputError() override;
};

/// A configuration problem; the message starts with the JSON pointer.
class BOOST_SYMBOL_VISIBLE ConfigError : public InputError {
 public:
  using InputError::InputError;
  ~ConfigError() override;
};

/// A file that cannot be read or written (names the file and, for HDF5, the object path).
class BOOST_SYMBOL_VISIBLE IoError : public Error {
 public:
  using Error::Error;
  ~IoError() override;
};

/// A plugin that cannot be found, loaded or used (names the file or the plugin).
class BOOST_SYMBOL_VISIBLE PluginError : public Error {
 public:
  using Error::Error;
  ~PluginError() override;
};

/// A requested quantity the data cannot determine (names the parameters or combination).
class BOOST_SYMBOL_VISIBLE IdentifiabilityError : public Error {
 public:
  using Error::Error;
  ~IdentifiabilityError() override;
};

/// Inverse kinematics could not reach its target (names the target and why).
class BOOST_SYMBOL_VISIBLE UnreachableError : public InputError {
 public:
  using InputError::InputError;
  ~UnreachableError() override;
};

}  // namespace kincal
