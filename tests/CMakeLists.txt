# One GoogleTest executable per module; every TEST becomes a CTest test, so the
# CTest summary line shows the count.
include(GoogleTest)
set(JAMIX_TEST_DATA_DIR ${CMAKE_CURRENT_SOURCE_DIR}/data)

foreach(module dem arches mapping study)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*.cpp)
  if(sources)
    add_executable(test_${module} ${sources})
    target_link_libraries(test_${module} PRIVATE jamix_${module} GTest::gtest_main jamix_warnings)
    target_compile_definitions(test_${module} PRIVATE
      JAMIX_TEST_DATA_DIR="${JAMIX_TEST_DATA_DIR}"
      JAMIX_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    gtest_discover_tests(test_${module} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${module})
    if(module STREQUAL "study")
      # End-to-end tests run the real command (exit codes, kill -9 and resume).
      target_compile_definitions(test_study PRIVATE JAMIX_BINARY="$<TARGET_FILE:jamix>")
      add_dependencies(test_study jamix)
    endif()
  endif()
endforeach()
