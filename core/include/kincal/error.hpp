/// @file
/// kincal's exception hierarchy. Every message has the shape
/// `<where>: <what>; expected <x>, got <y> (hint: <fix>)` where those parts apply.
#pragma once

#include <stdexcept>
#include <string>

namespace kincal {

/// Base of every error kincal throws on bad input, I/O or plugin problems.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

/// Bad values given by the user: a parameter, a posture, a file's content.
class InputError : public Error {
 public:
  using Error::Error;
};

/// A configuration problem; the message starts with the JSON pointer.
class ConfigError : public InputError {
 public:
  using InputError::InputError;
};

/// A file that cannot be read or written (names the file and, for HDF5, the object path).
class IoError : public Error {
 public:
  using Error::Error;
};

/// A plugin that cannot be found, loaded or used (names the file or the plugin).
class PluginError : public Error {
 public:
  using Error::Error;
};

/// A requested quantity the data cannot determine (names the parameters or combination).
class IdentifiabilityError : public Error {
 public:
  using Error::Error;
};

/// Inverse kinematics could not reach its target (names the target and why).
class UnreachableError : public InputError {
 public:
  using InputError::InputError;
};

}  // namespace kincal
