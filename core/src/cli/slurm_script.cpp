// kincal slurm-script: the sbatch scripts that run a batch as a Slurm job array (one shard per
// task, kincal batch --shard slurm --resume) and the merge after it (--dependency=afterok).
#include <boost/program_options.hpp>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>

#include "batch_support.hpp"
#include "commands.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"

namespace po = boost::program_options;
namespace fs = std::filesystem;
using nlohmann::json;

namespace kincal::cli {

namespace {

/// A word for bash: in single quotes, a single quote as '\''.
std::string quoted(const std::string& s) {
  std::string out = "'";
  for (const char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

/// An #SBATCH value: letters, digits and : - _ . , + only (it sits in a comment line).
std::string sbatchValue(const po::variables_map& vm, const char* option) {
  const std::string v = vm[option].as<std::string>();
  if (v.empty() || v.find_first_not_of("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789:-_.,+") !=
                       std::string::npos) {
    throw UsageError{format("--%s \"%s\": expected letters, digits and : - _ . , + only", option, v.c_str())};
  }
  return v;
}

}  // namespace

int slurmScriptCommand(const Args& args) {
  po::options_description desc("kincal slurm-script");
  desc.add_options()("dataset", po::value<std::string>(), "dataset folder or dataset.json")(
      "config", po::value<std::string>(), "run config applied to each session (default: batch's)")(
      "array", po::value<long long>(), "shards: the job array's tasks")(
      "output,o", po::value<std::string>(), "folder for the results (the scripts go to DIR/slurm/)")(
      "partition", po::value<std::string>(), "#SBATCH --partition")("time", po::value<std::string>(),
                                                                     "#SBATCH --time of each task and of the merge")(
      "mem", po::value<std::string>(), "#SBATCH --mem of each task")(
      "jobs,j", po::value<int>()->default_value(1), "sessions at a time in each task (--cpus-per-task)")(
      "force", "overwrite existing scripts");
  po::positional_options_description positional;
  positional.add("dataset", 1);
  bool help = false;
  const auto vm = parseArgs(args, desc, positional, help);
  if (help) {
    printCommandHelp(std::cout,
                     "kincal slurm-script DATASET --config CONFIG --array N -o DIR [--partition P] [--time T] "
                     "[--mem M] [-j J] [--force]",
                     "Writes the sbatch scripts that run a batch on a Slurm cluster: DIR/slurm/batch.sbatch, a job "
                     "array of N tasks each running kincal batch --shard slurm, and DIR/slurm/merge.sbatch, the "
                     "merge chained after it (afterok), and DIR/slurm/submit.sh, which submits both. Nothing is submitted here. "
                     "docs/cluster.md has the whole path.",
                     "kincal slurm-script data/samples --config configs/batch.json --array 4 -o results/batch",
                     "0 written; 2 bad usage or input (an option Slurm would misread, scripts there already)", desc);
    return kExitOk;
  }
  if (!vm.count("dataset")) throw UsageError{"DATASET is required"};
  if (!vm.count("array")) throw UsageError{"--array N is required (the number of shards)"};
  if (!vm.count("output")) throw UsageError{"-o DIR is required"};
  const long long n = vm["array"].as<long long>();
  if (n < 1 || n > 10000) throw UsageError{format("--array: expected 1..10000, got %lld", n)};
  const int jobs = vm["jobs"].as<int>();
  if (jobs < 1 || jobs > 256) throw UsageError{format("-j: expected 1..256, got %d", jobs)};
  std::string directives;
  for (const char* option : {"partition", "time", "mem"}) {
    if (vm.count(option)) directives += format("#SBATCH --%s=%s\n", option, sbatchValue(vm, option).c_str());
  }
  std::string merge_directives = directives;
  if (vm.count("mem")) {  // the merge reads rows only: the time and partition, not the memory
    merge_directives = "";
    for (const char* option : {"partition", "time"}) {
      if (vm.count(option)) merge_directives += format("#SBATCH --%s=%s\n", option, sbatchValue(vm, option).c_str());
    }
  }
  // Checked now, not when the array runs: the dataset, the config and the folder.
  const fs::path dataset = fs::absolute(vm["dataset"].as<std::string>()).lexically_normal();
  const std::size_t sessions = datasetSessions(dataset).size();
  std::string config_arg;
  if (vm.count("config")) {
    const fs::path config = fs::absolute(vm["config"].as<std::string>()).lexically_normal();
    loadRunConfig(config.string(), {});
    config_arg = " --config " + quoted(config.string());
  }
  const fs::path out = fs::absolute(vm["output"].as<std::string>()).lexically_normal();
  if (fs::exists(out) && !fs::is_directory(out)) {
    throw IoError(out.string() + ": exists and is not a folder; expected the folder for the results");
  }
  const fs::path scripts = out / "slurm";
  const bool force = vm.count("force") > 0;
  for (const char* name : {"batch.sbatch", "merge.sbatch", "submit.sh"}) {
    if (fs::exists(scripts / name) && !force) {
      throw IoError((scripts / name).string() + ": exists already; expected a new file (hint: --force to overwrite)");
    }
  }
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (ec) throw IoError("/proc/self/exe: cannot find kincal's own path: " + ec.message());
  std::string env;
  if (const char* plugins = std::getenv("KINCAL_PLUGIN_PATH"); plugins && *plugins) {
    env = "export KINCAL_PLUGIN_PATH=" + quoted(plugins) + "\n";
  }
  const std::string logs = (scripts / "logs").string();
  const std::string batch = format(
      "#!/bin/bash\n"
      "# kincal batch as a Slurm job array: task I of %lld runs shard I (kincal slurm-script wrote this).\n"
      "# A task that is rerun skips the sessions done (--resume).\n"
      "#SBATCH --job-name=kincal-batch\n"
      "#SBATCH --array=0-%lld\n"
      "#SBATCH --cpus-per-task=%d\n"
      "#SBATCH --output=%s/batch-%%A_%%a.out\n"
      "%s"
      "set -euo pipefail\n%s"
      "exec %s batch %s%s -o %s --shard slurm --resume -j %d\n",
      n, n - 1, jobs, logs.c_str(), directives.c_str(), env.c_str(), quoted(self.string()).c_str(),
      quoted(dataset.string()).c_str(), config_arg.c_str(), quoted(out.string()).c_str(), jobs);
  const std::string merge = format(
      "#!/bin/bash\n"
      "# kincal merge of the %lld shards into summary.csv and summary.h5 (kincal slurm-script wrote this).\n"
      "#SBATCH --job-name=kincal-merge\n"
      "#SBATCH --output=%s/merge-%%j.out\n"
      "%s"
      "set -euo pipefail\n%s"
      "exec %s merge %s --force\n",
      n, logs.c_str(), merge_directives.c_str(), env.c_str(), quoted(self.string()).c_str(),
      quoted(out.string()).c_str());
  const std::string submit = format(
      "#!/bin/bash\n"
      "# Submits the job array, then the merge to start when every task of it ended with exit 0.\n"
      "set -euo pipefail\n"
      "array=$(sbatch --parsable %s)\n"
      "array=${array%%%%;*}\n"
      "merge=$(sbatch --parsable --dependency=afterok:\"$array\" %s)\n"
      "merge=${merge%%%%;*}\n"
      "echo \"submitted: job array $array (%lld shards), merge $merge after it\"\n",
      quoted((scripts / "batch.sbatch").string()).c_str(), quoted((scripts / "merge.sbatch").string()).c_str(), n);
  fs::create_directories(scripts / "logs");
  writeFileAtomically(scripts / "batch.sbatch", batch);
  writeFileAtomically(scripts / "merge.sbatch", merge);
  writeFileAtomically(scripts / "submit.sh", submit);
  fs::permissions(scripts / "submit.sh", fs::perms::owner_exec | fs::perms::group_exec | fs::perms::others_exec,
                  fs::perm_options::add);
  std::cout << format("slurm-script: %zu sessions in %lld shards (about %zu each)\n", sessions, n,
                      (sessions + static_cast<std::size_t>(n) - 1) / static_cast<std::size_t>(n));
  if (static_cast<std::size_t>(n) > sessions) {
    std::cout << "  note: more shards than sessions; some tasks will have nothing to do\n";
  }
  std::cout << "wrote " << (scripts / "batch.sbatch").string() << "\nwrote " << (scripts / "merge.sbatch").string()
            << "\nwrote " << (scripts / "submit.sh").string() << "\nsubmit with: bash " << (scripts / "submit.sh").string()
            << "\n";
  return kExitOk;
}

}  // namespace kincal::cli
