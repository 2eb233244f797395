// What Abseil's debug-only deadlock detector costs an absl::Mutex (gRPC's
// locks wrap it) as Debian ships Abseil: detector on (kAbort, Abseil's
// default without NDEBUG) against off (kIgnore, what the programs set:
// platform/mutex_checks.h), measured side by side in one process.
//   mutex_bench [--rounds N]
// Prints ns per Lock/Unlock pair, one thread and two threads (each on its own
// mutexes: any slowdown there is the detector's global lock), and the ratios.
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <thread>
#include <vector>

#include "absl/synchronization/mutex.h"

namespace {

// Locks 64 mutexes one by one, then nested pairs in a fixed order (a, a+1),
// so the held-lock graph gains edges but never a cycle.
double NsPerPair(int rounds, std::atomic<long>* sink) {
  std::vector<absl::Mutex> mus(64);
  long n = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (int r = 0; r < rounds; ++r) {
    for (auto& m : mus) {
      m.Lock();
      ++n;
      m.Unlock();
    }
    const int a = r % 63;
    mus[a].Lock();
    mus[a + 1].Lock();
    ++n;
    mus[a + 1].Unlock();
    mus[a].Unlock();
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  *sink += n;
  return s * 1e9 / (rounds * 66.0);
}

double NsPerPairThreads(int threads, int rounds, std::atomic<long>* sink) {
  std::vector<std::thread> ts;
  std::vector<double> ns(threads);
  for (int t = 0; t < threads; ++t) ts.emplace_back([&, t] { ns[t] = NsPerPair(rounds, sink); });
  for (auto& t : ts) t.join();
  double sum = 0;
  for (double v : ns) sum += v;
  return sum / threads;
}

}  // namespace

int main(int argc, char** argv) {
  int rounds = 200000;
  if (argc == 3 && std::strcmp(argv[1], "--rounds") == 0) rounds = std::atoi(argv[2]);
  if (rounds <= 0) {
    std::fprintf(stderr, "usage: mutex_bench [--rounds N>0]\n");
    return 2;
  }
  std::atomic<long> sink{0};
  std::printf("absl::Mutex Lock+Unlock, %d rounds x 66 pairs\n", rounds);
  absl::SetMutexDeadlockDetectionMode(absl::OnDeadlockCycle::kAbort);
  const double on1 = NsPerPair(rounds, &sink), on2 = NsPerPairThreads(2, rounds, &sink);
  absl::SetMutexDeadlockDetectionMode(absl::OnDeadlockCycle::kIgnore);
  const double off1 = NsPerPair(rounds, &sink), off2 = NsPerPairThreads(2, rounds, &sink);
  std::printf("detector on  (kAbort, Debian's default): %6.1f ns/pair 1 thread, %6.1f ns/pair 2 threads\n", on1, on2);
  std::printf("detector off (kIgnore, the programs):    %6.1f ns/pair 1 thread, %6.1f ns/pair 2 threads\n", off1, off2);
  std::printf("ratio on/off: %.2fx 1 thread, %.2fx 2 threads\n", on1 / off1, on2 / off2);
  return sink.load() > 0 ? 0 : 1;
}
