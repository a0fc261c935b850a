# report: the HTML/SVG report of a diagnosis, the measurement chain and the acceptance test. Depends on analysis and
# recordings (its files are written atomically).
file(GLOB SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cc)
add_library(stiffscope_report STATIC ${SRC})
target_include_directories(stiffscope_report PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(stiffscope_report PUBLIC stiffscope_analysis stiffscope_recordings)
