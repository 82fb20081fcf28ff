# Benchmarks are built but never run by CTest; see docs/performance.md.
file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(src ${bench_sources})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE jamix_study jamix_warnings)
  target_compile_definitions(${name} PRIVATE JAMIX_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endforeach()
