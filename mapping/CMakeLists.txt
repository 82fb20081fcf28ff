# jamix_mapping: see docs/ARCHITECTURE.md for what this module may include.
file(GLOB JAMIX_MAPPING_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(jamix_mapping STATIC ${JAMIX_MAPPING_SOURCES})
target_include_directories(jamix_mapping PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(jamix_mapping PRIVATE jamix_warnings)
target_link_libraries(jamix_mapping PUBLIC jamix_dem Eigen3::Eigen GSL::gsl nlohmann_json::nlohmann_json)
