# recordings: on-disk formats of sessions and results, written atomically. Depends on core.
find_package(OpenSSL REQUIRED)  # SHA-256 (EVP) of every recorded file
file(GLOB SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
add_library(stiffscope_recordings STATIC ${SRC})
target_include_directories(stiffscope_recordings PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_definitions(stiffscope_recordings PRIVATE STIFFSCOPE_VERSION="${PROJECT_VERSION}")
target_link_libraries(stiffscope_recordings PUBLIC stiffscope_core nlohmann_json::nlohmann_json opencv_core opencv_imgcodecs
  PRIVATE OpenSSL::Crypto)
