# reflpose_module(NAME SOURCES ... DEPS ...): one static library per module,
# headers included as "reflpose/<module>/<file>.h" from the src/ root.
function(reflpose_module name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_library(reflpose_${name} STATIC ${ARG_SOURCES})
  target_include_directories(reflpose_${name} PUBLIC ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(reflpose_${name} PUBLIC ${ARG_DEPS} PRIVATE reflpose_warnings)
endfunction()

# reflpose_test(NAME SOURCES ... DEPS ...): a GoogleTest binary registered with ctest.
function(reflpose_test name)
  if(NOT REFLPOSE_BUILD_TESTS)
    return()
  endif()
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/src)  # test support headers
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main reflpose_warnings)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()
