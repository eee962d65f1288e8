kiloservo_add_test(encoder_tests
  SOURCES visual_encoder_test.cpp
  DEPS kiloservo::encoder kiloservo::sim)
kiloservo_add_test(encode_command_tests SOURCES encode_command_test.cpp DEPS)
add_dependencies(encode_command_tests kiloservo_cli)
