kiloservo_add_module(encoder
  SOURCES visual_encoder.cpp frame_encoder.cpp
  PUBLIC_DEPS kiloservo::core kiloservo::calib kiloservo::detect
  PRIVATE_DEPS kiloservo::io)
