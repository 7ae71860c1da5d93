// How a process keeps the memory its large tensors free (glibc malloc tuning). By default glibc
// hands freed large blocks back to the kernel and the next tensor faults every page in again,
// which on virtual machines costs more than the arithmetic: a 256x256 forward pass allocates
// ~1 GB of activations, and synthesis churns through megabyte-sized tensors.
//
// Contract: process-wide, idempotent, safe from any thread; call it early (from main(), or
// before the first large allocation). A no-op elsewhere than glibc. Returns false when glibc
// refused a setting.
#pragma once

#include <string>
#include <vector>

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

// Transparent huge pages for glibc's large blocks (GLIBC_TUNABLES glibc.malloc.hugetlb=1): a
// tensor-heavy process then faults its memory in 2 MiB at a time instead of 4 KiB, which on
// this project's virtual machines is the difference between a training step spent in the
// kernel and one spent computing (docs/benchmarks.md). glibc reads tunables only at startup,
// so the setting has to be in a program's environment before it runs.
//
// `environment` (null-terminated, as `environ`) with the setting added: an existing
// GLIBC_TUNABLES is kept and extended, and one that already sets glibc.malloc.hugetlb (the
// user's choice, 0 included) is left as it is.
std::vector<std::string> huge_page_environment(char** environment);
// Whether `environment` already says glibc.malloc.hugetlb (either way).
bool sets_huge_pages(char** environment);
// Replaces the running program by itself (/proc/self/exe, the same `argv`) with
// huge_page_environment(environ), unless the environment already sets glibc.malloc.hugetlb
// (GLIBC_TUNABLES=glibc.malloc.hugetlb=0 is the way to run without), the program is a secure
// (setuid or capability) one, or it was re-executed once already. Call first in main(),
// before any thread exists. Returns only when it did not re-execute (or exec failed: the
// program then goes on without huge pages). Tools that watch only the first image, such as
// valgrind without --trace-children=yes, then see the re-execution exit, not the work.
void reexec_with_huge_pages(char** argv);

}  // namespace flashmat
