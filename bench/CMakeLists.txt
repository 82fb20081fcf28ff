# Benchmarks are built; CTest runs only a smoke run of bench_silo (below), never the timings; see docs/performance.md.
file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(src ${bench_sources})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE jamix_study jamix_warnings)
  target_compile_definitions(${name} PRIVATE JAMIX_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endforeach()

# A smoke run of bench_silo in CTest (the timings themselves are not tested).
if(JAMIX_BUILD_TESTS)
  add_test(NAME BenchSilo.StateCacheRepeatsTheWarmedUpRun
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/smoke_state_cache.sh $<TARGET_FILE:bench_silo>
                   ${PROJECT_SOURCE_DIR}/scenes/tiny_multipass.toml ${CMAKE_BINARY_DIR}/tests/scratch/bench-smoke)
  set_tests_properties(BenchSilo.StateCacheRepeatsTheWarmedUpRun PROPERTIES LABELS bench TIMEOUT 120 FIXTURES_REQUIRED scratch)
endif()
