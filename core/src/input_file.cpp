// Bounded reading of input files and JSON documents (see kincal/input_file.hpp).
#include "kincal/input_file.hpp"
#include "kincal/output_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <nlohmann/json.hpp>
#include <vector>

#include "kincal/error.hpp"
#include "kincal/format.hpp"

using nlohmann::json;

namespace kincal {

namespace {

const char* fileKind(mode_t mode) {
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISSOCK(mode)) return "a socket";
  return "not a file";
}

std::string role(const std::string& what) { return what.empty() ? std::string("a file") : what; }

/// Refuses what is not a regular file, or is larger than the limit.
void checkStat(const struct stat& st, const std::string& path, const std::string& what, std::uint64_t limit) {
  if (S_ISDIR(st.st_mode)) throw IoError(path + ": is a directory; expected " + role(what) + " (a regular file)");
  if (!S_ISREG(st.st_mode)) {
    throw IoError(path + ": is not a regular file (" + fileKind(st.st_mode) + "); expected " + role(what) +
                  " (a regular file)");
  }
  if (static_cast<std::uint64_t>(st.st_size) > limit) {
    throw IoError(format("%s: %llu bytes is larger than the input size limit of %llu bytes (hint: set "
                         "KINCAL_MAX_INPUT_BYTES to raise it)",
                         path.c_str(), static_cast<unsigned long long>(st.st_size),
                         static_cast<unsigned long long>(limit)));
  }
}

std::string escapeToken(const std::string& key) {
  std::string out;
  for (const char c : key) {
    if (c == '~') {
      out += "~0";
    } else if (c == '/') {
      out += "~1";
    } else {
      out += c;
    }
  }
  return out;
}

/// Builds the document like nlohmann's own DOM parser, and knows at every step the JSON pointer
/// of the value being read, so the depth limit and out-of-range numbers are reported with it.
class BoundedSax {
 public:
  explicit BoundedSax(const std::string& text) : text_(text) {}

  bool null() { return value(nullptr); }
  bool boolean(bool v) { return value(v); }
  bool number_integer(json::number_integer_t v) { return value(v); }
  bool number_unsigned(json::number_unsigned_t v) { return value(v); }
  bool number_float(json::number_float_t v, const json::string_t&) { return value(v); }
  bool string(json::string_t& v) { return value(std::move(v)); }
  bool binary(json::binary_t& v) { return value(json::binary(v)); }
  bool start_object(std::size_t) { return open(json::value_t::object); }
  bool start_array(std::size_t) { return open(json::value_t::array); }
  bool key(json::string_t& k) {
    keys_.back() = k;
    slot_ = &(*stack_.back())[k];
    return true;
  }
  bool end_object() { return close(); }
  bool end_array() { return close(); }
  bool parse_error(std::size_t position, const std::string& token, const nlohmann::detail::exception& e) {
    if (e.id == 406) {
      // A number the lexer read but that does not fit a double.
      std::size_t line = 1, column = 1;
      const std::size_t start = position >= token.size() ? position - token.size() : 0;
      for (std::size_t i = 0; i < start && i < text_.size(); ++i) {
        if (text_[i] == '\n') {
          ++line;
          column = 1;
        } else {
          ++column;
        }
      }
      problem_ = format("%s (line %zu, column %zu): the number %s is out of range; expected a finite number "
                        "(a double, at most 1.8e308 in magnitude)",
                        shownPointer(nextPointer()).c_str(), line, column, token.c_str());
    } else {
      problem_ = std::string("not valid JSON: ") + e.what();
    }
    return false;
  }

  json& result() { return root_; }
  const std::string& problem() const { return problem_; }

 private:
  /// The pointer of the value about to be stored.
  std::string nextPointer() const {
    std::string out;
    for (std::size_t i = 0; i < stack_.size(); ++i) {
      const json& level = *stack_[i];
      const bool last = i + 1 == stack_.size();
      out.push_back('/');
      if (level.is_array()) {
        out.append(std::to_string(last ? level.size() : level.size() - 1));
      } else {
        out.append(escapeToken(keys_[i]));
      }
    }
    return out.empty() ? "/" : out;
  }
  static std::string shownPointer(const std::string& p) {
    if (p.size() <= 200) return p;
    return p.substr(0, 96) + "/.../" + p.substr(p.size() - 96);
  }

  template <class V>
  json* store(V&& v) {
    if (stack_.empty()) {
      root_ = json(std::forward<V>(v));
      return &root_;
    }
    if (stack_.back()->is_array()) {
      stack_.back()->emplace_back(std::forward<V>(v));
      return &stack_.back()->back();
    }
    *slot_ = json(std::forward<V>(v));
    return slot_;
  }
  template <class V>
  bool value(V&& v) {
    store(std::forward<V>(v));
    return true;
  }
  bool open(json::value_t type) {
    if (static_cast<int>(stack_.size()) >= kMaxJsonDepth) {
      problem_ = format("%s: nested deeper than %d arrays and objects; expected at most %d levels",
                        shownPointer(nextPointer()).c_str(), kMaxJsonDepth, kMaxJsonDepth);
      return false;
    }
    stack_.push_back(store(type));
    keys_.emplace_back();
    return true;
  }
  bool close() {
    stack_.pop_back();
    keys_.pop_back();
    return true;
  }

  const std::string& text_;
  json root_;
  std::vector<json*> stack_;
  std::vector<std::string> keys_;
  json* slot_ = nullptr;
  std::string problem_;
};

}  // namespace

std::uint64_t maxInputBytes() {
  const char* text = std::getenv("KINCAL_MAX_INPUT_BYTES");
  if (text == nullptr || *text == '\0') return kDefaultMaxInputBytes;
  std::uint64_t value = 0;
  for (const char* c = text; *c; ++c) {
    if (*c < '0' || *c > '9' || value > (UINT64_MAX - 9) / 10) {
      throw InputError(std::string("KINCAL_MAX_INPUT_BYTES: expected a whole number of bytes >= 1, got \"") + text +
                       "\"");
    }
    value = value * 10 + static_cast<std::uint64_t>(*c - '0');
  }
  if (value < 1) throw InputError("KINCAL_MAX_INPUT_BYTES: expected a whole number of bytes >= 1, got \"0\"");
  return value;
}

namespace {

/// The stat of `path`, checked by checkStat against `limit`; throws IoError when it cannot be read.
struct stat checkedStat(const std::string& path, const std::string& what, std::uint64_t limit) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    const int error = errno;
    throw IoError(path + ": cannot open the file; expected a readable file, got \"" + std::strerror(error) +
                  "\" (hint: check the path and the permissions)");
  }
  checkStat(st, path, what, limit);
  return st;
}

}  // namespace

std::uint64_t inputFileSize(const std::string& path, const std::string& what) {
  const struct stat st = checkedStat(path, what, maxInputBytes());
  noteInput(path);  // an output of this run may never be this file
  return static_cast<std::uint64_t>(st.st_size);
}

std::string readInputFile(const std::string& path, const std::string& what) {
  const std::uint64_t limit = maxInputBytes();
  struct stat st = checkedStat(path, what, limit);
  // O_NONBLOCK: should the path have been replaced by a FIFO since the stat, open does not wait.
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NOCTTY | O_NONBLOCK);
  if (fd < 0) {
    const int error = errno;
    throw IoError(path + ": cannot open the file; expected a readable file, got \"" + std::strerror(error) +
                  "\" (hint: check the path and the permissions)");
  }
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  if (::fstat(fd, &st) != 0) {
    const int error = errno;
    throw IoError(path + ": cannot read the file: " + std::strerror(error));
  }
  checkStat(st, path, what, limit);
  noteInput(path);  // an output of this run may never be this file
  std::string text;
  text.reserve(static_cast<std::size_t>(st.st_size));
  char buffer[1 << 16];
  while (true) {
    const ssize_t count = ::read(fd, buffer, sizeof buffer);
    if (count < 0) {
      if (errno == EINTR) continue;
      const int error = errno;
      throw IoError(path + ": cannot read the file; expected a readable file, got \"" + std::strerror(error) + "\"");
    }
    if (count == 0) break;
    if (text.size() + static_cast<std::size_t>(count) > limit) {
      throw IoError(format("%s: more than %llu bytes (the input size limit; the file grew while it was read) "
                           "(hint: set KINCAL_MAX_INPUT_BYTES to raise it)",
                           path.c_str(), static_cast<unsigned long long>(limit)));
    }
    text.append(buffer, static_cast<std::size_t>(count));
  }
  return text;
}

json parseJsonText(const std::string& text, const std::string& where) {
  BoundedSax sax(text);
  bool ok = false;
  try {
    ok = json::sax_parse(text, &sax);
  } catch (const json::exception& e) {
    throw ConfigError(where + ": not valid JSON: " + e.what());
  }
  if (!ok) {
    throw ConfigError(where + ": " + (sax.problem().empty() ? std::string("not valid JSON") : sax.problem()));
  }
  return std::move(sax.result());
}

json readJsonFile(const std::string& path, const std::string& what) {
  return parseJsonText(readInputFile(path, what), path);
}

}  // namespace kincal
