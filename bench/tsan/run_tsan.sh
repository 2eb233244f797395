#!/usr/bin/env bash
# ThreadSanitizer run (issue 17): builds the server, the worker, e2eaffctl and
# their integration tests with -fsanitize=thread (E2EAFF_TSAN=ON, gcc, into
# build-tsan/), runs the tests (every process they start is instrumented, and
# each writes its reports to build-tsan/tsan-logs/), then sorts the reports
# by whose code made the racing accesses (bench/tsan/classify_reports.py: the
# Debian libraries are not instrumented, so races TSan infers inside gRPC,
# Protobuf or LibTorch are reported as "library" and counted, not failed).
# A deliberate race (race_canary.cc) is built and classified first: the run
# fails if it is not seen as a project race.
#   bench/tsan/run_tsan.sh            (all five integration tests)
#   TESTS='^(security|query)_test$' bench/tsan/run_tsan.sh   (some of them;
#                                      only their binaries are built)
# CI (.ci/run) runs it on all five after the test suite.
# Environment: TESTS (ctest regex, default the five integration tests),
# BUILD (default build-tsan), E2EAFF_JOBS (build jobs, default 2).
# The last line is PASS (tests passed, no project race) or FAIL.
set -uo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
build=${BUILD:-$root/build-tsan}
tests=${TESTS:-^(training_faults|query|security|evaluation|multihost)_test$}
logs=$build/tsan-logs
cd "$root"
mkdir -p "$build"

start=$(date +%s)
# Only what the tests run: the three programs and the test binaries TESTS names.
targets="e2eaff-server sim_worker e2eaffctl"
for t in training_faults_test query_test security_test evaluation_test multihost_test; do
  if [[ $t =~ $tests ]]; then targets="$targets $t"; fi
done
if ! { cmake -S "$root" -B "$build" -G Ninja -DE2EAFF_TSAN=ON -DE2EAFF_BUILD_BENCH=OFF \
         -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" &&
       cmake --build "$build" -j "${E2EAFF_JOBS:-2}" --target $targets; } >"$build/tsan-build.log" 2>&1; then
  tail -30 "$build/tsan-build.log"
  echo "build of the TSan configuration failed (log: $build/tsan-build.log)"
  echo FAIL
  exit 1
fi
echo "build: $(( $(date +%s) - start )) s"

rm -rf "$logs" && mkdir -p "$logs"
g++ -std=c++17 -O1 -g -fsanitize=thread "$root/bench/tsan/race_canary.cc" -o "$build/race_canary"
TSAN_OPTIONS="log_path=$logs/canary exitcode=0" "$build/race_canary" >/dev/null
canary=$(python3 bench/tsan/classify_reports.py "$logs"/canary.*)  # exits 1: it found a race, as it must
if ! grep -q "^reports: [1-9][0-9]* project" <<<"$canary"; then
  echo "the deliberate race of race_canary.cc was not reported as a project race"
  echo FAIL
  exit 1
fi
rm -f "$logs"/canary.*
echo "canary: its deliberate race is reported as a project race"

# halt_on_error=0 and exitcode=0: every report is collected and classified
# here, instead of a library report ending a server mid-test.
export TSAN_OPTIONS="log_path=$logs/tsan exitcode=0 halt_on_error=0 second_deadlock_stack=1 history_size=4"
start=$(date +%s)
ctest --test-dir "$build" -R "$tests" --output-on-failure >"$build/tsan-ctest.log" 2>&1
rc=$?
grep -E "tests passed|Test +#|Total Test time" "$build/tsan-ctest.log"
echo "tests: $(( $(date +%s) - start )) s under TSan"
shopt -s nullglob
files=("$logs"/tsan.*)
python3 bench/tsan/classify_reports.py --allow bench/tsan/boundary_allow.txt "${files[@]}" | tee "$build/tsan-classified.txt" | cut -c1-400 | head -40
classified=${PIPESTATUS[0]}
if [ "$rc" -ne 0 ]; then
  # The failing assertions, so that a CI log that keeps only this script's
  # output still says which check failed and with what values.
  echo "failed checks (from $build/tsan-ctest.log):"
  grep -E -A6 "^[^ ]*:[0-9]+: Failure|\[  FAILED  \]" "$build/tsan-ctest.log" | cut -c1-300 | head -80
  echo "some tests failed under TSan (log: $build/tsan-ctest.log)"
  echo FAIL
  exit 1
fi
if [ "$classified" -ne 0 ]; then
  echo "races in this project's code (all reports: $logs, sorted: $build/tsan-classified.txt)"
  echo FAIL
  exit 1
fi
echo PASS
