# calibration: encoder calibration (thesis 3.5) and, later, camera/rig calibration. May use vision.
file(GLOB SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
add_library(stiffscope_calibration STATIC ${SRC})
target_include_directories(stiffscope_calibration PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(stiffscope_calibration PUBLIC stiffscope_vision Eigen3::Eigen)
# encoder calibration and device axes: the device model and kinematics of analysis (eq 3.1), Ceres for the fit.
target_link_libraries(stiffscope_calibration PUBLIC stiffscope_analysis Ceres::ceres)
