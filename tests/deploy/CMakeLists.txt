# Static checks of deploy/: Kubernetes renderings, systemd units, Slurm
# scripts, the Dockerfile. No C++ targets; each test exits 77 (reported as
# skipped) when the tool it needs is missing on this machine.
foreach(check k8s systemd slurm docker)
  add_test(NAME deploy_${check}
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_${check}.sh ${CMAKE_CURRENT_SOURCE_DIR}/../..)
  set_tests_properties(deploy_${check} PROPERTIES
    SKIP_RETURN_CODE 77 TIMEOUT 120 LABELS "deploy")
endforeach()
