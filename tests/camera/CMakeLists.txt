# The tests that serve a virtual camera share the GigE Vision port on loopback: one at a time
# (RESOURCE_LOCK), hence not kiloservo_add_test (whose test properties are fixed).
kiloservo_add_test(camera_tests
  SOURCES file_source_test.cpp
  DEPS kiloservo::camera kiloservo::io)
add_executable(camera_gige_tests virtual_camera_test.cpp)
target_link_libraries(camera_gige_tests PRIVATE kiloservo::camera kiloservo::sim kiloservo_test_support
                                                GTest::gtest_main)
kiloservo_warnings(camera_gige_tests)
gtest_discover_tests(camera_gige_tests DISCOVERY_TIMEOUT 60
                     PROPERTIES TIMEOUT 600 RESOURCE_LOCK kiloservo_gige_loopback)
