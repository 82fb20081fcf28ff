# jamix_study: one library of six rooms, each a folder with its headers in
# include/jamix/study/<room>/ (docs/ARCHITECTURE.md: what each holds and may
# include; tools/check_includes.py checks it); and the jamix command.
set(JAMIX_STUDY_ROOMS analysis plot run models sweeps cli)
set(JAMIX_STUDY_SOURCES "")
foreach(room ${JAMIX_STUDY_ROOMS})
  file(GLOB room_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${room}/*.cpp)
  list(APPEND JAMIX_STUDY_SOURCES ${room_sources})
endforeach()
list(REMOVE_ITEM JAMIX_STUDY_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/cli/main.cpp)
add_library(jamix_study STATIC ${JAMIX_STUDY_SOURCES})
target_include_directories(jamix_study PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(jamix_study
  PUBLIC jamix_dem jamix_arches jamix_mapping GSL::gsl tomlplusplus::tomlplusplus
         nlohmann_json::nlohmann_json fmt::fmt PkgConfig::CAIRO
  PRIVATE jamix_warnings)

# The README's default scene is scenes/quickstart.toml, compiled in so that
# `jamix run` needs no file and the two can never differ.
file(READ ${PROJECT_SOURCE_DIR}/scenes/quickstart.toml JAMIX_QUICKSTART_TOML)
file(CONFIGURE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/generated/quickstart_scene.inc
     CONTENT "constexpr const char* kQuickstartToml = R\"jamixscene(@JAMIX_QUICKSTART_TOML@)jamixscene\";\n" @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/scenes/quickstart.toml)
target_include_directories(jamix_study PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)

add_executable(jamix cli/main.cpp)
target_link_libraries(jamix PRIVATE jamix_study CLI11::CLI11 jamix_warnings)
