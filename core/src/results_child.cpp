// Result files read in a child process (kincal/isolated.hpp), and the tree's bytes between the
// child and the parent.
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <string>

#include "kincal/error.hpp"
#include "kincal/input_file.hpp"
#include "kincal/isolated.hpp"
#include "kincal/results.hpp"

namespace fs = std::filesystem;

namespace kincal {

namespace {

void putCount(std::string& out, std::uint64_t n) { out.append(reinterpret_cast<const char*>(&n), sizeof n); }

void putText(std::string& out, const std::string& s) {
  putCount(out, s.size());
  out += s;
}

void putValue(std::string& out, const ResultValue& v) {
  out += static_cast<char>(v.kind);
  putCount(out, v.dims.size());
  for (const std::size_t d : v.dims) putCount(out, d);
  putCount(out, v.numbers.size());
  out.append(reinterpret_cast<const char*>(v.numbers.data()), v.numbers.size() * sizeof(double));
  putCount(out, v.strings.size());
  for (const auto& s : v.strings) putText(out, s);
  putText(out, v.units);
}

void putGroup(std::string& out, const ResultGroup& g) {
  putCount(out, g.attributes.size());
  for (const auto& [name, v] : g.attributes) {
    putText(out, name);
    putValue(out, v);
  }
  putCount(out, g.datasets.size());
  for (const auto& [name, v] : g.datasets) {
    putText(out, name);
    putValue(out, v);
  }
  putCount(out, g.groups.size());
  for (const auto& [name, sub] : g.groups) {
    putText(out, name);
    putGroup(out, sub);
  }
}

struct Reader {
  const std::string& bytes;
  std::size_t at = 0;

  void need(std::uint64_t n) const {
    if (n > bytes.size() - at) throw Error("a reading process's answer ends early (a defect)");
  }
  std::uint64_t count() {
    std::uint64_t n = 0;
    need(sizeof n);
    std::memcpy(&n, bytes.data() + at, sizeof n);
    at += sizeof n;
    return n;
  }
  std::string text() {
    const std::uint64_t n = count();
    need(n);
    std::string s = bytes.substr(at, n);
    at += n;
    return s;
  }
  ResultValue value() {
    ResultValue v;
    need(1);
    v.kind = static_cast<ResultValue::Kind>(bytes[at++]);
    const std::uint64_t rank = count();
    need(rank * sizeof(std::uint64_t));
    for (std::uint64_t k = 0; k < rank; ++k) v.dims.push_back(count());
    const std::uint64_t n = count();
    need(n * sizeof(double));
    v.numbers.resize(n);
    // An empty vector's data() may be null, and memcpy's arguments must never be (even for 0 bytes).
    if (n > 0) std::memcpy(v.numbers.data(), bytes.data() + at, n * sizeof(double));
    at += n * sizeof(double);
    const std::uint64_t ns = count();
    need(ns * sizeof(std::uint64_t));
    for (std::uint64_t k = 0; k < ns; ++k) v.strings.push_back(text());
    v.units = text();
    return v;
  }
  void group(ResultGroup& g) {
    for (std::uint64_t k = count(); k > 0; --k) {
      const std::string name = text();
      g.attributes[name] = value();
    }
    for (std::uint64_t k = count(); k > 0; --k) {
      const std::string name = text();
      g.datasets[name] = value();
    }
    for (std::uint64_t k = count(); k > 0; --k) {
      const std::string name = text();
      group(g.groups[name]);
    }
  }
};

}  // namespace

std::string encodeResultTree(const ResultGroup& root) {
  std::string out;
  putGroup(out, root);
  return out;
}

ResultGroup decodeResultTree(const std::string& bytes) {
  Reader r{bytes};
  ResultGroup root;
  r.group(root);
  if (r.at != bytes.size()) throw Error("a reading process's answer has bytes after the tree (a defect)");
  return root;
}

ResultGroup readResultFile(const std::string& path) {
  // What needs no libhdf5 is checked here, in this process (which also notes the file as an input
  // of the run, so that no output may replace it); the rest in the child.
  std::error_code ec;
  if (!fs::exists(path, ec)) throw IoError(path + ": no such file");
  inputFileSize(path, "an HDF5 file");
  const std::string bytes = runInChild([&] { return encodeResultTree(readResultFileInProcess(path)); },
                                       defaultChildLimits(), {path + ": not a readable kincal result", "libhdf5"});
  return decodeResultTree(bytes);
}

}  // namespace kincal
