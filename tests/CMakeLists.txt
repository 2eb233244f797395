# One subfolder per library folder; integration tests that start real
# processes live in tests/integration.
foreach(sub platform rpc geometry viz assets cli sim_worker learner server integration deploy fuzz)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt)
    add_subdirectory(${sub})
  endif()
endforeach()
