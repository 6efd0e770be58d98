/// @file
/// Output files that are safe under concurrency, signals and mistakes. Every file kincal writes
/// (results, summaries, simulated sessions) goes through `OutputFile`:
///  - the target is checked before any work: it names a file (not a folder, no trailing '/'),
///    its parent is a folder (missing folders are created when the file is written), an existing
///    target is a regular file (never a FIFO, device, socket, folder or symbolic link) and is
///    replaced only with `force`, and it is not an input of the same run;
///  - the content goes to a temporary of a unique name in the target's folder, created
///    exclusively (O_EXCL), so a process only ever removes temporaries it created;
///  - on SIGINT, SIGTERM or SIGHUP the handler removes every temporary of the process (and the
///    private temporary folders listed with noteTemporaryFolder) and exits with 128 + the signal
///    (130, 143, 129);
///  - `commit` takes an exclusive lock on the target's folder, checks the target again (still a
///    regular file or absent, not an input, and the same file as when the run began: a writer
///    that finds another writer's result refuses), then moves the temporary into place
///    atomically (a hard link without `force`, which never replaces anything; rename with it).
/// Inputs are compared by file identity (device and inode), not by name: `noteInput` records
/// them, and every read through `readFileBytes` notes its file.
#pragma once

#include <sys/types.h>

#include <cstddef>
#include <string>

namespace kincal {

/// Records `path` as an input of this process: an output may never be the same file. Paths that
/// do not exist are ignored. Thread-safe.
void noteInput(const std::string& path);

/// Forgets `path` as an input: for a file this process wrote itself and read back to amend it
/// (batch's summary gains its quality columns), which is its own output, not the run's input.
void forgetInput(const std::string& path);

/// Throws IoError when `path` exists and is the same file as a noted input.
void checkNotAnInput(const std::string& path);

/// A file being written; see the file comment. Not copyable.
class OutputFile {
 public:
  /// Checks `path` as an output now (before the work) and remembers what is there. Throws
  /// IoError naming the path and the problem.
  OutputFile(std::string path, bool force);
  /// Removes the temporary unless committed.
  ~OutputFile();
  OutputFile(const OutputFile&) = delete;
  OutputFile& operator=(const OutputFile&) = delete;

  const std::string& path() const { return path_; }
  /// The temporary's name (empty before the first write).
  const std::string& temporary() const { return temp_; }
  /// Appends bytes to the temporary (created on the first call, with any missing parent
  /// folders). Throws IoError with the cause first (`file too large`, `no space left on device`).
  void write(const char* data, std::size_t size);
  /// Moves the temporary to the path (an empty file when nothing was written). On any failure
  /// the temporary is removed, the path is left as it was, and IoError names the cause.
  void commit();
  /// Removes the temporary now (when not committed).
  void discard() noexcept;

 private:
  [[noreturn]] void fail(const std::string& message);
  void create();

  std::string path_, folder_, temp_;
  bool force_ = false;
  bool existed_ = false;  ///< the target existed when the run began
  dev_t dev_ = 0;         ///< and was this file
  ino_t ino_ = 0;
  int fd_ = -1;
  int slot_ = -1;  ///< the temporary's entry in the signal handler's list
  bool committed_ = false;
  bool failed_ = false;  ///< a write or the commit failed: the temporary is gone for good
};

/// Writes `bytes` to `path` through an OutputFile.
void writeOutputFile(const std::string& path, const std::string& bytes, bool force);

/// Makes `folder` ready to hold outputs: an existing folder, or created with its parents. Throws
/// IoError when it (or a parent) is a file, or it cannot be created.
void prepareOutputFolder(const std::string& folder);

/// Lists `folder`, a private temporary folder of this process (an absolute name), for the signal
/// handler: on SIGINT, SIGTERM or SIGHUP it is removed with what it holds (folders in it up to 8
/// deep) before the exit. Returns the entry `forgetTemporaryFolder` takes (-1 when the name is
/// too long or 64 folders are listed already: that folder is then not removed on a signal).
int noteTemporaryFolder(const std::string& folder);

/// Takes `entry` (from noteTemporaryFolder; -1 does nothing) off the signal handler's list.
void forgetTemporaryFolder(int entry);

/// Installs the SIGINT, SIGTERM and SIGHUP handlers that remove this process' temporaries and
/// exit 128 + signal (a signal the parent ignores stays ignored), and ignores SIGXFSZ, so a write
/// past the file size limit fails with an error instead of killing the process. Call once, early.
void installOutputSignalHandlers();

}  // namespace kincal
