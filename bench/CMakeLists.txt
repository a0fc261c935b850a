# bench: Google Benchmark programs (`stiffscope_bench`); one bench_*.cc per module.
file(GLOB SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_executable(stiffscope_bench ${SRC})
target_link_libraries(stiffscope_bench PRIVATE stiffscope_compensation stiffscope_twin stiffscope_acquisition stiffscope_processing stiffscope_vision stiffscope_analysis
  benchmark::benchmark_main)
target_include_directories(stiffscope_bench PRIVATE ${STIFFSCOPE_SOURCE_DIR}/tests/calibration)  # plate_study.hpp, sim_fixture.hpp
target_compile_definitions(stiffscope_bench PRIVATE STIFFSCOPE_SOURCE_DIR="${STIFFSCOPE_SOURCE_DIR}"
  STIFFSCOPE_SHARED_DIR="${STIFFSCOPE_SHARED_DIR}")
