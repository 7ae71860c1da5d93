// How a process keeps the memory its large tensors free (glibc malloc tuning). By default glibc
// hands freed large blocks back to the kernel and the next tensor faults every page in again,
// which on virtual machines costs more than the arithmetic: a 256x256 forward pass allocates
// ~1 GB of activations, and synthesis churns through megabyte-sized tensors.
//
// Contract: process-wide, idempotent, safe from any thread; call it early (from main(), or
// before the first large allocation). A no-op elsewhere than glibc. Returns false when glibc
// refused a setting.
#pragma once

namespace flashmat {

enum class FreedMemory {
  // Large blocks from the heap (no mmap), the heap never trimmed; per-thread arenas left
  // alone. Inference, training, the server's workers.
  kKeep,
  // Blocks up to 32 MiB (glibc's largest) from the heap, never trimmed, and every thread on
  // the main heap (per-thread arenas unmap their memory as they shrink). Right for a
  // single-threaded generator (flashmat-synth), wrong for the server's worker threads.
  kKeepInOneArena,
};

bool keep_freed_memory(FreedMemory policy = FreedMemory::kKeep);

}  // namespace flashmat
