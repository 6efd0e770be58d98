// libFuzzer harness: the run config (readConfigFile, parseRunConfig, throwConfigProblems, as
// `kincal run` reads it, with the names of the shipped plugins). Bad content must end as
// kincal::Error (every problem named by its JSON pointer); anything else that escapes is a defect.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "fuzz_support.hpp"
#include "kincal/config.hpp"
#include "kincal/error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static kincal::fuzz::ScratchFile file("-config.json");
  static const kincal::KnownPlugins known{{"dh4", "dh6", "dh11", "dh12", "dh_table"},
                                          {"ceres_lm", "linear_qr", "nlopt_simplex"},
                                          {"file_replay", "gyro_adc", "virtual_subject"}};
  const std::string& path = file.write(data, size);
  try {
    const nlohmann::json doc = kincal::readConfigFile(path);
    std::vector<std::string> problems;
    (void)kincal::parseRunConfig(doc, known, problems);
    std::vector<std::string> unchecked;
    (void)kincal::parseRunConfig(doc, {}, unchecked);
    kincal::throwConfigProblems(path, problems);
  } catch (const kincal::Error&) {
    // refused with a named error: what the reader must do
  }
  return 0;
}
