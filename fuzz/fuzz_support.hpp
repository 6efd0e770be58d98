// What the libFuzzer harnesses share: a scratch file for the readers that take a path.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <unistd.h>

namespace kincal::fuzz {

/// One scratch file per fuzzing process (in $TMPDIR, else /tmp), rewritten with every input and
/// removed at exit. The readers under test get its path, as the command line would give them one.
class ScratchFile {
 public:
  explicit ScratchFile(const char* suffix) {
    const char* dir = std::getenv("TMPDIR");
    path_ = std::string(dir && *dir ? dir : "/tmp") + "/kincal-fuzz-XXXXXX" + suffix;
    const int fd = mkstemps(path_.data(), static_cast<int>(std::string(suffix).size()));
    if (fd < 0) {
      std::perror("kincal fuzz: cannot create the scratch file");
      std::abort();
    }
    close(fd);
  }
  ~ScratchFile() { std::remove(path_.c_str()); }
  ScratchFile(const ScratchFile&) = delete;
  ScratchFile& operator=(const ScratchFile&) = delete;

  /// Replaces the file's content with `size` bytes of `data`; returns its path.
  const std::string& write(const std::uint8_t* data, std::size_t size) {
    std::FILE* f = std::fopen(path_.c_str(), "wb");
    if (!f || (size > 0 && std::fwrite(data, 1, size, f) != size) || std::fclose(f) != 0) {
      std::perror("kincal fuzz: cannot write the scratch file");
      std::abort();
    }
    return path_;
  }

 private:
  std::string path_;
};

/// Aborts with a message: a broken property of the code under test (libFuzzer saves the input).
[[noreturn]] inline void violated(const std::string& what) {
  std::fprintf(stderr, "kincal fuzz: %s\n", what.c_str());
  std::abort();
}

}  // namespace kincal::fuzz
