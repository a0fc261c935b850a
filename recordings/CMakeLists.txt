# recordings: on-disk formats of sessions and results, written atomically. Depends on none of ours.
file(GLOB SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
add_library(stiffscope_recordings STATIC ${SRC})
target_include_directories(stiffscope_recordings PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(stiffscope_recordings PUBLIC nlohmann_json::nlohmann_json)
