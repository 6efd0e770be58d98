// Work that may crash, run in a forked child with resource limits (see kincal/isolated.hpp).
#include "kincal/isolated.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/time.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <fstream>
#include <new>
#include <stdexcept>

#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/input_file.hpp"

#if defined(__SANITIZE_ADDRESS__)
#define KINCAL_CHILD_SANITIZED 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(memory_sanitizer) || __has_feature(thread_sanitizer)
#define KINCAL_CHILD_SANITIZED 1
#endif
#endif

namespace kincal {

namespace {

/// A whole number >= 1 from the environment, or `fallback` when the variable is not set.
std::uint64_t envNumber(const char* name, std::uint64_t fallback) {
  const char* text = std::getenv(name);
  if (text == nullptr || *text == '\0') return fallback;
  std::uint64_t value = 0;
  bool digits = true;
  for (const char* c = text; *c && digits; ++c) {
    digits = *c >= '0' && *c <= '9' && value <= (std::uint64_t{1} << 40);
    if (digits) value = value * 10 + static_cast<std::uint64_t>(*c - '0');
  }
  if (!digits || value < 1 || value > (std::uint64_t{1} << 40)) {
    throw InputError(std::string(name) + ": expected a whole number >= 1, got \"" + text + "\"");
  }
  return value;
}

// What the child sends: one tag byte, then the payload up to the end of the pipe.
constexpr char kTagBytes = 'B';      // the work's bytes
constexpr char kTagError = 'E';      // a kincal::Error: one class byte, then the message
constexpr char kTagNoMemory = 'M';   // std::bad_alloc
constexpr char kTagException = 'X';  // another exception: its message

char errorClass(const Error& e) {
  if (dynamic_cast<const ConfigError*>(&e)) return 'C';
  if (dynamic_cast<const UnreachableError*>(&e)) return 'U';
  if (dynamic_cast<const InputError*>(&e)) return 'I';
  if (dynamic_cast<const IoError*>(&e)) return 'O';
  if (dynamic_cast<const PluginError*>(&e)) return 'P';
  if (dynamic_cast<const IdentifiabilityError*>(&e)) return 'D';
  return 'G';
}

[[noreturn]] void rethrow(char cls, const std::string& message) {
  switch (cls) {
    case 'C': throw ConfigError(message);
    case 'U': throw UnreachableError(message);
    case 'I': throw InputError(message);
    case 'O': throw IoError(message);
    case 'P': throw PluginError(message);
    case 'D': throw IdentifiabilityError(message);
    default: throw Error(message);
  }
}

bool writeAll(int fd, const char* data, std::size_t size) {
  while (size > 0) {
    const ssize_t n = ::write(fd, data, size);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    data += n;
    size -= static_cast<std::size_t>(n);
  }
  return true;
}

/// The child's address space now (VmSize), in bytes; 0 when unknown.
std::uint64_t addressSpaceBytes() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmSize:", 0) == 0) return std::strtoull(line.c_str() + 7, nullptr, 10) * 1024;
  }
  return 0;
}

[[noreturn]] void childMain(int fd, pid_t parent, const std::function<std::string()>& work, const ChildLimits& limits) {
  ::prctl(PR_SET_PDEATHSIG, SIGKILL);
  if (::getppid() != parent) ::_exit(125);
  for (const int s : {SIGINT, SIGTERM, SIGHUP, SIGXCPU, SIGPIPE, SIGSEGV, SIGBUS, SIGABRT, SIGFPE, SIGILL}) {
    std::signal(s, SIG_DFL);
  }
  struct rlimit core {0, 0};
  ::setrlimit(RLIMIT_CORE, &core);
  struct rlimit cpu {limits.cpu_seconds, limits.cpu_seconds + 2};
  ::setrlimit(RLIMIT_CPU, &cpu);
#ifndef KINCAL_CHILD_SANITIZED
  const std::uint64_t now = addressSpaceBytes();
  if (now > 0) {
    struct rlimit as {now + limits.memory_bytes, now + limits.memory_bytes};
    ::setrlimit(RLIMIT_AS, &as);
  }
#endif
  std::string out;
  try {
    out = kTagBytes + work();
  } catch (const std::bad_alloc&) {
    out = std::string(1, kTagNoMemory);
  } catch (const Error& e) {
    out = std::string(1, kTagError) + errorClass(e) + e.what();
  } catch (const std::exception& e) {
    out = std::string(1, kTagException) + e.what();
  } catch (...) {
    out = std::string(1, kTagException) + "an exception that is not a std::exception";
  }
  ::_exit(writeAll(fd, out.data(), out.size()) ? 0 : 124);
}

std::string signalName(int s) {
  const char* abbrev = ::sigabbrev_np(s);
  return abbrev ? std::string("SIG") + abbrev : format("signal %d", s);
}

}  // namespace

ChildLimits defaultChildLimits() {
  ChildLimits l;
  const std::uint64_t mb = envNumber("KINCAL_CHILD_MEMORY_MB", 0);
  l.memory_bytes = mb > 0 ? mb << 20 : (std::uint64_t{2} << 30) + 4 * maxInputBytes();
  l.cpu_seconds = static_cast<unsigned>(std::min<std::uint64_t>(envNumber("KINCAL_CHILD_CPU_SECONDS", 300), 1u << 30));
  l.wall_seconds = static_cast<unsigned>(std::min<std::uint64_t>(envNumber("KINCAL_CHILD_WALL_SECONDS", 1800), 1u << 30));
  return l;
}

bool childMemoryLimited() {
#ifdef KINCAL_CHILD_SANITIZED
  return false;
#else
  return true;
#endif
}

std::mutex& childForkMutex() {
  static std::mutex mutex;
  return mutex;
}

std::string runInChild(const std::function<std::string()>& work, const ChildLimits& limits,
                       const ChildDescription& description) {
  const auto fail = [&](const std::string& reason) -> InputError {
    return InputError(description.subject + " (" + description.actor + " " + reason + ")");
  };
  int fds[2];
  pid_t pid = -1;
  {
    std::unique_lock<std::mutex> lock(childForkMutex());
    if (::pipe2(fds, O_CLOEXEC) != 0) {
      throw IoError(description.subject.substr(0, description.subject.find(':')) + ": cannot start a reading process: " +
                    std::strerror(errno));
    }
    std::fflush(nullptr);
    const pid_t parent = ::getpid();
    pid = ::fork();
    if (pid == 0) {
      lock.release();  // the child's copy of the mutex stays taken; nothing in the child takes it
      ::close(fds[0]);
      childMain(fds[1], parent, work, limits);
    }
    const int error = errno;
    ::close(fds[1]);
    if (pid < 0) {
      ::close(fds[0]);
      throw IoError(description.subject.substr(0, description.subject.find(':')) + ": cannot start a reading process: " +
                    std::strerror(error));
    }
  }
  // Read everything the child sends, within the wall-clock limit.
  std::string data;
  bool timed_out = false;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(limits.wall_seconds);
  char buffer[65536];
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now()).count();
    if (left <= 0) {
      timed_out = true;
      break;
    }
    struct pollfd p {fds[0], POLLIN, 0};
    const int ready = ::poll(&p, 1, static_cast<int>(std::min<long long>(left, 60000)));
    if (ready < 0 && errno == EINTR) continue;
    if (ready == 0) continue;
    const ssize_t n = ::read(fds[0], buffer, sizeof buffer);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    data.append(buffer, static_cast<std::size_t>(n));
  }
  ::close(fds[0]);
  if (timed_out) ::kill(pid, SIGKILL);
  int status = 0;
  struct rusage usage {};
  while (::wait4(pid, &status, 0, &usage) < 0) {
    if (errno != EINTR) throw IoError(description.subject + ": lost the reading process: " + std::strerror(errno));
  }
  const double cpu = static_cast<double>(usage.ru_utime.tv_sec + usage.ru_stime.tv_sec) +
                     1e-6 * static_cast<double>(usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
  if (timed_out) {
    throw fail(format("did not finish reading it within %u s (hint: KINCAL_CHILD_WALL_SECONDS raises the limit)",
                      limits.wall_seconds));
  }
  if (WIFSIGNALED(status)) {
    const int s = WTERMSIG(status);
    if (s == SIGXCPU || (s == SIGKILL && cpu >= limits.cpu_seconds)) {
      throw fail(format("used more than %u s of CPU while reading it (hint: KINCAL_CHILD_CPU_SECONDS raises the limit)",
                        limits.cpu_seconds));
    }
    throw fail("crashed while reading it: " + signalName(s));
  }
  const int code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  if (code != 0 || data.empty()) {
    throw fail(format("ended while reading it with exit status %d and no answer", code));
  }
  const std::string payload = data.substr(1);
  switch (data[0]) {
    case kTagBytes: return payload;
    case kTagError:
      if (payload.empty()) break;
      rethrow(payload[0], payload.substr(1));
    case kTagNoMemory:
      throw fail(format("needed more than %llu MB of memory while reading it (hint: KINCAL_CHILD_MEMORY_MB raises the "
                        "limit)",
                        static_cast<unsigned long long>(limits.memory_bytes >> 20)));
    case kTagException: throw std::runtime_error(payload);
    default: break;
  }
  throw fail("sent an answer that is not one");
}

}  // namespace kincal
