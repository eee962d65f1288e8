# The umbrella library: the whole system's config, over every module.
kiloservo_add_module(kiloservo
  SOURCES config.cpp
  PUBLIC_DEPS kiloservo::core kiloservo::io kiloservo::detect kiloservo::calib kiloservo::encoder kiloservo::sim kiloservo::traj kiloservo::control)
