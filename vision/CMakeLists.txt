# vision: targets, the sub-pixel dot detector, and the camera geometry (lens model, stereo rig, triangulation).
# Depends on core.
file(GLOB SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
add_library(stiffscope_vision STATIC ${SRC})
target_include_directories(stiffscope_vision PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(stiffscope_vision PUBLIC stiffscope_core Eigen3::Eigen ${OpenCV_LIBS} yaml-cpp Ceres::ceres)
target_include_directories(stiffscope_vision PUBLIC ${OpenCV_INCLUDE_DIRS})
target_compile_definitions(stiffscope_vision PRIVATE STIFFSCOPE_SOURCE_DIR="${STIFFSCOPE_SOURCE_DIR}")
