// libFuzzer harness: the LabVIEW (.lvm) and CSV readers (parseLvm, parseCsv) and their --csv and
// --json views. Every input is read as .lvm with the default options and with a decimal comma plus
// non-finite values allowed, then as CSV. Bad content must end as kincal::InputError; anything
// else that escapes (another exception, a crash, a sanitizer report) is a defect. A table that was
// read must have the shape the header documents (every column and channel `rows` long).
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "fuzz_support.hpp"
#include "kincal/error.hpp"
#include "kincal/lvm.hpp"

namespace {

void checkShape(const kincal::LvmTable& t) {
  if (t.columns.size() != t.column_names.size()) kincal::fuzz::violated("columns and column_names differ in number");
  if (t.comments.size() != t.rows) kincal::fuzz::violated("comments are not `rows` long");
  if (t.segment_first_row.size() != t.segments) kincal::fuzz::violated("segment_first_row is not `segments` long");
  for (const auto& c : t.columns)
    if (c.size() != t.rows) kincal::fuzz::violated("a column is not `rows` long");
  for (const auto& ch : t.channels) {
    if (ch.values.size() != t.rows) kincal::fuzz::violated("a channel is not `rows` long");
    if (!ch.x.empty() && ch.x.size() != t.rows) kincal::fuzz::violated("a channel's x is not `rows` long");
    if (ch.column >= t.columns.size()) kincal::fuzz::violated("a channel's column is out of range");
  }
}

void readAs(bool csv, std::string_view text, const kincal::LvmOptions& options) {
  try {
    const kincal::LvmTable t = csv ? kincal::parseCsv(text, "fuzz.csv", options)
                                   : kincal::parseLvm(text, "fuzz.lvm", options);
    checkShape(t);
    (void)kincal::lvmToCsv(t);
    (void)kincal::lvmToJson(t);
  } catch (const kincal::InputError&) {
    // bad content, named: what the reader must do
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  readAs(false, text, {});
  kincal::LvmOptions comma;
  comma.default_decimal_separator = ',';
  comma.allow_non_finite = true;
  readAs(false, text, comma);
  readAs(true, text, {});
  return 0;
}
