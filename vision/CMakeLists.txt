# vision: target definitions and the sub-pixel four-circle detector. Depends on none of ours.
file(GLOB SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
add_library(stiffscope_vision STATIC ${SRC})
target_include_directories(stiffscope_vision PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(stiffscope_vision PUBLIC Eigen3::Eigen ${OpenCV_LIBS} yaml-cpp)
target_include_directories(stiffscope_vision PUBLIC ${OpenCV_INCLUDE_DIRS})
