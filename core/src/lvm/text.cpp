// Text helpers of the .lvm and CSV reader: UTF-8 checks and conversion, quoting for messages,
// tag lines, blank lines, number-looking cells.
#include "lvm/text.hpp"

namespace kincal::lvm {


bool isValidUtf8(std::string_view s) {
  std::size_t i = 0;
  const std::size_t n = s.size();
  while (i < n) {
    const auto c = static_cast<unsigned char>(s[i]);
    if (c < 0x80) {
      ++i;
      continue;
    }
    std::size_t length = 0;
    std::uint32_t code = 0;
    if (c >= 0xC2 && c <= 0xDF) {
      length = 2;
      code = c & 0x1Fu;
    } else if (c >= 0xE0 && c <= 0xEF) {
      length = 3;
      code = c & 0x0Fu;
    } else if (c >= 0xF0 && c <= 0xF4) {
      length = 4;
      code = c & 0x07u;
    } else {
      return false;
    }
    if (i + length > n) return false;
    for (std::size_t k = 1; k < length; ++k) {
      const auto d = static_cast<unsigned char>(s[i + k]);
      if ((d & 0xC0u) != 0x80u) return false;
      code = (code << 6) | (d & 0x3Fu);
    }
    if ((length == 3 && code < 0x800) || (length == 4 && (code < 0x10000 || code > 0x10FFFF)) ||
        (code >= 0xD800 && code <= 0xDFFF)) {
      return false;
    }
    i += length;
  }
  return true;
}

// UTF-8 text of a field: kept when it is valid UTF-8, else read as Latin-1.
std::string toUtf8(std::string_view s) {
  bool ascii = true;
  for (const char c : s) {
    if (static_cast<unsigned char>(c) >= 0x80) {
      ascii = false;
      break;
    }
  }
  if (ascii || isValidUtf8(s)) return std::string(s);
  std::string out;
  out.reserve(s.size() + s.size() / 4);
  for (const char c : s) {
    const auto b = static_cast<unsigned char>(c);
    if (b < 0x80) {
      out.push_back(c);
    } else {
      out.push_back(static_cast<char>(0xC0u | (b >> 6)));
      out.push_back(static_cast<char>(0x80u | (b & 0x3Fu)));
    }
  }
  return out;
}


// A cell for a message: quoted, UTF-8, at most ~40 characters.
std::string quoted(std::string_view s) {
  std::string text = toUtf8(s);
  constexpr std::size_t kMax = 40;
  if (text.size() > kMax) {
    std::size_t cut = kMax;
    while (cut > 0 && (static_cast<unsigned char>(text[cut]) & 0xC0u) == 0x80u) --cut;
    text.resize(cut);
    text += "...";
  }
  return "\"" + text + "\"";
}

std::string shortestNumber(double value) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
  return std::string(buffer, result.ptr);
}

std::string joinQuoted(const std::vector<std::string>& names) {
  std::string out;
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (i > 0) out += ", ";
    out += quoted(names[i]);
  }
  return out;
}

// True when `line` is `tag` followed only by separators or spaces (tags are recognised before the
// file's separator is known, and LabVIEW pads them with separators).
bool isTagLine(std::string_view line, std::string_view tag) {
  if (line.size() < tag.size() || line.compare(0, tag.size(), tag) != 0) return false;
  for (std::size_t i = tag.size(); i < line.size(); ++i) {
    const char c = line[i];
    if (c != '\t' && c != ',' && c != ' ') return false;
  }
  return true;
}

bool isBlank(std::string_view line, char separator) {
  for (const char c : line) {
    if (c != separator && c != ' ' && c != '\t') return false;
  }
  return true;
}

bool isChannelHeaderTag(std::string_view key) {
  return std::find(std::begin(kChannelHeaderTags), std::end(kChannelHeaderTags), key) !=
         std::end(kChannelHeaderTags);
}

bool startsWithIgnoreCase(std::string_view s, std::string_view prefix) {
  if (s.size() < prefix.size()) return false;
  for (std::size_t i = 0; i < prefix.size(); ++i) {
    if (std::tolower(static_cast<unsigned char>(s[i])) != prefix[i]) return false;
  }
  return true;
}

// A first cell that is meant as a number (possibly a bad one) rather than a header tag.
bool looksNumeric(std::string_view cell) {
  cell = trimSpaces(cell);
  if (cell.empty()) return true;
  const char c = cell.front();
  if ((c >= '0' && c <= '9') || c == '+' || c == '-' || c == '.' || c == ',') return true;
  return startsWithIgnoreCase(cell, "nan") || startsWithIgnoreCase(cell, "inf");
}

// The start of a number cut off by the end of the file (`1.5e`, `-`, `2.`).
bool isUnfinishedNumber(std::string_view cell) {
  cell = trimSpaces(cell);
  if (cell.empty()) return false;
  for (const char c : cell) {
    if (!((c >= '0' && c <= '9') || c == '+' || c == '-' || c == '.' || c == ',' || c == 'e' ||
          c == 'E')) {
      return false;
    }
  }
  const char last = cell.back();
  return last == 'e' || last == 'E' || last == '+' || last == '-' || last == '.';
}

}  // namespace kincal::lvm
