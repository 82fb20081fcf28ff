# jamix_arches: see docs/ARCHITECTURE.md for what this module may include.
file(GLOB JAMIX_ARCHES_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(jamix_arches STATIC ${JAMIX_ARCHES_SOURCES})
target_include_directories(jamix_arches PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(jamix_arches PRIVATE jamix_warnings)
target_link_libraries(jamix_arches PUBLIC jamix_dem Boost::graph nlohmann_json::nlohmann_json)
# GSL: Student-t and chi-square quantiles for confidence intervals (statistics.cpp).
target_link_libraries(jamix_arches PRIVATE GSL::gsl)
