// libFuzzer harness: the HDF5 result reader (readResultFile, used by `inspect`, `check`, `compare`
// and the file_replay sensor's result input), called in this process (readResultFileInProcess:
// what readResultFile runs in its child), so that libFuzzer sees its coverage and its crashes.
// The input bytes are written to a scratch file and read. A file that is not a readable result
// must end as kincal::Error naming it; anything else that escapes is a defect. A tree that was
// read must compare equal to itself (NaN equals NaN).
#include <cstddef>
#include <cstdint>

#include "fuzz_support.hpp"
#include "kincal/error.hpp"
#include "kincal/results.hpp"

namespace {

void render(const kincal::ResultGroup& g) {
  for (const auto& [name, v] : g.attributes) (void)v.brief();
  for (const auto& [name, v] : g.datasets) (void)v.brief();
  for (const auto& [name, sub] : g.groups) render(sub);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static kincal::fuzz::ScratchFile file("-result.h5");
  const std::string& path = file.write(data, size);
  try {
    const kincal::ResultGroup root = kincal::readResultFileInProcess(path);
    render(root);
    if (!kincal::compareResults(root, root, {}).empty()) kincal::fuzz::violated("a result differs from itself");
  } catch (const kincal::Error&) {
    // refused with a named error: what the reader must do
  }
  return 0;
}
