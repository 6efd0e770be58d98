// Result files through the HDF5 module (core/src/hdf5/module.hpp), opened at the first result file
// or HDF5 string a process reads or writes: libkincal does not link libhdf5.
#include <dlfcn.h>

#include <filesystem>
#include <mutex>

#include "hdf5/module.hpp"
#include "kincal/error.hpp"
#include "kincal/hdf5_strings.hpp"
#include "kincal/isolated.hpp"
#include "kincal/output_file.hpp"
#include "kincal/results.hpp"

namespace fs = std::filesystem;

namespace kincal {

namespace {

struct Hdf5Module {
  hdf5::ResultImageFn image = nullptr;
  hdf5::ReadResultFileFn read = nullptr;
  hdf5::ReadStringsFn strings = nullptr;
};

template <class Fn>
Fn entry(void* handle, const char* name) {
  return reinterpret_cast<Fn>(dlsym(handle, name));
}

/// The module next to this library (the build's lib/ folder, or the installed library folder),
/// loaded once and kept until exit. Throws IoError when it cannot be loaded or is not this build's.
const Hdf5Module& hdf5Module() {
  static Hdf5Module module;
  static std::once_flag once;
  std::call_once(once, [] {
    Dl_info self{};
    if (dladdr(reinterpret_cast<void*>(&hdf5Module), &self) == 0 || self.dli_fname == nullptr) {
      throw IoError("cannot locate libkincal (dladdr) to load the HDF5 module next to it");
    }
    const std::string file = (fs::path(self.dli_fname).parent_path() / hdf5::kModuleFile).string();
    void* handle = dlopen(file.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (handle == nullptr) {
      const char* why = dlerror();
      throw IoError(file + ": cannot load the HDF5 module (HDF5 result files): " + (why ? why : "?") +
                    " (hint: reinstall kincal; the module is built and installed with libkincal)");
    }
    const auto abi = entry<hdf5::AbiFn>(handle, "kincal_hdf5_abi");
    Hdf5Module m;
    m.image = entry<hdf5::ResultImageFn>(handle, "kincal_hdf5_result_image");
    m.read = entry<hdf5::ReadResultFileFn>(handle, "kincal_hdf5_read_result_file");
    m.strings = entry<hdf5::ReadStringsFn>(handle, "kincal_hdf5_read_strings");
    if (abi == nullptr || abi() != hdf5::kAbi || m.image == nullptr || m.read == nullptr || m.strings == nullptr) {
      dlclose(handle);
      throw IoError(file + ": not the HDF5 module of this libkincal (hint: reinstall kincal)");
    }
    module = m;
  });
  return module;
}

}  // namespace

void writeResultFile(OutputFile& out, const ResultGroup& root) {
  std::vector<char> image;
  {
    // libhdf5's lock is taken while the image is built: no child is forked meanwhile
    // (kincal/isolated.hpp; a child forked then would wait for that lock forever).
    const std::lock_guard<std::mutex> fork_guard(childForkMutex());
    hdf5Module().image(out.path(), root, image);
  }
  out.write(image.data(), image.size());
  out.commit();
}

void writeResultFile(const std::string& path, const ResultGroup& root, bool force) {
  OutputFile out(path, force);
  writeResultFile(out, root);
}

ResultGroup readResultFileInProcess(const std::string& path) {
  ResultGroup root;
  hdf5Module().read(path, root);
  return root;
}

std::vector<std::string> readVariableLengthStrings(const std::string& path, std::int64_t id, bool is_attribute,
                                                   std::size_t count, const std::string& object) {
  std::vector<std::string> strings;
  hdf5Module().strings(path, id, is_attribute, count, object, strings);
  return strings;
}

}  // namespace kincal
