# pipeline: the main job's chain on the twin as library steps (demo.hpp); `stiffscope demo` parses, calls, prints.
file(GLOB SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
add_library(stiffscope_pipeline STATIC ${SRC})
target_include_directories(stiffscope_pipeline PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(stiffscope_pipeline PUBLIC stiffscope_report stiffscope_compensation stiffscope_twin stiffscope_acquisition
  stiffscope_processing stiffscope_calibration stiffscope_vision stiffscope_analysis stiffscope_recordings stiffscope_core
  nlohmann_json::nlohmann_json)
