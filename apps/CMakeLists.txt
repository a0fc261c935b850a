# apps: the one `stiffscope` binary. Each subcommand lives in its own cmd_*.cc and registers itself; options.cc holds
# the shared option vocabulary and progress.cc the progress line. Everything but main.cc is an object library, so that
# tests/apps can run the command line in-process (the hostile-input table forks it per case).
file(GLOB SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
list(REMOVE_ITEM SRC ${CMAKE_CURRENT_SOURCE_DIR}/main.cc)
add_library(stiffscope_cli OBJECT ${SRC})
target_include_directories(stiffscope_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(stiffscope_cli PUBLIC stiffscope_pipeline stiffscope_report stiffscope_compensation stiffscope_twin stiffscope_acquisition stiffscope_processing stiffscope_calibration stiffscope_vision
  stiffscope_analysis stiffscope_recordings CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_definitions(stiffscope_cli PRIVATE STIFFSCOPE_SOURCE_DIR="${STIFFSCOPE_SOURCE_DIR}"
  STIFFSCOPE_VERSION="${PROJECT_VERSION}")
if(STIFFSCOPE_PCH)
  target_precompile_headers(stiffscope_cli PRIVATE <CLI/CLI.hpp> <nlohmann/json.hpp>)
endif()
stiffscope_light_opt(stiffscope_cli)
add_executable(stiffscope main.cc)
target_link_libraries(stiffscope PRIVATE stiffscope_cli)
