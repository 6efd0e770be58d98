// The help every command prints: usage, what it does, an example, exit codes, options.
#include <iostream>
#include <sstream>

#include "commands.hpp"

namespace kincal::cli {

namespace {

/// `text` wrapped at spaces to lines of at most `width` bytes, each prefixed by `indent`.
std::string wrapParagraph(const std::string& text, std::size_t width, const std::string& indent) {
  std::istringstream words(text);
  std::string word, line, out;
  while (words >> word) {
    if (!line.empty() && line.size() + 1 + word.size() > width) {
      out += indent + line + "\n";
      line.clear();
    }
    line += (line.empty() ? "" : " ") + word;
  }
  if (!line.empty()) out += indent + line + "\n";
  return out;
}

}  // namespace

void printCommandHelp(std::ostream& out, const std::string& usage, const std::string& what,
                      const std::string& example, const std::string& exit_codes,
                      const boost::program_options::options_description& desc) {
  out << "usage: " << usage << "\n\n"
      << wrapParagraph(what, 98, "") << "\nexample:\n  " << example << "\n\nexit codes:\n"
      << wrapParagraph(exit_codes, 96, "  ") << "\n"
      << desc;
}

}  // namespace kincal::cli
