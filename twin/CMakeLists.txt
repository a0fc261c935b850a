# twin: the simulated HIPHAD bench (simulated cameras and their renderer, the twin on the bench and its clock, the
# twin's sessions of images, rendered calibration views, the simulated encoder sweep, the twin's captures for verify).
# May use recordings, vision, calibration, analysis, acquisition.
file(GLOB SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
add_library(stiffscope_twin STATIC ${SRC})
target_include_directories(stiffscope_twin PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(stiffscope_twin PUBLIC stiffscope_acquisition stiffscope_calibration stiffscope_vision
  stiffscope_analysis stiffscope_recordings ${OpenCV_LIBS} PRIVATE nlohmann_json::nlohmann_json)
