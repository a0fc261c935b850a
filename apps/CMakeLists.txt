# apps: the one `stiffscope` binary. Each subcommand lives in its own cmd_*.cc and registers itself.
file(GLOB SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_executable(stiffscope ${SRC})
target_include_directories(stiffscope PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(stiffscope PRIVATE stiffscope_report stiffscope_acquisition stiffscope_calibration stiffscope_vision
  stiffscope_analysis stiffscope_recordings CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_definitions(stiffscope PRIVATE STIFFSCOPE_SOURCE_DIR="${STIFFSCOPE_SOURCE_DIR}")
