// The HDF5 writer and reader of result files (C API): the module libkincal_hdf5.so, which
// core/src/hdf5_module.cpp opens at the first result file (core/src/hdf5/module.hpp).
#include <hdf5.h>

#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <algorithm>
#include <filesystem>
#include <set>
#include <system_error>

#include "hdf5/module.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/input_file.hpp"

namespace fs = std::filesystem;

namespace kincal {

// ---------------------------------------------------------------------------------------------
// HDF5: move-only handles, every call checked
// ---------------------------------------------------------------------------------------------

namespace {

/// One entry of the HDF5 error stack.
struct StackEntry {
  std::string func, desc;
};

herr_t collectError(unsigned, const H5E_error2_t* e, void* data) {
  static_cast<std::vector<StackEntry>*>(data)->push_back(
      {e->func_name ? e->func_name : "?", e->desc ? e->desc : "?"});
  return 0;
}

/// What HDF5's error stack says, the cause first: `cause` is what a user can act on (from the
/// system error deepest in the stack: "permission denied", "file too large", or "another process
/// holds the file lock"), `stack` the whole stack for the record. Clears the stack.
struct Hdf5Failure {
  std::string cause, stack;
};

Hdf5Failure hdf5Failure() {
  std::vector<StackEntry> entries;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_DOWNWARD, collectError, &entries);
  H5Eclear2(H5E_DEFAULT);
  Hdf5Failure out;
  for (std::size_t i = 0; i < entries.size(); ++i) {
    std::string desc = entries[i].desc;
    for (char& ch : desc) {
      if (ch == '\n') ch = ' ';
    }
    out.stack += format("%s#%zu %s(): %s", i == 0 ? "" : "; ", i, entries[i].func.c_str(), desc.c_str());
  }
  if (entries.empty()) out.stack = "no HDF5 error stack";
  // The deepest entry that names a system error carries the cause.
  for (auto it = entries.rbegin(); it != entries.rend() && out.cause.empty(); ++it) {
    const std::string& desc = it->desc;
    const bool lock = desc.find("unable to lock") != std::string::npos;
    const std::size_t at = desc.find("errno = ");
    int err = 0;
    if (at != std::string::npos) err = std::atoi(desc.c_str() + at + 8);
    if (lock && (err == EWOULDBLOCK || err == EAGAIN || err == 0)) {
      out.cause = "another process holds the file lock (HDF5 file locking; hint: wait until it has finished)";
    } else if (err > 0) {
      std::string text = std::strerror(err);
      if (!text.empty() && text[0] >= 'A' && text[0] <= 'Z') text[0] = static_cast<char>(text[0] - 'A' + 'a');
      out.cause = lock ? "cannot lock the file: " + text : text;
    }
  }
  return out;
}

class Handle {
 public:
  using Closer = herr_t (*)(hid_t);
  Handle() = default;
  Handle(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  Handle(Handle&& o) noexcept : id_(o.id_), closer_(o.closer_) { o.id_ = -1; }
  Handle& operator=(Handle&& o) noexcept {
    if (this != &o) {
      reset();
      id_ = o.id_;
      closer_ = o.closer_;
      o.id_ = -1;
    }
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  ~Handle() { reset(); }
  hid_t get() const { return id_; }
  /// Closes now, reporting failure (destructors never throw).
  herr_t close() {
    herr_t status = 0;
    if (id_ >= 0 && closer_) status = closer_(id_);
    id_ = -1;
    return status;
  }

 private:
  void reset() {
    if (id_ >= 0 && closer_) closer_(id_);
    id_ = -1;
  }
  hid_t id_ = -1;
  Closer closer_ = nullptr;
};

/// Errors name the file and the object.
struct Context {
  std::string file;
  /// The datasets' transfer list: H5P_DEFAULT, or resultImage's (a small type-conversion buffer).
  hid_t dxpl = H5P_DEFAULT;
  /// `file: cause: object: what (HDF5: stack)`, the cause left out when the stack names none.
  [[noreturn]] void fail(const std::string& object, const std::string& what) const {
    const Hdf5Failure f = hdf5Failure();
    throw IoError(format("%s: %s%s: %s (HDF5: %s)", file.c_str(), f.cause.empty() ? "" : (f.cause + ": ").c_str(),
                         object.c_str(), what.c_str(), f.stack.c_str()));
  }
  hid_t check(hid_t id, const std::string& object, const char* what) const {
    if (id < 0) fail(object, what);
    return id;
  }
  void check(herr_t status, const std::string& object, const char* what, int) const {
    if (status < 0) fail(object, what);
  }
};

Handle stringType(const Context& c, const std::string& object) {
  Handle t(c.check(H5Tcopy(H5T_C_S1), object, "cannot create a string type"), H5Tclose);
  c.check(H5Tset_size(t.get(), H5T_VARIABLE), object, "cannot make the string type variable", 0);
  c.check(H5Tset_cset(t.get(), H5T_CSET_UTF8), object, "cannot set UTF-8", 0);
  return t;
}

Handle dataspace(const Context& c, const ResultValue& v, const std::string& object) {
  if (v.dims.empty()) return Handle(c.check(H5Screate(H5S_SCALAR), object, "cannot create a dataspace"), H5Sclose);
  std::vector<hsize_t> dims(v.dims.begin(), v.dims.end());
  return Handle(c.check(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), object,
                        "cannot create a dataspace"),
                H5Sclose);
}

/// Writes the value through `write(memtype, buffer)` after creating the object with `create(type,
/// space)`.
template <class Create, class Write>
void writeValue(const Context& c, const ResultValue& v, const std::string& object, Create create,
                Write write) {
  if (v.size() != (v.kind == ResultValue::Kind::kString ? v.strings.size() : v.numbers.size())) {
    throw IoError(c.file + ": " + object + ": internal error: shape and values disagree");
  }
  const Handle space = dataspace(c, v, object);
  if (v.kind == ResultValue::Kind::kString) {
    const Handle type = stringType(c, object);
    Handle obj = create(type.get(), space.get());
    std::vector<const char*> pointers;
    for (const auto& s : v.strings) pointers.push_back(s.c_str());
    if (!pointers.empty()) c.check(write(obj.get(), type.get(), pointers.data()), object, "cannot write", 0);
    c.check(obj.close(), object, "cannot close", 0);
  } else if (v.kind == ResultValue::Kind::kInteger) {
    Handle obj = create(H5T_STD_I64LE, space.get());
    std::vector<long long> values;
    for (const double x : v.numbers) values.push_back(static_cast<long long>(x));
    if (!values.empty()) c.check(write(obj.get(), H5T_NATIVE_LLONG, values.data()), object, "cannot write", 0);
    c.check(obj.close(), object, "cannot close", 0);
  } else {
    Handle obj = create(H5T_IEEE_F64LE, space.get());
    if (!v.numbers.empty()) c.check(write(obj.get(), H5T_NATIVE_DOUBLE, v.numbers.data()), object, "cannot write", 0);
    c.check(obj.close(), object, "cannot close", 0);
  }
}

void writeAttribute(const Context& c, hid_t owner, const std::string& owner_path, const std::string& name,
                    const ResultValue& v) {
  const std::string object = owner_path + " @" + name;
  writeValue(
      c, v, object,
      [&](hid_t type, hid_t space) {
        return Handle(c.check(H5Acreate2(owner, name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT), object,
                              "cannot create the attribute"),
                      H5Aclose);
      },
      [](hid_t attr, hid_t mem, const void* buffer) { return H5Awrite(attr, mem, buffer); });
}

void writeGroup(const Context& c, hid_t g, const std::string& path, const ResultGroup& group) {
  for (const auto& [name, value] : group.attributes) writeAttribute(c, g, path.empty() ? "/" : path, name, value);
  for (const auto& entry : group.datasets) {
    const std::string& name = entry.first;  // not a structured binding: the lambda captures it (clang 14)
    const ResultValue& value = entry.second;
    const std::string object = path + "/" + name;
    Handle ds;
    writeValue(
        c, value, object,
        [&](hid_t type, hid_t space) {
          Handle d(c.check(H5Dcreate2(g, name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), object,
                           "cannot create the dataset"),
                   H5Dclose);
          writeAttribute(c, d.get(), object, "units", ResultValue::text(value.units.empty() ? "1" : value.units));
          return d;
        },
        [&c](hid_t d, hid_t mem, const void* buffer) { return H5Dwrite(d, mem, H5S_ALL, H5S_ALL, c.dxpl, buffer); });
  }
  for (const auto& [name, sub] : group.groups) {
    const std::string object = path + "/" + name;
    Handle h(c.check(H5Gcreate2(g, name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), object,
                     "cannot create the group"),
             H5Gclose);
    writeGroup(c, h.get(), object, sub);
    c.check(h.close(), object, "cannot close the group", 0);
  }
}

// --- reading

/// What bounds a read: the groups already read (a file whose links reach a group twice, by a
/// cycle or a second hard link, is refused), the depth, and the sizes the file may declare.
struct ReadLimits {
  std::uint64_t file_bytes = 0;    ///< the file's size
  std::uint64_t memory_bytes = 0;  ///< the input size limit (kincal/input_file.hpp)
  std::set<haddr_t> groups;        ///< object addresses of the groups read so far
};

/// How deep groups may nest in a file kincal reads.
constexpr int kMaxGroupDepth = 64;

/// Refuses a declared shape before anything is allocated: the values must fit in the file (unless
/// the dataset is compressed) and in memory within the input size limit.
void checkDeclaredSize(const Context& c, const ReadLimits& limits, hid_t obj, bool is_attribute, hid_t type,
                       const std::vector<hsize_t>& dims, const std::string& object) {
  double count = 1;
  std::string shape;
  for (const hsize_t d : dims) {
    count *= static_cast<double>(d);
    shape += (shape.empty() ? "" : " x ") + std::to_string(d);
  }
  if (dims.empty()) shape.assign(1, '1');  // not = "1": g++ 12 reports a false -Wrestrict on it here
  const double element = static_cast<double>(std::max<std::size_t>(H5Tget_size(type), 1));
  const double stored = count * element;
  const double in_memory = count * std::max(element, static_cast<double>(sizeof(double)));
  bool filtered = false;
  if (!is_attribute) {
    const hid_t plist = H5Dget_create_plist(obj);
    if (plist >= 0) {
      filtered = H5Pget_nfilters(plist) > 0;
      H5Pclose(plist);
    }
  }
  if (!filtered && stored > static_cast<double>(limits.file_bytes)) {
    throw IoError(format("%s: %s: declares %s values (%.0f bytes), more than the whole file holds (%llu bytes); "
                         "expected a dataset the file contains (a damaged or forged file?)",
                         c.file.c_str(), object.c_str(), shape.c_str(), stored,
                         static_cast<unsigned long long>(limits.file_bytes)));
  }
  if (in_memory > static_cast<double>(limits.memory_bytes)) {
    throw IoError(format("%s: %s: declares %s values (%.0f bytes to read), more than the input size limit of %llu "
                         "bytes (hint: set KINCAL_MAX_INPUT_BYTES to raise it)",
                         c.file.c_str(), object.c_str(), shape.c_str(), in_memory,
                         static_cast<unsigned long long>(limits.memory_bytes)));
  }
}

ResultValue readValue(const Context& c, const ReadLimits& limits, hid_t obj, bool is_attribute,
                      const std::string& object) {
  ResultValue v;
  Handle type(c.check(is_attribute ? H5Aget_type(obj) : H5Dget_type(obj), object, "cannot get the type"), H5Tclose);
  Handle space(c.check(is_attribute ? H5Aget_space(obj) : H5Dget_space(obj), object, "cannot get the dataspace"),
               H5Sclose);
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank < 0) c.fail(object, "cannot get the rank");
  std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
  if (rank > 0) c.check(H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr), object, "cannot get the shape", 0);
  checkDeclaredSize(c, limits, obj, is_attribute, type.get(), dims, object);
  v.dims.assign(dims.begin(), dims.end());
  const std::size_t n = v.size();
  auto read = [&](hid_t mem, void* buffer) {
    if (n == 0) return;
    const herr_t status = is_attribute ? H5Aread(obj, mem, buffer) : H5Dread(obj, mem, H5S_ALL, H5S_ALL, H5P_DEFAULT, buffer);
    c.check(status, object, "cannot read", 0);
  };
  const H5T_class_t cls = H5Tget_class(type.get());
  if (cls == H5T_STRING) {
    v.kind = ResultValue::Kind::kString;
    const htri_t variable = H5Tis_variable_str(type.get());
    if (variable < 0) c.fail(object, "cannot inspect the string type");
    if (variable > 0) {
      v.strings = hdf5::readVariableLengthStrings(c.file, obj, is_attribute, n, object);  // never libhdf5's heap code
    } else {
      const std::size_t size = H5Tget_size(type.get());
      std::vector<char> raw(n * size);
      read(type.get(), raw.data());
      for (std::size_t i = 0; i < n; ++i) {
        std::string s(raw.data() + i * size, size);
        const std::size_t end = s.find('\0');
        v.strings.push_back(end == std::string::npos ? s : s.substr(0, end));
      }
    }
  } else if (cls == H5T_INTEGER || cls == H5T_FLOAT) {
    v.kind = cls == H5T_INTEGER ? ResultValue::Kind::kInteger : ResultValue::Kind::kNumber;
    v.numbers.resize(n);
    read(H5T_NATIVE_DOUBLE, v.numbers.data());
  } else {
    c.fail(object, "unsupported type class (expected numbers or strings)");
  }
  return v;
}

struct IterData {
  const Context* c;
  std::string path;
  ResultGroup* group;
  std::string error;
  ReadLimits* limits;
  int depth;
};

herr_t readAttributeCb(hid_t owner, const char* name, const H5A_info_t*, void* data) {
  auto* d = static_cast<IterData*>(data);
  try {
    const std::string object = (d->path.empty() ? "/" : d->path) + " @" + name;
    Handle a(d->c->check(H5Aopen(owner, name, H5P_DEFAULT), object, "cannot open the attribute"), H5Aclose);
    d->group->attributes[name] = readValue(*d->c, *d->limits, a.get(), true, object);
  } catch (const IoError& e) {
    d->error = e.what();
    return -1;
  }
  return 0;
}

void readGroup(const Context& c, ReadLimits& limits, int depth, hid_t g, const std::string& path, ResultGroup& group);

herr_t readLinkCb(hid_t g, const char* name, const H5L_info_t* info, void* data) {
  auto* d = static_cast<IterData*>(data);
  try {
    const std::string object = d->path + "/" + name;
    if (info && info->type != H5L_TYPE_HARD && info->type != H5L_TYPE_SOFT) {
      throw IoError(d->c->file + ": " + object +
                    ": an external or user-defined link; expected groups and datasets of this file only");
    }
    Handle o(d->c->check(H5Oopen(g, name, H5P_DEFAULT), object, "cannot open the object"), H5Oclose);
    const H5I_type_t type = H5Iget_type(o.get());
    if (type == H5I_GROUP) {
      H5O_info_t oinfo;
      d->c->check(H5Oget_info2(o.get(), &oinfo, H5O_INFO_BASIC), object, "cannot get the object's address", 0);
      if (!d->limits->groups.insert(oinfo.addr).second) {
        throw IoError(d->c->file + ": " + object +
                      ": links to a group read already (a link cycle or a second link to one group); expected a "
                      "tree of groups");
      }
      if (d->depth + 1 > kMaxGroupDepth) {
        throw IoError(format("%s: %s: groups nested deeper than %d; expected at most %d levels", d->c->file.c_str(),
                             object.c_str(), kMaxGroupDepth, kMaxGroupDepth));
      }
      readGroup(*d->c, *d->limits, d->depth + 1, o.get(), object, d->group->groups[name]);
    } else if (type == H5I_DATASET) {
      ResultValue v = readValue(*d->c, *d->limits, o.get(), false, object);
      if (H5Aexists(o.get(), "units") > 0) {
        Handle a(d->c->check(H5Aopen(o.get(), "units", H5P_DEFAULT), object, "cannot open the units"), H5Aclose);
        const ResultValue units = readValue(*d->c, *d->limits, a.get(), true, object + " @units");
        if (!units.strings.empty()) v.units = units.strings.front();
      }
      d->group->datasets[name] = std::move(v);
    }
  } catch (const IoError& e) {
    d->error = e.what();
    return -1;
  }
  return 0;
}

void readGroup(const Context& c, ReadLimits& limits, int depth, hid_t g, const std::string& path, ResultGroup& group) {
  IterData d{&c, path, &group, {}, &limits, depth};
  hsize_t index = 0;
  if (H5Aiterate2(g, H5_INDEX_NAME, H5_ITER_INC, &index, readAttributeCb, &d) < 0) {
    if (!d.error.empty()) throw IoError(d.error);
    c.fail(path.empty() ? "/" : path, "cannot list the attributes");
  }
  index = 0;
  if (H5Literate(g, H5_INDEX_NAME, H5_ITER_INC, &index, readLinkCb, &d) < 0) {
    if (!d.error.empty()) throw IoError(d.error);
    c.fail(path.empty() ? "/" : path, "cannot list the group");
  }
}

}  // namespace

namespace hdf5 {

/// The file image of `root`, built in memory by HDF5's core driver (no backing store): HDF5 never
/// writes to disk, so a full disk or a file size limit is an error of the plain write that
/// follows, and every handle closes without I/O. Handles close innermost first (attributes,
/// datasets, groups, then the file, then its property list) on every path, exceptions included.
std::vector<char> resultImage(const std::string& path, const ResultGroup& root) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const Context plain{path};
  // The variable-length strings are converted through a buffer that HDF5 allocates and zeroes at
  // every write, 1 MiB by default: 64 KiB holds 8192 of them (longer lists are written in strips;
  // the file's bytes are the same).
  const Handle dxpl(plain.check(H5Pcreate(H5P_DATASET_XFER), "/", "cannot create a transfer list"), H5Pclose);
  plain.check(H5Pset_buffer(dxpl.get(), std::size_t{1} << 16, nullptr, nullptr), "/", "cannot size the conversion buffer", 0);
  const Context c{path, dxpl.get()};
  const Handle fapl(c.check(H5Pcreate(H5P_FILE_ACCESS), "/", "cannot create a file access list"), H5Pclose);
  c.check(H5Pset_fapl_core(fapl.get(), 1 << 20, 0), "/", "cannot select the in-memory driver", 0);
  c.check(H5Pset_fclose_degree(fapl.get(), H5F_CLOSE_STRONG), "/", "cannot set the close degree", 0);
  // The in-memory file's name only has to differ from every other file open in the library (two
  // threads may build results of one name).
  static std::atomic<unsigned long long> serial{0};
  const std::string name = format("%s (in memory, %llu)", path.c_str(), ++serial);
  Handle file(c.check(H5Fcreate(name.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get()), "/", "cannot create the file"),
              H5Fclose);
  writeGroup(c, file.get(), "", root);
  c.check(H5Fflush(file.get(), H5F_SCOPE_GLOBAL), "/", "cannot flush", 0);
  const ssize_t size = H5Fget_file_image(file.get(), nullptr, 0);
  if (size < 0) c.fail("/", "cannot get the file image's size");
  std::vector<char> image(static_cast<std::size_t>(size));
  if (H5Fget_file_image(file.get(), image.data(), image.size()) != size) c.fail("/", "cannot get the file image");
  c.check(file.close(), "/", "cannot close the file", 0);
  return image;
}

ResultGroup readResultFile(const std::string& path) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const Context c{path};
  std::error_code ec;
  if (!fs::exists(path, ec)) throw IoError(path + ": no such file");
  ReadLimits limits;
  limits.file_bytes = inputFileSize(path, "an HDF5 file");
  limits.memory_bytes = maxInputBytes();
  if (H5Fis_hdf5(path.c_str()) <= 0) {
    H5Eclear2(H5E_DEFAULT);
    throw IoError(path + ": not an HDF5 file");
  }
  Handle file(c.check(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), "/", "cannot open the file"), H5Fclose);
  ResultGroup root;
  H5O_info_t oinfo;
  c.check(H5Oget_info2(file.get(), &oinfo, H5O_INFO_BASIC), "/", "cannot get the root group's address", 0);
  limits.groups.insert(oinfo.addr);
  readGroup(c, limits, 1, file.get(), "", root);
  return root;
}

}  // namespace hdf5
}  // namespace kincal

// The module's entry points: the only symbols it exports (the rest is hidden).
#define KINCAL_HDF5_EXPORT extern "C" __attribute__((visibility("default")))

KINCAL_HDF5_EXPORT int kincal_hdf5_abi() { return kincal::hdf5::kAbi; }

KINCAL_HDF5_EXPORT void kincal_hdf5_result_image(const std::string& path, const kincal::ResultGroup& root,
                                                 std::vector<char>& image) {
  image = kincal::hdf5::resultImage(path, root);
}

KINCAL_HDF5_EXPORT void kincal_hdf5_read_result_file(const std::string& path, kincal::ResultGroup& root) {
  root = kincal::hdf5::readResultFile(path);
}

KINCAL_HDF5_EXPORT void kincal_hdf5_read_strings(const std::string& path, std::int64_t id, bool is_attribute,
                                                 std::size_t count, const std::string& object,
                                                 std::vector<std::string>& strings) {
  strings = kincal::hdf5::readVariableLengthStrings(path, id, is_attribute, count, object);
}
