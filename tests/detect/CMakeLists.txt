kiloservo_add_test(detect_tests
  SOURCES otsu_test.cpp labelling_test.cpp subpixel_edge_test.cpp edge_fit_test.cpp
          feature_detector_test.cpp detection_format_test.cpp detect_command_test.cpp
          edge_window_test.cpp pixel_locking_test.cpp shading_test.cpp
  DEPS kiloservo::detect kiloservo::sim kiloservo::io nlohmann_json::nlohmann_json)
add_dependencies(detect_tests kiloservo_cli)
kiloservo_add_test(tracking_detector_tests SOURCES tracking_detector_test.cpp
  DEPS kiloservo::detect kiloservo::sim)
