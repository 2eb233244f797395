// The table of fuzz targets and the abort used for contract violations.
#include <cstdio>
#include <cstdlib>

#include "tests/fuzz/fuzz_target.h"

namespace e2eaff::fuzz {

const std::vector<FuzzTarget>& AllFuzzTargets() {
  static const std::vector<FuzzTarget> kTargets = {
      {"obj_reader", &ObjReaderTarget},     {"ply_reader", &PlyReaderTarget},
      {"partnet_urdf", &PartNetUrdfTarget}, {"run_config", &RunConfigTarget},
      {"worker_step", &WorkerStepTarget},   {"query_request", &QueryRequestTarget},
      {"pcd_reader", &PcdReaderTarget},
  };
  return kTargets;
}

void FuzzCheck(bool ok, const std::string& what) {
  if (ok) return;
  std::fprintf(stderr, "fuzz check failed: %s\n", what.c_str());
  std::fflush(stderr);
  std::abort();
}

}  // namespace e2eaff::fuzz
