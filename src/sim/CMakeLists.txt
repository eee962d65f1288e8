kiloservo_add_module(sim
  SOURCES camera_simulator.cpp digitise_row.cpp gauss_legendre.cpp live_stage.cpp product_pattern.cpp render_frame.cpp
          scene_config.cpp stage_config.cpp xy_stage.cpp
  PUBLIC_DEPS kiloservo::core kiloservo::io kiloservo::calib)
