/// @file
/// Reading HDF5 variable-length strings without letting libhdf5 follow their references.
///
/// A variable-length string is stored in the file as a reference (length, address of a global
/// heap collection, object index) to bytes kept in a global heap collection. libhdf5 1.10.8
/// (Debian 12) trusts these references and the collection it loads for them: a damaged file makes
/// its H5HG_read read out of bounds (SIGSEGV), loop without end, or allocate gigabytes. kincal
/// therefore reads only the references through libhdf5 (a datatype conversion to raw bytes that
/// never touches the heap) and resolves each one itself: the collection must start with the
/// signature "GCOL", version 1, lie wholly inside the file, hold objects that lie wholly inside
/// it, and hold the object the reference names, at least as long as the string. Anything else is
/// refused naming the file, the object and the element.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace kincal {

/// Reads the `count` variable-length strings of the HDF5 dataset or attribute `id` (an hid_t of
/// the dataset or attribute; its type must be a variable-length string) of the file at `path`.
/// `object` names it in messages ("/input @session"). A null or empty reference reads as "".
/// The bytes read are limited to maxInputBytes() (kincal/input_file.hpp). Throws IoError:
/// `PATH: OBJECT: string 3 of 5: its global heap collection at byte 4096 is damaged (...)`.
std::vector<std::string> readVariableLengthStrings(const std::string& path, std::int64_t id, bool is_attribute,
                                                   std::size_t count, const std::string& object);

}  // namespace kincal
