# Empties the tests' temporary folder (TMPDIR of every test, see CMakeLists.txt): cmake -DDIR=FOLDER -P clear_scratch.cmake
if(NOT DIR)
  message(FATAL_ERROR "clear_scratch.cmake needs -DDIR=FOLDER")
endif()
file(REMOVE_RECURSE ${DIR})
file(MAKE_DIRECTORY ${DIR})
