kiloservo_add_module(sim
  SOURCES scene_config.cpp stage_config.cpp
  PUBLIC_DEPS kiloservo::core kiloservo::io kiloservo::calib)
