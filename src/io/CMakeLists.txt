kiloservo_add_module(io
  SOURCES atomic_file.cpp config_schema.cpp flat_toml.cpp csv.cpp image_file.cpp line_plot.cpp pgm.cpp png.cpp
  PUBLIC_DEPS kiloservo::core
  PRIVATE_DEPS PNG::PNG tomlplusplus::tomlplusplus PkgConfig::PLPLOT)
