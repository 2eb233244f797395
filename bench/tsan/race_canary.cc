// A deliberate data race: two threads increment one int without a lock. The
// TSan run (bench/tsan/run_tsan.sh) builds and runs it first and requires
// classify_reports.py to count it as a project race, so a PASS cannot come
// from a pipeline that has stopped seeing races in this tree's code.
#include <cstdio>
#include <thread>

namespace {
int g_counter = 0;
void Bump() {
  for (int i = 0; i < 100000; ++i) ++g_counter;
}
}  // namespace

int main() {
  std::thread a(Bump), b(Bump);
  a.join();
  b.join();
  std::printf("%d\n", g_counter);
  return 0;
}
