# jamix_dem: see docs/ARCHITECTURE.md for what this module may include.
file(GLOB JAMIX_DEM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(jamix_dem STATIC ${JAMIX_DEM_SOURCES})
target_include_directories(jamix_dem PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(jamix_dem PRIVATE jamix_warnings)
target_link_libraries(jamix_dem PUBLIC Eigen3::Eigen fmt::fmt Threads::Threads OpenMP::OpenMP_CXX)
