# Tests for module X live in tests/X/ and build one GoogleTest executable test_X.
include(GoogleTest)
# Every test's temporary folder (TMPDIR, so std::filesystem::temp_directory_path() and the programs the tests start)
# is inside the build tree, and is emptied once at the start of each ctest run (the fixture test below): the tests'
# scratch folders no longer pile up in /tmp, and the last run's stay for a look until the next run.
set(STIFFSCOPE_TEST_TMP ${CMAKE_BINARY_DIR}/test-tmp)
add_test(NAME scratch.clear COMMAND ${CMAKE_COMMAND} -DDIR=${STIFFSCOPE_TEST_TMP} -P ${CMAKE_CURRENT_SOURCE_DIR}/clear_scratch.cmake)
set_tests_properties(scratch.clear PROPERTIES FIXTURES_SETUP scratch)
# The test files of a module are compiled a few at a time in one translation unit (CMake's unity build): each of
# them spends most of its compile time parsing the same Eigen, Ceres and GoogleTest headers (tests/vision: 51 s of
# compile time as single files, 25 s in batches). So names at file scope (anonymous namespaces included) must differ
# between the files of a module. Off: one file each.
option(STIFFSCOPE_UNITY_TESTS "Compile the test files in batches (unity build)" ON)
set(STIFFSCOPE_UNITY_BATCH 6 CACHE STRING "Test files per unity batch")
function(stiffscope_module_test module)
  file(GLOB SRC CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*.cc)
  if(NOT SRC)
    return()
  endif()
  add_executable(test_${module} ${SRC})
  if(STIFFSCOPE_UNITY_TESTS AND NOT module STREQUAL "apps")  # the CLI tests' per-file run()/p()/kDir helpers
    set_target_properties(test_${module} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE ${STIFFSCOPE_UNITY_BATCH})
  endif()
  target_link_libraries(test_${module} PRIVATE ${ARGN} GTest::gtest_main GTest::gmock)
  stiffscope_light_opt(test_${module})
  target_include_directories(test_${module} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})  # common/: helpers shared by modules
  target_compile_definitions(test_${module} PRIVATE
    STIFFSCOPE_SOURCE_DIR="${STIFFSCOPE_SOURCE_DIR}"
    STIFFSCOPE_SHARED_DIR="${STIFFSCOPE_SHARED_DIR}"
    STIFFSCOPE_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  gtest_discover_tests(test_${module} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${module} FIXTURES_REQUIRED scratch
                       ENVIRONMENT "TMPDIR=${STIFFSCOPE_TEST_TMP}")
endfunction()
stiffscope_module_test(core stiffscope_core)
stiffscope_module_test(recordings stiffscope_recordings)
# The session writer that session_crash_test.cc kills at random moments.
add_executable(session_crash_writer recordings/helpers/session_crash_writer.cc)
target_link_libraries(session_crash_writer PRIVATE stiffscope_recordings)
add_dependencies(test_recordings session_crash_writer)
stiffscope_module_test(analysis stiffscope_analysis)
stiffscope_module_test(vision stiffscope_vision)
stiffscope_module_test(calibration stiffscope_calibration stiffscope_twin)  # twin: renders the plate and calibration views with ground truth
stiffscope_module_test(acquisition stiffscope_acquisition)
# twin: processing reprocesses the sessions captured through Aravis as `process` does.
stiffscope_module_test(twin stiffscope_twin stiffscope_processing)
stiffscope_module_test(report stiffscope_report ${OpenCV_LIBS})  # OpenCV: decodes the browser screenshot
# The processing tests read sessions of the twin's images (the twin renders them) and run the built binary.
stiffscope_module_test(processing stiffscope_processing stiffscope_twin nlohmann_json::nlohmann_json)
if(TARGET test_processing)
  add_dependencies(test_processing stiffscope)
endif()
# A fake GigE camera serving the twin's plate in a process of its own, for the capture tests that kill one mid-session.
add_executable(fake_camera_process twin/helpers/fake_camera_process.cc)
target_link_libraries(fake_camera_process PRIVATE stiffscope_twin)
add_dependencies(test_acquisition fake_camera_process stiffscope)
# The compensation tests (the allocation-counting test replaces the global operator new of test_compensation), and a
# C program (compiled as C, the only C in the project) that uses compensation.h.
stiffscope_module_test(compensation stiffscope_compensation)
add_dependencies(test_compensation stiffscope)  # stream_cli_test.cc runs the command as a live loop
enable_language(C)
add_executable(compensation_c_example compensation/c_example.c)
target_link_libraries(compensation_c_example PRIVATE stiffscope_compensation)
set_target_properties(compensation_c_example PROPERTIES LINKER_LANGUAGE CXX C_STANDARD 99 C_STANDARD_REQUIRED ON)
add_test(NAME compensation.c_interface COMMAND compensation_c_example ${STIFFSCOPE_SOURCE_DIR}/config/hiphad.yaml)
set_tests_properties(compensation.c_interface PROPERTIES LABELS compensation)
stiffscope_module_test(pipeline stiffscope_pipeline)
# CLI tests run the built binary, and the command line in-process (stiffscope_cli) where thousands of runs are needed.
stiffscope_module_test(apps stiffscope_cli nlohmann_json::nlohmann_json Eigen3::Eigen)
# The command line with a test-only effect registered (test_only_effect_test.cc).
add_executable(stiffscope_with_hook apps/helpers/stiffscope_with_hook.cc)
target_link_libraries(stiffscope_with_hook PRIVATE stiffscope_cli)
target_include_directories(stiffscope_with_hook PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
stiffscope_light_opt(stiffscope_with_hook)
if(TARGET test_apps)
  add_dependencies(test_apps stiffscope stiffscope_with_hook)
endif()
# No function or lambda of the libraries and apps/ over 120 lines (scripts/function-lengths.py, which .ci/run also
# runs before the build), and the script's own measure on made-up code.
add_test(NAME scripts.function_lengths_self_test COMMAND python3 ${STIFFSCOPE_SOURCE_DIR}/scripts/function-lengths.py --self-test)
add_test(NAME scripts.function_lengths COMMAND python3 ${STIFFSCOPE_SOURCE_DIR}/scripts/function-lengths.py)
set_tests_properties(scripts.function_lengths_self_test scripts.function_lengths PROPERTIES LABELS scripts)
