# The tests that serve a virtual camera share the GigE Vision port on loopback: one at a time
# (RESOURCE_LOCK), hence not kiloservo_add_test (whose test properties are fixed). Labelled
# "gige": the release tests run them, the ASan run leaves them out (a 1000 fps fake camera under
# ASan's slowdown is not what they test).
kiloservo_add_test(camera_tests
  SOURCES file_source_test.cpp
  DEPS kiloservo::camera kiloservo::io)
add_executable(camera_gige_tests virtual_camera_test.cpp)
target_link_libraries(camera_gige_tests PRIVATE kiloservo::camera kiloservo::sim kiloservo_test_support
                                                GTest::gtest_main)
kiloservo_warnings(camera_gige_tests)
gtest_discover_tests(camera_gige_tests DISCOVERY_TIMEOUT 60
                     PROPERTIES TIMEOUT 600 RESOURCE_LOCK kiloservo_gige_loopback RUN_SERIAL TRUE
                                LABELS gige)
