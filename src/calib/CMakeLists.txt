kiloservo_add_module(calib
  SOURCES telecentric_camera.cpp
  PUBLIC_DEPS kiloservo::core kiloservo::io)
