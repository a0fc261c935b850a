# analysis: HIPHAD kinematics and stiffness models (VJM, SMA). Depends on core.
file(GLOB SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc ${CMAKE_CURRENT_SOURCE_DIR}/src/diagnosis/*.cc
     ${CMAKE_CURRENT_SOURCE_DIR}/src/effects/*.cc)
add_library(stiffscope_analysis STATIC ${SRC})
target_include_directories(stiffscope_analysis PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(stiffscope_analysis PUBLIC stiffscope_core Eigen3::Eigen yaml-cpp Ceres::ceres nlohmann_json::nlohmann_json)
target_compile_definitions(stiffscope_analysis PRIVATE STIFFSCOPE_SOURCE_DIR="${STIFFSCOPE_SOURCE_DIR}"
  STIFFSCOPE_VERSION="${PROJECT_VERSION}")
