/// @file
/// The process's allocator set for kincal's workload: what the command line does first, and what
/// a program timing kincal's library calls does to measure them as the command line runs them.
#pragma once

namespace kincal {

/// glibc's allocator maps every block above its (adaptive) threshold afresh and gives the top of
/// the heap back once twice that is free, so each re-integration's session-long matrices (a few
/// MB) are faulted in again page by page. This keeps blocks up to 32 MB on the heap and up to
/// 256 MB of free heap for the next block (mallopt; process-wide, so a program calls it once, at
/// its start). Measured on `kincal run configs/demo.json`: 20,150 page faults and 0.18 s of system
/// time without, 8,160 and 0.08 s with it; peak memory 42 → 52 MB.
void keepFreedHeap();

}  // namespace kincal
