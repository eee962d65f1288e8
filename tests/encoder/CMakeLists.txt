kiloservo_add_test(encoder_tests
  SOURCES visual_encoder_test.cpp
  DEPS kiloservo::encoder kiloservo::sim)
