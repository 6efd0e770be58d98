// Variable-length strings read without libhdf5's global heap code (see kincal/hdf5_strings.hpp), in
// the HDF5 module (core/src/hdf5/module.hpp).
#include "hdf5/module.hpp"

#include <fcntl.h>
#include <hdf5.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <map>
#include <mutex>

#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/input_file.hpp"

namespace kincal {
namespace {

/// The tag of the opaque memory type a variable-length string's stored reference is read into.
constexpr const char* kReferenceTag = "kincal: a variable-length string's global heap reference, as stored";

/// The conversion from a variable-length string in the file to kincal's opaque reference type:
/// the bytes stay as they are stored (the two types have the same size), so libhdf5 never reads
/// the global heap. Registered as a soft conversion; it accepts only that pair of types.
extern "C" herr_t keepStoredReference(hid_t src, hid_t dst, H5T_cdata_t* cdata, size_t, size_t, size_t, void*,
                                      void*, hid_t) {
  switch (cdata->command) {
    case H5T_CONV_INIT: {
      if (H5Tis_variable_str(src) <= 0 || H5Tget_class(dst) != H5T_OPAQUE) return -1;
      char* tag = H5Tget_tag(dst);
      const bool ours = tag != nullptr && std::strcmp(tag, kReferenceTag) == 0;
      if (tag != nullptr) H5free_memory(tag);
      if (!ours || H5Tget_size(src) != H5Tget_size(dst)) return -1;
      cdata->need_bkg = H5T_BKG_NO;
      return 0;
    }
    case H5T_CONV_CONV:
    case H5T_CONV_FREE:
      return 0;
  }
  return -1;
}

void registerConversion() {
  static std::once_flag once;
  std::call_once(once, [] {
    const hid_t src = H5Tcopy(H5T_C_S1);
    H5Tset_size(src, H5T_VARIABLE);
    const hid_t dst = H5Tcreate(H5T_OPAQUE, 16);
    H5Tset_tag(dst, kReferenceTag);
    H5Tregister(H5T_PERS_SOFT, "kincal_stored_vlen_string_reference", src, dst, keepStoredReference);
    H5Tclose(dst);
    H5Tclose(src);
  });
}

class Id {
 public:
  Id(hid_t id, herr_t (*close)(hid_t)) : id_(id), close_(close) {}
  ~Id() {
    if (id_ >= 0) close_(id_);
  }
  Id(const Id&) = delete;
  Id& operator=(const Id&) = delete;
  hid_t get() const { return id_; }

 private:
  hid_t id_;
  herr_t (*close_)(hid_t);
};

class Fd {
 public:
  explicit Fd(int fd) : fd_(fd) {}
  ~Fd() {
    if (fd_ >= 0) ::close(fd_);
  }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  int get() const { return fd_; }

 private:
  int fd_;
};

std::uint64_t littleEndian(const unsigned char* p, std::size_t bytes) {
  std::uint64_t v = 0;
  for (std::size_t i = bytes; i-- > 0;) v = (v << 8) | p[i];
  return v;
}

std::uint64_t align8(std::uint64_t n) { return n + ((8 - n % 8) % 8); }

/// One global heap collection as the file holds it: the objects (index → offset in the file and
/// size), or why it cannot be used.
struct Collection {
  std::map<std::uint64_t, std::pair<std::uint64_t, std::uint64_t>> objects;
  std::string damage;  ///< empty when sound
};

class Reader {
 public:
  Reader(std::string path, std::string object, std::uint64_t base, std::size_t sizeof_addr, std::size_t sizeof_size)
      : path_(std::move(path)),
        object_(std::move(object)),
        base_(base),
        sizeof_addr_(sizeof_addr),
        sizeof_size_(sizeof_size),
        fd_(::open(path_.c_str(), O_RDONLY | O_CLOEXEC | O_NOCTTY | O_NONBLOCK)),
        budget_(maxInputBytes()) {
    struct stat st {};
    if (fd_.get() < 0 || ::fstat(fd_.get(), &st) != 0 || !S_ISREG(st.st_mode)) {
      throw IoError(format("%s: %s: cannot open the file to read its strings: %s", path_.c_str(), object_.c_str(),
                           std::strerror(errno)));
    }
    file_bytes_ = static_cast<std::uint64_t>(st.st_size);
  }

  /// The string of one stored reference (length, collection address, object index).
  std::string string(std::size_t element, std::size_t count, const unsigned char* reference) {
    const std::uint64_t length = littleEndian(reference, 4);
    const std::uint64_t address = littleEndian(reference + 4, sizeof_addr_);
    const std::uint64_t index = littleEndian(reference + 4 + sizeof_addr_, 4);
    if (length == 0 || address == 0) return "";  // an empty or a null string: nothing in the heap
    const auto where = [&] {
      return format("%s: %s: string %zu of %zu: its global heap ", path_.c_str(), object_.c_str(), element + 1, count);
    };
    const Collection& c = collection(address);
    if (!c.damage.empty()) {
      throw IoError(where() + format("collection at byte %llu %s (a damaged or forged file?)",
                                     static_cast<unsigned long long>(address), c.damage.c_str()));
    }
    const auto it = c.objects.find(index);
    if (it == c.objects.end()) {
      throw IoError(where() + format("reference names object %llu, which the collection at byte %llu does not hold "
                                     "(a damaged or forged file?)",
                                     static_cast<unsigned long long>(index), static_cast<unsigned long long>(address)));
    }
    if (length > it->second.second) {
      throw IoError(where() + format("reference claims %llu bytes, but object %llu of the collection at byte %llu "
                                     "holds %llu (a damaged or forged file?)",
                                     static_cast<unsigned long long>(length), static_cast<unsigned long long>(index),
                                     static_cast<unsigned long long>(address),
                                     static_cast<unsigned long long>(it->second.second)));
    }
    spend(length);
    std::string s(static_cast<std::size_t>(length), '\0');
    readAt(it->second.first, s.data(), s.size());
    return s;
  }

 private:
  void spend(std::uint64_t bytes) {
    if (bytes > budget_) {
      throw IoError(format("%s: %s: its strings need more than the input size limit of %llu bytes (hint: set "
                           "KINCAL_MAX_INPUT_BYTES to raise it)",
                           path_.c_str(), object_.c_str(), static_cast<unsigned long long>(maxInputBytes())));
    }
    budget_ -= bytes;
  }

  void readAt(std::uint64_t offset, char* out, std::size_t bytes) const {
    std::size_t done = 0;
    while (done < bytes) {
      const ssize_t got = ::pread(fd_.get(), out + done, bytes - done, static_cast<off_t>(offset + done));
      if (got <= 0) {
        if (got < 0 && errno == EINTR) continue;
        throw IoError(format("%s: %s: cannot read its strings at byte %llu: %s", path_.c_str(), object_.c_str(),
                             static_cast<unsigned long long>(offset + done),
                             got < 0 ? std::strerror(errno) : "the file ends"));
      }
      done += static_cast<std::size_t>(got);
    }
  }

  const Collection& collection(std::uint64_t address) {
    const auto found = collections_.find(address);
    if (found != collections_.end()) return found->second;
    Collection& c = collections_[address];
    c.damage = parse(address, c);
    if (!c.damage.empty()) c.objects.clear();
    return c;
  }

  /// Reads the collection at `address` into `c`; returns what is wrong with it, or "".
  std::string parse(std::uint64_t address, Collection& c) {
    const std::uint64_t header = align8(8 + sizeof_size_);  // "GCOL", version, 3 reserved, size
    if (address > file_bytes_ || base_ > file_bytes_ - address || header > file_bytes_ - address - base_) {
      return format("lies outside the file (%llu bytes)", static_cast<unsigned long long>(file_bytes_));
    }
    const std::uint64_t start = base_ + address;
    unsigned char head[32] = {};
    readAt(start, reinterpret_cast<char*>(head), static_cast<std::size_t>(8 + sizeof_size_));
    if (std::memcmp(head, "GCOL", 4) != 0) return "does not start with the signature GCOL";
    if (head[4] != 1) return format("has version %d; expected 1", head[4]);
    const std::uint64_t size = littleEndian(head + 8, sizeof_size_);
    if (size < header || size > file_bytes_ - start) {
      return format("declares %llu bytes; expected %llu to %llu, the rest of the file",
                    static_cast<unsigned long long>(size), static_cast<unsigned long long>(header),
                    static_cast<unsigned long long>(file_bytes_ - start));
    }
    spend(size);
    std::string bytes(static_cast<std::size_t>(size), '\0');
    readAt(start, bytes.data(), bytes.size());
    const auto* p = reinterpret_cast<const unsigned char*>(bytes.data());
    const std::uint64_t object_header = 8 + sizeof_size_;  // index, reference count, reserved, size
    std::uint64_t at = header;
    while (size - at >= object_header) {
      const std::uint64_t index = littleEndian(p + at, 2);
      const std::uint64_t object_size = littleEndian(p + at + 8, sizeof_size_);
      if (index == 0) {  // the free space: the rest of the collection, its header included
        if (object_size != size - at) {
          // libhdf5 1.10.8 steps through the collection by this size: 0 makes it loop forever
          return format("declares free space of %llu bytes at byte %llu of the collection; expected %llu, the rest "
                        "of it",
                        static_cast<unsigned long long>(object_size), static_cast<unsigned long long>(at),
                        static_cast<unsigned long long>(size - at));
        }
        break;
      }
      if (object_size > size - at - object_header) {
        return format("holds object %llu of %llu bytes, which runs past the collection's end",
                      static_cast<unsigned long long>(index), static_cast<unsigned long long>(object_size));
      }
      if (!c.objects.emplace(index, std::make_pair(start + at + object_header, object_size)).second) {
        return format("holds object %llu twice", static_cast<unsigned long long>(index));
      }
      const std::uint64_t step = object_header + align8(object_size);
      if (step >= size - at) break;
      at += step;
    }
    return "";
  }

  std::string path_;
  std::string object_;
  std::uint64_t base_;
  std::size_t sizeof_addr_;
  std::size_t sizeof_size_;
  Fd fd_;
  std::uint64_t budget_;
  std::uint64_t file_bytes_ = 0;
  std::map<std::uint64_t, Collection> collections_;
};

}  // namespace

namespace hdf5 {

std::vector<std::string> readVariableLengthStrings(const std::string& path, std::int64_t id, bool is_attribute,
                                                   std::size_t count, const std::string& object) {
  if (count == 0) return {};
  registerConversion();
  const auto fail = [&](const char* what) {
    throw IoError(format("%s: %s: %s", path.c_str(), object.c_str(), what));
  };
  const Id file(H5Iget_file_id(id), H5Fclose);
  if (file.get() < 0) fail("cannot find the file of the strings");
  const Id plist(H5Fget_create_plist(file.get()), H5Pclose);
  if (plist.get() < 0) fail("cannot get the file's creation properties");
  size_t sizeof_addr = 0;
  size_t sizeof_size = 0;
  hsize_t userblock = 0;
  if (H5Pget_sizes(plist.get(), &sizeof_addr, &sizeof_size) < 0 || H5Pget_userblock(plist.get(), &userblock) < 0) {
    fail("cannot get the file's address and length sizes");
  }
  if (sizeof_addr < 2 || sizeof_addr > 8 || sizeof_size < 2 || sizeof_size > 8) {
    fail("the file declares address or length sizes other than 2 to 8 bytes");
  }
  const std::size_t reference = 4 + sizeof_addr + 4;
  const Id mem(H5Tcreate(H5T_OPAQUE, reference), H5Tclose);
  if (mem.get() < 0 || H5Tset_tag(mem.get(), kReferenceTag) < 0) fail("cannot create the reference type");
  std::vector<unsigned char> raw(count * reference);
  const herr_t status = is_attribute ? H5Aread(static_cast<hid_t>(id), mem.get(), raw.data())
                                     : H5Dread(static_cast<hid_t>(id), mem.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT,
                                               raw.data());
  if (status < 0) fail("cannot read the strings' references");
  Reader reader(path, object, userblock, sizeof_addr, sizeof_size);
  std::vector<std::string> out;
  out.reserve(count);
  for (std::size_t i = 0; i < count; ++i) out.push_back(reader.string(i, count, raw.data() + i * reference));
  return out;
}

}  // namespace hdf5
}  // namespace kincal
