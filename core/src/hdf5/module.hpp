/// @file
/// The HDF5 module, libkincal_hdf5.so: the result file writer and reader and the variable-length
/// string reader, the only code that calls libhdf5 (file_replay aside). libkincal does not link it:
/// core/src/hdf5_module.cpp opens the module, from the folder libkincal itself was loaded from,
/// at the first result file a process writes or reads, so that a process without one (fk,
/// identify) never loads libhdf5 and the ~30 libraries it brings (curl, ssh, Kerberos, LDAP).
/// Internal: the module is built and installed with libkincal, and the two agree on `kAbi`.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "kincal/results.hpp"

namespace kincal::hdf5 {

/// The module's file name, next to libkincal.so.
inline constexpr const char* kModuleFile = "libkincal_hdf5.so";
/// Changed whenever an entry point's signature changes: a module of another build is refused.
inline constexpr int kAbi = 1;

/// The file image of `root` (HDF5's core driver, nothing written to disk); `path` names it in
/// errors. Throws IoError.
std::vector<char> resultImage(const std::string& path, const ResultGroup& root);
/// kincal::readResultFile (kincal/results.hpp).
ResultGroup readResultFile(const std::string& path);
/// kincal::readVariableLengthStrings (kincal/hdf5_strings.hpp).
std::vector<std::string> readVariableLengthStrings(const std::string& path, std::int64_t id, bool is_attribute,
                                                   std::size_t count, const std::string& object);

/// The entry points the module exports (extern "C", looked up by dlsym); each forwards to the
/// function above, exceptions included.
using AbiFn = int (*)();
using ResultImageFn = void (*)(const std::string& path, const ResultGroup& root, std::vector<char>& image);
using ReadResultFileFn = void (*)(const std::string& path, ResultGroup& root);
using ReadStringsFn = void (*)(const std::string& path, std::int64_t id, bool is_attribute, std::size_t count,
                               const std::string& object, std::vector<std::string>& strings);

}  // namespace kincal::hdf5
