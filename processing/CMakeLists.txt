# processing: a recorded session of stereo images -> a campaign (detect, plate pose, displacement at W_r with
# covariances, quality flags). Depends on recordings, vision, calibration, analysis.
file(GLOB SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
add_library(stiffscope_processing STATIC ${SRC})
target_include_directories(stiffscope_processing PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(stiffscope_processing PUBLIC stiffscope_recordings stiffscope_vision stiffscope_calibration
  stiffscope_analysis ${OpenCV_LIBS})
