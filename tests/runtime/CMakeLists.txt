kiloservo_add_test(runtime_tests
  SOURCES host_steal_test.cpp scripted_run_test.cpp realtime_test.cpp recorded_run_test.cpp
          time_stamp_test.cpp warmup_test.cpp
  DEPS kiloservo::runtime kiloservo::sim kiloservo::io)
# The loop on the virtual camera: the GigE Vision port on loopback, one test at a time and alone
# (RUN_SERIAL: a 1 kHz loop needs the cores). Labelled "realtime": a 3-period watchdog at 1 kHz
# needs a machine that never stalls a thread for 3 ms, which a shared 2-core one does; so the test
# presets leave them out, and `ctest --test-dir build/release -L realtime` runs them.
add_executable(runtime_gige_tests runtime_test.cpp)
target_link_libraries(runtime_gige_tests PRIVATE kiloservo::runtime kiloservo::sim
                                                 kiloservo_test_support GTest::gtest_main)
kiloservo_warnings(runtime_gige_tests)
gtest_discover_tests(runtime_gige_tests DISCOVERY_TIMEOUT 60
                     PROPERTIES TIMEOUT 600 RESOURCE_LOCK kiloservo_gige_loopback RUN_SERIAL TRUE
                                LABELS realtime)
