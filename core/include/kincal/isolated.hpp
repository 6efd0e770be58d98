/// @file
/// Running a piece of work that may crash in a forked child process with resource limits, and
/// getting its result back as bytes. kincal reads every HDF5 file it did not write itself this
/// way (result files, golden files, batch summaries, study shards, `file_replay` recordings):
/// libhdf5 can crash on a damaged object header, and no check through its API tells such a header
/// apart before it is decoded (docs/fuzzing.md). A crash, a limit passed or a hang in the child
/// becomes an error of the parent naming the file; the parent stays whole and writes nothing.
///
/// The child: `fork()`; no core dump (RLIMIT_CORE 0); RLIMIT_AS at what it inherited plus
/// `memory_bytes` (left out in sanitizer builds, whose shadow memory the limit cannot tell
/// apart); RLIMIT_CPU `cpu_seconds`; killed when the parent thread that forked it ends; SIGINT,
/// SIGTERM, SIGHUP at their defaults (the parent's handlers remove the parent's temporary files,
/// never the child's business). It runs `work`, sends its bytes (or the kincal::Error it threw:
/// its class and message) through a pipe and ends with `_exit(0)` (no atexit handlers, no static
/// destructors: libhdf5's close callbacks never run in the child). The parent reads the pipe with
/// a wall-clock limit, `wall_seconds`, and kills the child when it is passed.
#pragma once

#include <cstdint>
#include <functional>
#include <mutex>
#include <string>

namespace kincal {

/// The limits of a child. Defaults: memory 2 GiB + 4 × the input size limit
/// (kincal/input_file.hpp), CPU 300 s, wall clock 1800 s; `KINCAL_CHILD_MEMORY_MB`,
/// `KINCAL_CHILD_CPU_SECONDS`, `KINCAL_CHILD_WALL_SECONDS` (whole numbers >= 1) set others.
struct ChildLimits {
  std::uint64_t memory_bytes = 0;
  unsigned cpu_seconds = 0;
  unsigned wall_seconds = 0;
};

/// The default limits, with the environment's overrides. Throws InputError for a malformed variable.
ChildLimits defaultChildLimits();

/// How a failure of the child is reported: `SUBJECT (ACTOR REASON)`, e.g. subject
/// `r.h5: not a readable kincal result`, actor `libhdf5`, reason `crashed while reading it: SIGSEGV`.
struct ChildDescription {
  std::string subject;
  std::string actor;
};

/// Runs `work` in a child with `limits` and returns what it returned. When `work` throws a
/// kincal::Error, the parent throws the same class (InputError, ConfigError, IoError,
/// PluginError, IdentifiabilityError, UnreachableError, else Error) with the same message; a
/// std::bad_alloc becomes InputError `SUBJECT (ACTOR needed more than N MB of memory while reading
/// it ...)`; another exception std::runtime_error with its message (a defect, as in the parent).
/// A child that dies by a signal, passes a limit or ends without an answer becomes InputError:
/// `SUBJECT (ACTOR crashed while reading it: SIGSEGV)`, `... used more than N s of CPU ...`,
/// `... did not finish within N s ...`, `... ended with exit status N ...`. Throws IoError when
/// no child can be started (pipe, fork).
std::string runInChild(const std::function<std::string()>& work, const ChildLimits& limits,
                       const ChildDescription& description);

/// Whether a child's address space is limited (false in sanitizer builds, see above).
bool childMemoryLimited();

/// Held while a child is forked. A thread that holds a lock of a library the children use (libhdf5's
/// global lock, while it writes a result) must hold this mutex for that time, so that no child
/// starts with that lock taken by a thread that does not exist in the child.
std::mutex& childForkMutex();

}  // namespace kincal
