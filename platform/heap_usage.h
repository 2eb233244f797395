// The process's memory as the allocator and the kernel see it, for the
// per-iteration metrics: a leak shows as heap in use that keeps growing,
// while retained free memory (the trainer disables glibc's trimming) and
// fragmentation show as RSS above it.
//
// Contract: Sample() reads glibc's mallinfo2 (every arena; it takes each
// arena's lock briefly, so call it at most about once a second) and
// /proc/self/statm. Fields it cannot read are -1. Thread-safe.
#pragma once

namespace e2eaff::platform {

struct HeapUsage {
  double in_use_mb = -1;    // allocated and not freed: arenas + mmapped blocks
  double free_mb = -1;      // freed, kept by the allocator (not returned)
  double resident_mb = -1;  // RSS
};

HeapUsage SampleHeapUsage();

}  // namespace e2eaff::platform
