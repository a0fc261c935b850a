# compensation: the measured compliance used online (a Compensator per controller, the workspace map, the C interface).
# Depends on analysis only (and OpenSSL for the device file's SHA-256, which analysis cannot reach).
find_package(OpenSSL REQUIRED)
file(GLOB SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
add_library(stiffscope_compensation STATIC ${SRC})
target_include_directories(stiffscope_compensation PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(stiffscope_compensation PUBLIC stiffscope_analysis PRIVATE OpenSSL::Crypto nlohmann_json::nlohmann_json)
