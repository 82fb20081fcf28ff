# One GoogleTest executable per module; every TEST becomes a CTest test, so the
# CTest summary line shows the count.
include(GoogleTest)
set(JAMIX_TEST_DATA_DIR ${CMAKE_CURRENT_SOURCE_DIR}/data)

# Every file a test writes goes under one scratch folder of the build tree,
# emptied before each CTest run and removed after it (tests/common/scratch.hpp):
# no cache or output of one run can be read by the next.
set(JAMIX_TEST_SCRATCH ${CMAKE_CURRENT_BINARY_DIR}/scratch)
add_test(NAME scratch.clear_before COMMAND ${CMAKE_COMMAND} -E rm -rf ${JAMIX_TEST_SCRATCH})
add_test(NAME scratch.remove_after COMMAND ${CMAKE_COMMAND} -E rm -rf ${JAMIX_TEST_SCRATCH})
set_tests_properties(scratch.clear_before PROPERTIES FIXTURES_SETUP scratch)
set_tests_properties(scratch.remove_after PROPERTIES FIXTURES_CLEANUP scratch)

# Who may include whom (docs/ARCHITECTURE.md), checked by tools/check_includes.py:
# the tree keeps every rule, and the check does fail, naming file, line, include
# and rule, on a fixture tree that breaks three of them (tests/data/include_rules).
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME IncludeRules.TreeKeepsThem
         COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/tools/check_includes.py --root ${PROJECT_SOURCE_DIR})
add_test(NAME IncludeRules.BrokenRulesAreReported
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/include_rules/test_check_includes.py
                 ${PROJECT_SOURCE_DIR}/tools/check_includes.py ${JAMIX_TEST_DATA_DIR}/include_rules)
set_tests_properties(IncludeRules.TreeKeepsThem IncludeRules.BrokenRulesAreReported
                     PROPERTIES LABELS include_rules TIMEOUT 60)

foreach(module dem arches mapping study)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*.cpp)
  if(sources)
    add_executable(test_${module} ${sources})
    target_link_libraries(test_${module} PRIVATE jamix_${module} GTest::gtest_main jamix_warnings)
    target_include_directories(test_${module} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/common)
    target_compile_definitions(test_${module} PRIVATE
      JAMIX_TEST_DATA_DIR="${JAMIX_TEST_DATA_DIR}"
      JAMIX_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    gtest_discover_tests(test_${module} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${module}
      FIXTURES_REQUIRED scratch ENVIRONMENT JAMIX_TEST_SCRATCH=${JAMIX_TEST_SCRATCH}
      TIMEOUT 600)  # a hang fails in minutes, not at CI's end
    if(module STREQUAL "study")
      # End-to-end tests run the real command (exit codes, kill -9 and resume).
      target_compile_definitions(test_study PRIVATE JAMIX_BINARY="$<TARGET_FILE:jamix>")
      add_dependencies(test_study jamix)
    endif()
  endif()
endforeach()
