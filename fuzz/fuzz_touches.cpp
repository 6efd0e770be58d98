// libFuzzer harness: the touch file of `kincal identify` (readTouches, for the shipped six-joint
// model dh6, its joint ranges of motion included).
// The reader is internal to the command (core/src/cli/identify.cpp), so that file is compiled into
// this harness. Bad content must end as kincal::Error naming the file and the JSON pointer;
// anything else that escapes is a defect.
#include <cstddef>
#include <cstdint>

#include "../core/src/cli/identify.cpp"
#include "../plugins/models/builtin/builtin_models.hpp"
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static kincal::fuzz::ScratchFile file("-touches.json");
  const std::string& path = file.write(data, size);
  static const kincal::ModelDescription model = kincal::builtin::dh6();
  try {
    const std::vector<kincal::Touch> touches = kincal::cli::readTouches(path, model);
    for (const auto& t : touches) {
      if (t.q.size() != 6) kincal::fuzz::violated("a touch without 6 joint angles was accepted");
      if (t.q_spread.size() != 0 && t.q_spread.size() != 6) kincal::fuzz::violated("q_spread of the wrong size accepted");
    }
  } catch (const kincal::Error&) {
    // refused with a named error: what the reader must do
  }
  return 0;
}
