#include "platform/heap_usage.h"

#include <malloc.h>
#include <unistd.h>

#include <cstdio>

namespace e2eaff::platform {

HeapUsage SampleHeapUsage() {
  HeapUsage u;
  constexpr double kMb = 1024.0 * 1024.0;
#if defined(__GLIBC__) && (__GLIBC__ > 2 || (__GLIBC__ == 2 && __GLIBC_MINOR__ >= 33))
  const struct mallinfo2 mi = mallinfo2();
  u.in_use_mb = static_cast<double>(mi.uordblks + mi.hblkhd) / kMb;
  u.free_mb = static_cast<double>(mi.fordblks) / kMb;
#endif
  if (std::FILE* f = std::fopen("/proc/self/statm", "r")) {
    long size = 0, resident = 0;
    if (std::fscanf(f, "%ld %ld", &size, &resident) == 2)
      u.resident_mb = static_cast<double>(resident) * static_cast<double>(sysconf(_SC_PAGESIZE)) / kMb;
    std::fclose(f);
  }
  return u;
}

}  // namespace e2eaff::platform
