# acquisition: what a lab runs to capture: the frame-source interface, GigE cameras via Aravis (and Aravis's fake
# camera for their tests), encoder sources, the capture driver and session, settle detection, the live view.
# May use core, recordings, vision, calibration, analysis.
file(GLOB SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
add_library(stiffscope_acquisition STATIC ${SRC})
target_include_directories(stiffscope_acquisition PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(stiffscope_acquisition PUBLIC stiffscope_recordings stiffscope_vision
  stiffscope_calibration stiffscope_analysis ${OpenCV_LIBS} PkgConfig::ARAVIS
  PRIVATE PkgConfig::HTTPLIB nlohmann_json::nlohmann_json)
