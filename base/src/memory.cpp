// glibc malloc tuning; see memory.h.
#include "flashmat/base/memory.h"

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace flashmat {

bool keep_freed_memory(FreedMemory policy) {
#if defined(__GLIBC__)
  const bool trim_ok = mallopt(M_TRIM_THRESHOLD, 1 << 30) == 1;
  if (policy == FreedMemory::kKeep) return mallopt(M_MMAP_MAX, 0) == 1 && trim_ok;
  const bool mmap_ok = mallopt(M_MMAP_THRESHOLD, 32 << 20) == 1;
  const bool arena_ok = mallopt(M_ARENA_MAX, 1) == 1;
  return mmap_ok && trim_ok && arena_ok;
#else
  (void)policy;
  return true;
#endif
}

}  // namespace flashmat
