# libFuzzer targets (clang; the "fuzz" preset): one executable per parser. With
# KILOSERVO_BUILD_FUZZERS every project target carries the fuzzer's coverage instrumentation and
# ASan/UBSan (cmake/KiloservoModule.cmake); each target here links the fuzzer runtime.
function(kiloservo_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
endfunction()

kiloservo_add_fuzzer(pgm_fuzz SOURCES pgm_fuzz.cpp DEPS kiloservo::io)
kiloservo_add_fuzzer(png_fuzz SOURCES png_fuzz.cpp DEPS kiloservo::io)
kiloservo_add_fuzzer(config_fuzz SOURCES config_fuzz.cpp DEPS kiloservo::kiloservo)
kiloservo_add_fuzzer(csv_fuzz SOURCES csv_fuzz.cpp DEPS kiloservo::io kiloservo::traj)
kiloservo_add_fuzzer(calib_file_fuzz SOURCES calib_file_fuzz.cpp DEPS kiloservo::calib)
kiloservo_add_fuzzer(proc_stat_fuzz SOURCES proc_stat_fuzz.cpp DEPS kiloservo::runtime)
