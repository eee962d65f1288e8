# libFuzzer targets (clang; the "fuzz" preset): one executable per parser. The sources under test
# are compiled into each target so that they carry the fuzzer's coverage instrumentation.
set(KILOSERVO_FUZZ_FLAGS -fsanitize=fuzzer,address,undefined)

add_executable(csv_fuzz csv_fuzz.cpp
  ${PROJECT_SOURCE_DIR}/src/io/csv.cpp
  ${PROJECT_SOURCE_DIR}/src/traj/via_point.cpp
  ${PROJECT_SOURCE_DIR}/src/traj/polynomial_trajectory.cpp
  ${PROJECT_SOURCE_DIR}/src/traj/segment_trajectory.cpp
  ${PROJECT_SOURCE_DIR}/src/traj/plan.cpp)
target_link_libraries(csv_fuzz PRIVATE kiloservo::io)
target_compile_options(csv_fuzz PRIVATE ${KILOSERVO_FUZZ_FLAGS})
target_link_options(csv_fuzz PRIVATE ${KILOSERVO_FUZZ_FLAGS})
