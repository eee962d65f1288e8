find_package(GTest REQUIRED)
include(GoogleTest)

add_library(kiloservo_test_support STATIC support/allocation_counter.cpp)
target_include_directories(kiloservo_test_support PUBLIC support)
target_compile_features(kiloservo_test_support PUBLIC cxx_std_20)
kiloservo_warnings(kiloservo_test_support)

# kiloservo_add_test(NAME SOURCES ... DEPS ...): one GoogleTest binary, its tests discovered by ctest.
function(kiloservo_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} kiloservo_test_support GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    KILOSERVO_SOURCE_DIR="${PROJECT_SOURCE_DIR}" KILOSERVO_BINARY_DIR="${PROJECT_BINARY_DIR}")
  kiloservo_warnings(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

add_subdirectory(core)
add_subdirectory(io)
add_subdirectory(config)
add_subdirectory(calib)
add_subdirectory(encoder)
add_subdirectory(traj)
add_subdirectory(sim)
add_subdirectory(control)
add_subdirectory(detect)
add_subdirectory(apps)
