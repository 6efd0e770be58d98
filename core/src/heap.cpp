#include "kincal/heap.hpp"

#include <malloc.h>

namespace kincal {

void keepFreedHeap() {
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
}

}  // namespace kincal
