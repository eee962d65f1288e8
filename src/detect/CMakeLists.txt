kiloservo_add_module(detect
  SOURCES detection_format.cpp edge_fit.cpp edge_pass.cpp feature_detector.cpp labelling.cpp otsu.cpp overlay.cpp shading.cpp
          edge_window.cpp paper_centre.cpp pixel_locking.cpp tracking_detector.cpp
  PUBLIC_DEPS kiloservo::core
  PRIVATE_DEPS kiloservo::io nlohmann_json::nlohmann_json)
