kiloservo_add_module(io
  SOURCES atomic_file.cpp config_schema.cpp image_file.cpp pgm.cpp png.cpp
  PUBLIC_DEPS kiloservo::core
  PRIVATE_DEPS PNG::PNG tomlplusplus::tomlplusplus)
