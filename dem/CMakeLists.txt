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
