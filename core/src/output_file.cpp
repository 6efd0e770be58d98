// Output files: checked targets, unique exclusive temporaries, signal clean-up, input identity and
// the commit under a folder lock (see kincal/output_file.hpp).
#include "kincal/output_file.hpp"

#include <dirent.h>
#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <map>
#include <mutex>
#include <random>
#include <utility>

#include "kincal/error.hpp"
#include "kincal/format.hpp"

namespace fs = std::filesystem;

namespace kincal {

namespace {

/// strerror with a lower-case first letter, as the cause at the start of a message.
std::string cause(int err) {
  std::string s = std::strerror(err);
  if (!s.empty() && s[0] >= 'A' && s[0] <= 'Z' && !(s.size() > 1 && s[1] >= 'A' && s[1] <= 'Z')) {
    s[0] = static_cast<char>(s[0] - 'A' + 'a');
  }
  return s;
}

const char* kindOf(mode_t mode) {
  if (S_ISDIR(mode)) return "a folder";
  if (S_ISLNK(mode)) return "a symbolic link";
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  if (S_ISREG(mode)) return "a file";
  return "not a regular file";
}

// ---- the inputs of this process, by identity

std::mutex g_inputs_mutex;
std::map<std::pair<dev_t, ino_t>, std::string>& inputs() {
  static std::map<std::pair<dev_t, ino_t>, std::string> m;
  return m;
}

/// The noted input that is the file `st` describes, or "". An input whose name no longer leads
/// to that file (removed, replaced) is forgotten: its inode may have been reused since.
std::string inputOf(const struct stat& st) {
  std::lock_guard<std::mutex> lock(g_inputs_mutex);
  const auto it = inputs().find({st.st_dev, st.st_ino});
  if (it == inputs().end()) return std::string();
  struct stat now {};
  if (::stat(it->second.c_str(), &now) != 0 || now.st_dev != st.st_dev || now.st_ino != st.st_ino) {
    inputs().erase(it);
    return std::string();
  }
  return it->second;
}

void refuseInput(const std::string& path, const struct stat& st) {
  const std::string input = inputOf(st);
  if (!input.empty()) {
    throw IoError(path + ": is the same file as the input " + input +
                  " of this run; refused (an output never replaces an input; hint: choose another output)");
  }
}

// ---- the temporaries of this process, for the signal handler
//
// A fixed table the handler can read without locks or allocation: a slot is free (0), being
// filled (1) or holds a temporary's absolute name (2). The handler unlinks the names of the
// slots in state 2 and calls _exit, both async-signal-safe.
//
// The states and the names are two arrays, both initialised at compile time (zero, in .bss): a
// process touches the 2 KB of states and a name's page only when it makes a temporary. (One array
// of {state, name} slots was initialised at start-up, one page per slot: 512 page faults, about
// half the CPU time of `kincal --version`.)

constexpr int kSlots = 512;
constexpr std::size_t kNameMax = 4096;
constinit std::atomic<int> g_slot_state[kSlots]{};
constinit char g_slot_name[kSlots][kNameMax]{};
static_assert(std::atomic<int>::is_always_lock_free, "the signal handler needs lock-free atomics");

int claimSlot(const std::string& absolute) {
  if (absolute.size() >= kNameMax) return -1;
  for (int i = 0; i < kSlots; ++i) {
    int expected = 0;
    if (g_slot_state[i].compare_exchange_strong(expected, 1, std::memory_order_acq_rel)) {
      std::memcpy(g_slot_name[i], absolute.c_str(), absolute.size() + 1);
      g_slot_state[i].store(2, std::memory_order_release);
      return i;
    }
  }
  return -1;
}

void releaseSlot(int slot) {
  if (slot >= 0) g_slot_state[slot].store(0, std::memory_order_release);
}

// The private temporary folders (noteTemporaryFolder), in a table of the same kind.
constexpr int kFolderSlots = 64;
constinit std::atomic<int> g_folder_state[kFolderSlots]{};
constinit char g_folder_name[kFolderSlots][kNameMax]{};

/// Removes `name` (in the folder `parent`) and, when it is a folder, what it holds, `depth` levels
/// at most, with system calls alone (async-signal-safe, no allocation). Another thread may still
/// add files while this runs: a folder is listed again until it is empty, three times at most.
void removeTreeAt(int parent, const char* name, int depth) {
  if (::unlinkat(parent, name, 0) == 0 || errno == ENOENT) return;
  if (depth > 8) return;
  const int fd = ::openat(parent, name, O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
  if (fd < 0) return;
  for (int pass = 0; pass < 3; ++pass) {
    ::lseek(fd, 0, SEEK_SET);
    alignas(8) char buffer[2048];
    ssize_t n;
    while ((n = ::getdents64(fd, buffer, sizeof buffer)) > 0) {
      for (ssize_t at = 0; at < n;) {
        const auto* entry = reinterpret_cast<const struct dirent64*>(buffer + at);
        at += entry->d_reclen;
        const char* child = entry->d_name;
        if (child[0] == '.' && (child[1] == '\0' || (child[1] == '.' && child[2] == '\0'))) continue;
        removeTreeAt(fd, child, depth + 1);
      }
    }
    if (::unlinkat(parent, name, AT_REMOVEDIR) == 0 || errno != ENOTEMPTY) break;
  }
  ::close(fd);
}

extern "C" void removeTemporariesAndExit(int signal_number) {
  for (int i = 0; i < kSlots; ++i) {
    if (g_slot_state[i].load(std::memory_order_acquire) == 2) ::unlink(g_slot_name[i]);
  }
  for (int i = 0; i < kFolderSlots; ++i) {
    if (g_folder_state[i].load(std::memory_order_acquire) == 2) removeTreeAt(AT_FDCWD, g_folder_name[i], 0);
  }
  ::_exit(128 + signal_number);
}

/// A name no other process uses: the pid and 64 random bits.
std::string uniqueSuffix() {
  static std::mutex mutex;
  static std::mt19937_64 random = [] {
    std::random_device device;
    std::seed_seq seed{device(), device(), device(), device(), static_cast<unsigned>(::getpid())};
    return std::mt19937_64(seed);
  }();
  std::lock_guard<std::mutex> lock(mutex);
  return format("%ld.%016llx", static_cast<long>(::getpid()), static_cast<unsigned long long>(random()));
}

/// Checks the folder an output goes into: the nearest existing one of `folder` and its parents
/// must be a folder we may write in.
void checkFolder(const std::string& output, const fs::path& folder) {
  fs::path p = folder.empty() ? fs::path(".") : folder;
  while (true) {
    struct stat st {};
    if (::stat(p.c_str(), &st) == 0) {
      if (!S_ISDIR(st.st_mode)) {
        throw IoError(output + ": " + p.string() + " is " + kindOf(st.st_mode) +
                      ", not a folder; expected the folder to write in");
      }
      if (::access(p.c_str(), W_OK | X_OK) != 0) {
        throw IoError(output + ": " + cause(errno) + ": cannot write in the folder " + p.string());
      }
      return;
    }
    const int err = errno;
    if (err != ENOENT && err != ENOTDIR) throw IoError(output + ": " + cause(err) + ": " + p.string());
    // Missing (created later) or under a file: look further up.
    const fs::path up = p.parent_path();
    if (up == p) return;
    p = up.empty() ? fs::path(".") : up;
  }
}

}  // namespace

void noteInput(const std::string& path) {
  struct stat st {};
  if (path.empty() || ::stat(path.c_str(), &st) != 0) return;
  std::lock_guard<std::mutex> lock(g_inputs_mutex);
  inputs().emplace(std::make_pair(st.st_dev, st.st_ino), path);
}

void forgetInput(const std::string& path) {
  struct stat st {};
  if (path.empty() || ::stat(path.c_str(), &st) != 0) return;
  std::lock_guard<std::mutex> lock(g_inputs_mutex);
  inputs().erase(std::make_pair(st.st_dev, st.st_ino));
}

void checkNotAnInput(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0) refuseInput(path, st);
}

OutputFile::OutputFile(std::string path, bool force) : path_(std::move(path)), force_(force) {
  if (path_.empty()) throw IoError("output: empty file name; expected a file, e.g. results/out.h5");
  const fs::path p(path_);
  const std::string base = p.filename().string();
  if (path_.back() == '/' || base.empty() || base == "." || base == "..") {
    throw IoError(path_ + ": names a folder; expected a file name (e.g. " +
                  (path_.back() == '/' ? path_ : path_ + "/") + "result.h5)");
  }
  folder_ = p.parent_path().string();
  struct stat st {};
  if (::lstat(path_.c_str(), &st) == 0) {
    if (S_ISDIR(st.st_mode)) {
      throw IoError(path_ + ": is a folder; expected a file name (e.g. " + path_ + "/result.h5)");
    }
    if (!S_ISREG(st.st_mode)) {
      throw IoError(path_ + ": is " + kindOf(st.st_mode) +
                    "; refused (an output replaces only a regular file; hint: name a regular file)");
    }
    refuseInput(path_, st);
    if (!force_) throw IoError(path_ + ": exists already; expected a new file (hint: --force to overwrite)");
    existed_ = true;
    dev_ = st.st_dev;
    ino_ = st.st_ino;
  } else if (errno != ENOENT && errno != ENOTDIR) {
    throw IoError(path_ + ": " + cause(errno));
  }
  checkFolder(path_, p.parent_path());
}

OutputFile::~OutputFile() { discard(); }

void OutputFile::discard() noexcept {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  if (!temp_.empty() && !committed_) ::unlink(temp_.c_str());
  releaseSlot(slot_);
  slot_ = -1;
  if (!committed_) temp_.clear();
}

void OutputFile::fail(const std::string& message) {
  failed_ = true;
  discard();
  throw IoError(message);
}

void OutputFile::create() {
  const fs::path folder = folder_.empty() ? fs::path(".") : fs::path(folder_);
  std::error_code ec;
  if (!folder_.empty()) {
    checkFolder(path_, folder);
    fs::create_directories(folder, ec);
    if (ec) throw IoError(path_ + ": " + ec.message() + ": cannot create the folder " + folder_);
  }
  const std::string base = fs::path(path_).filename().string();
  for (int attempt = 0; attempt < 100; ++attempt) {
    const std::string name = (folder_.empty() ? std::string() : folder_ + "/") + base + "." + uniqueSuffix() + ".tmp";
    const std::string absolute = fs::absolute(name, ec).string();
    // Listed for the signal handler before it exists: a signal between the two removes nothing
    // of anyone else's, since the name carries this process' id.
    const int slot = claimSlot(ec ? name : absolute);
    const int fd = ::open(name.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC | O_NOFOLLOW, 0666);
    if (fd >= 0) {
      fd_ = fd;
      temp_ = name;
      slot_ = slot;
      return;
    }
    const int err = errno;
    releaseSlot(slot);
    if (err != EEXIST) throw IoError(path_ + ": " + cause(err) + ": cannot create a temporary file in " + folder.string());
  }
  throw IoError(path_ + ": cannot create a temporary file of a unique name in " + folder.string());
}

void OutputFile::write(const char* data, std::size_t size) {
  if (committed_) throw IoError(path_ + ": written already");
  if (failed_) throw IoError(path_ + ": an earlier write failed; nothing is written");
  if (fd_ < 0) create();
  while (size > 0) {
    const ssize_t n = ::write(fd_, data, size);
    if (n < 0) {
      if (errno == EINTR) continue;
      fail(path_ + ": " + cause(errno) + ": cannot write the temporary " + temp_ + " (nothing was written to " + path_ + ")");
    }
    data += n;
    size -= static_cast<std::size_t>(n);
  }
}

void OutputFile::commit() {
  if (committed_) throw IoError(path_ + ": written already");
  if (failed_) throw IoError(path_ + ": an earlier write failed; nothing is written");
  if (fd_ < 0) create();
  const int closed = ::close(fd_);
  fd_ = -1;
  if (closed != 0) {
    fail(path_ + ": " + cause(errno) + ": cannot write the temporary " + temp_ + " (nothing was written to " + path_ + ")");
  }
  // One writer at a time moves a result into this folder: the lock makes the check and the move
  // one step for every kincal process (and thread).
  const int folder_fd = ::open(folder_.empty() ? "." : folder_.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  struct Unlock {
    int fd;
    ~Unlock() {
      if (fd >= 0) ::close(fd);
    }
  } unlock{folder_fd};
  if (folder_fd >= 0) {
    while (::flock(folder_fd, LOCK_EX) != 0 && errno == EINTR) {
    }
  }
  struct stat st {};
  const bool present = ::lstat(path_.c_str(), &st) == 0;
  if (present) {
    if (!S_ISREG(st.st_mode)) {
      fail(path_ + ": is " + std::string(kindOf(st.st_mode)) +
           " now; refused (an output replaces only a regular file); this result was not written");
    }
    try {
      refuseInput(path_, st);
    } catch (const IoError& e) {
      fail(e.what());
    }
  }
  if (present && !existed_) {
    fail(path_ + ": another process wrote it while this one ran; left as it is, this result was not written" +
         (force_ ? std::string(" (hint: one writer per output file)") : std::string(" (hint: --force to overwrite)")));
  }
  if (present && (st.st_dev != dev_ || st.st_ino != ino_)) {
    fail(path_ + ": another process wrote it while this one ran; left as it is, this result was not written (hint: "
                 "one writer per output file)");
  }
  if (!present && existed_) {
    fail(path_ + ": another process removed or replaced it while this one ran; this result was not written");
  }
  if (!force_) {
    // A hard link never replaces anything: if a file appeared meanwhile, the link fails.
    if (::link(temp_.c_str(), path_.c_str()) == 0) {
      ::unlink(temp_.c_str());
      committed_ = true;
      releaseSlot(slot_);
      slot_ = -1;
      return;
    }
    const int err = errno;
    if (err == EEXIST) {
      fail(path_ + ": another process wrote it while this one ran; left as it is, this result was not written "
                   "(hint: --force to overwrite)");
    }
    if (err != EPERM && err != EOPNOTSUPP && err != EXDEV && err != EMLINK && err != ENOSYS) {
      fail(path_ + ": " + cause(err) + ": cannot move " + temp_ + " into place");
    }
    // A file system without hard links: the lock and the check above stand for them.
  }
  if (::rename(temp_.c_str(), path_.c_str()) != 0) {
    fail(path_ + ": " + cause(errno) + ": cannot move " + temp_ + " into place");
  }
  committed_ = true;
  releaseSlot(slot_);
  slot_ = -1;
}

void writeOutputFile(const std::string& path, const std::string& bytes, bool force) {
  OutputFile out(path, force);
  out.write(bytes.data(), bytes.size());
  out.commit();
}

void prepareOutputFolder(const std::string& folder) {
  if (folder.empty()) throw IoError("output folder: empty name; expected a folder, e.g. results/");
  struct stat st {};
  if (::stat(folder.c_str(), &st) == 0) {
    if (!S_ISDIR(st.st_mode)) {
      throw IoError(folder + ": is " + kindOf(st.st_mode) + ", not a folder; expected the folder to write the results in");
    }
    if (::access(folder.c_str(), W_OK | X_OK) != 0) {
      throw IoError(folder + ": " + cause(errno) + ": cannot write in this folder");
    }
    return;
  }
  const fs::path p(folder);
  checkFolder(folder, p.has_parent_path() ? p.parent_path() : fs::path("."));
  std::error_code ec;
  fs::create_directories(p, ec);
  if (ec) throw IoError(folder + ": " + ec.message() + ": cannot create the folder");
}

int noteTemporaryFolder(const std::string& folder) {
  if (folder.empty() || folder[0] != '/' || folder.size() >= kNameMax) return -1;
  for (int i = 0; i < kFolderSlots; ++i) {
    int expected = 0;
    if (g_folder_state[i].compare_exchange_strong(expected, 1, std::memory_order_acq_rel)) {
      std::memcpy(g_folder_name[i], folder.c_str(), folder.size() + 1);
      g_folder_state[i].store(2, std::memory_order_release);
      return i;
    }
  }
  return -1;
}

void forgetTemporaryFolder(int entry) {
  if (entry >= 0 && entry < kFolderSlots) g_folder_state[entry].store(0, std::memory_order_release);
}

void installOutputSignalHandlers() {
  for (const int s : {SIGINT, SIGTERM, SIGHUP}) {
    struct sigaction old {};
    if (::sigaction(s, nullptr, &old) == 0 && old.sa_handler == SIG_IGN) continue;
    struct sigaction action {};
    action.sa_handler = removeTemporariesAndExit;
    sigfillset(&action.sa_mask);
    ::sigaction(s, &action, nullptr);
  }
  std::signal(SIGXFSZ, SIG_IGN);
}

}  // namespace kincal
