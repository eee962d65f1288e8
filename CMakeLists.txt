# SPDX-License-Identifier: MIT
cmake_minimum_required(VERSION 3.25)
project(kiloservo VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Direct visual servoing at 1 kHz on repetitive product patterns")

option(KILOSERVO_BUILD_TESTS "Build the unit tests" ON)
option(KILOSERVO_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(KILOSERVO_BUILD_EXAMPLES "Build the example programs" ON)
option(KILOSERVO_BUILD_FUZZERS "Build the libFuzzer targets (needs clang)" OFF)
option(KILOSERVO_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

list(APPEND CMAKE_MODULE_PATH "${PROJECT_SOURCE_DIR}/cmake")
include(GNUInstallDirs)
include(KiloservoModule)

find_package(PkgConfig REQUIRED)
find_package(PNG REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(tomlplusplus REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
pkg_check_modules(PLPLOT REQUIRED IMPORTED_TARGET plplot)

# Modules, in dependency order: each may use only those before it (README, "Architecture").
add_subdirectory(src/core)
add_subdirectory(src/io)
add_subdirectory(src/detect)
add_subdirectory(src/calib)
add_subdirectory(src/encoder)
add_subdirectory(src/traj)
add_subdirectory(src/sim)
add_subdirectory(src/control)
add_subdirectory(src/camera)
add_subdirectory(src/runtime)
add_subdirectory(src)

add_subdirectory(apps/kiloservo)

if(KILOSERVO_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(KILOSERVO_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
if(KILOSERVO_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
if(KILOSERVO_BUILD_FUZZERS)
  add_subdirectory(tests/fuzz)
endif()

include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/kiloservoConfig.cmake.in
  "${PROJECT_BINARY_DIR}/kiloservoConfig.cmake"
  INSTALL_DESTINATION "${CMAKE_INSTALL_LIBDIR}/cmake/kiloservo")
write_basic_package_version_file("${PROJECT_BINARY_DIR}/kiloservoConfigVersion.cmake"
  COMPATIBILITY SameMinorVersion)
install(EXPORT kiloservoTargets NAMESPACE kiloservo::
        DESTINATION "${CMAKE_INSTALL_LIBDIR}/cmake/kiloservo")
install(FILES "${PROJECT_BINARY_DIR}/kiloservoConfig.cmake"
              "${PROJECT_BINARY_DIR}/kiloservoConfigVersion.cmake"
        DESTINATION "${CMAKE_INSTALL_LIBDIR}/cmake/kiloservo")
install(DIRECTORY include/kiloservo DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}")
