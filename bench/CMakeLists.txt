# Benchmarks: each prints measured figures (recorded in docs/PERFORMANCE.md).
foreach(area platform geometry assets sim learner server soak)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
    add_subdirectory(${area})
  endif()
endforeach()
