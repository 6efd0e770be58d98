// libFuzzer harness: session.json (readSession, as `kincal run`/`batch` read it). Bad content must
// end as kincal::Error naming the file; anything else that escapes is a defect. A session that was
// read must come back unchanged through sessionToJson and sessionFromJson (the documented round
// trip), so the writer never produces a document the reader refuses.
#include <cstddef>
#include <cstdint>

#include "fuzz_support.hpp"
#include "kincal/error.hpp"
#include "kincal/session.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static kincal::fuzz::ScratchFile file("-session.json");
  const std::string& path = file.write(data, size);
  kincal::Session session;
  try {
    session = kincal::readSession(path);
  } catch (const kincal::Error&) {
    return 0;  // refused with a named error: what the reader must do
  }
  nlohmann::json written = kincal::sessionToJson(session);
  try {
    const kincal::Session again = kincal::sessionFromJson(written, "round trip");
    if (kincal::sessionToJson(again) != written) kincal::fuzz::violated("session changed in the round trip");
  } catch (const kincal::Error& e) {
    kincal::fuzz::violated(std::string("sessionToJson wrote what sessionFromJson refuses: ") + e.what());
  }
  return 0;
}
