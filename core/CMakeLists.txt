# core: what every module shares (one thread pool, one number formatter, one way to quote a file's value, one YAML/JSON
# file reader). Depends on none of ours.
file(GLOB SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
add_library(stiffscope_core STATIC ${SRC})
target_include_directories(stiffscope_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(stiffscope_core PUBLIC yaml-cpp nlohmann_json::nlohmann_json)
