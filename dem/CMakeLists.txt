# jamix_dem: see docs/ARCHITECTURE.md for what this module may include.
file(GLOB JAMIX_DEM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(jamix_dem STATIC ${JAMIX_DEM_SOURCES})
target_include_directories(jamix_dem PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(jamix_dem PRIVATE jamix_warnings)
target_link_libraries(jamix_dem PUBLIC Eigen3::Eigen fmt::fmt Threads::Threads OpenMP::OpenMP_CXX)
# sqrt without errno and non-trapping floating point let the contact law's
# batch loop run in SIMD lanes (GCC will not if-convert possibly trapping
# divisions otherwise). jamix reads neither errno nor FP exceptions; results
# are unchanged (no reassociation, no contraction in ISO C++ mode).
target_compile_options(jamix_dem PRIVATE -fno-math-errno -fno-trapping-math)

# The engine build's identity (dem::engine_build()): a hash of the engine's
# and the fill's sources and of the compiler and flags, remade whenever one of
# them changes. A fill saved by one build is never reused by another.
file(GLOB JAMIX_ENGINE_FILES CONFIGURE_DEPENDS
     ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/src/*.hpp
     ${CMAKE_CURRENT_SOURCE_DIR}/include/jamix/dem/*.hpp
     ${PROJECT_SOURCE_DIR}/study/run/fill.cpp ${PROJECT_SOURCE_DIR}/study/include/jamix/study/run/fill.hpp)
string(TOUPPER "${CMAKE_BUILD_TYPE}" _jamix_build_type)
set(JAMIX_ENGINE_FLAGS "${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION} ${CMAKE_CXX_FLAGS} \
${CMAKE_CXX_FLAGS_${_jamix_build_type}} march=${JAMIX_MARCH} mtune=${JAMIX_MTUNE}")
set(JAMIX_ENGINE_BUILD_HEADER ${CMAKE_CURRENT_BINARY_DIR}/generated/engine_build.h)
add_custom_command(
  OUTPUT ${JAMIX_ENGINE_BUILD_HEADER}
  COMMAND ${CMAKE_COMMAND} "-DOUT=${JAMIX_ENGINE_BUILD_HEADER}" "-DFILES=${JAMIX_ENGINE_FILES}"
          "-DFLAGS=${JAMIX_ENGINE_FLAGS}" -P ${CMAKE_CURRENT_SOURCE_DIR}/engine_build.cmake
  DEPENDS ${JAMIX_ENGINE_FILES} ${CMAKE_CURRENT_SOURCE_DIR}/engine_build.cmake
  COMMENT "jamix: engine build identity"
  VERBATIM)
target_sources(jamix_dem PRIVATE ${JAMIX_ENGINE_BUILD_HEADER})
target_include_directories(jamix_dem PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
