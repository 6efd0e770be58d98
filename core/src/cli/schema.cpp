// kincal schema: the JSON Schema of a file format (the texts of docs/schema/, built in).
#include <boost/program_options.hpp>
#include <cstring>
#include <iostream>

#include "commands.hpp"

namespace po = boost::program_options;

namespace kincal::cli {

struct SchemaText {
  const char* name;
  const char* text;
};
extern const SchemaText kSchemas[];
extern const std::size_t kSchemaCount;

int schemaCommand(const Args& args) {
  po::options_description desc("options");
  desc.add_options()("format", po::value<std::string>(), "config, session or touches");
  po::positional_options_description positional;
  positional.add("format", 1);
  bool help = false;
  const auto vm = parseArgs(args, desc, positional, help);
  if (help) {
    printCommandHelp(std::cout, "kincal schema config|session|touches",
                     "Prints the JSON Schema (draft-07) of a file kincal reads: a run config, a session.json, or "
                     "the touch file of kincal identify; the same texts as docs/schema/. A file the schema refuses "
                     "kincal refuses too; kincal's own parser checks more (plugin, parameter, touch and gyro names, "
                     "the sensor file's bytes).",
                     "kincal schema session > session.schema.json", "0 printed; 2 bad usage (an unknown format)",
                     desc);
    return kExitOk;
  }
  if (!vm.count("format")) throw UsageError{"FORMAT is required (config, session or touches)"};
  const std::string name = vm["format"].as<std::string>();
  for (std::size_t i = 0; i < kSchemaCount; ++i) {
    if (name == kSchemas[i].name) {
      std::cout << kSchemas[i].text;
      return kExitOk;
    }
  }
  throw UsageError{"unknown format \"" + name + "\"; expected config, session or touches"};
}

}  // namespace kincal::cli
