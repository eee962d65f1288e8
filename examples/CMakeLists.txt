# Examples.

# traj: the paper's Figures 4 and 5 and the 8-point case, with plots and a metrics table.
add_executable(paper_figures paper_figures.cpp)
target_link_libraries(paper_figures PRIVATE kiloservo::traj)
kiloservo_warnings(paper_figures)

# calib + encoder: the calibration and encoder tables against the renderer's exact truth.
add_executable(calib_encoder_tables calib_encoder_tables.cpp)
target_link_libraries(calib_encoder_tables PRIVATE kiloservo::calib kiloservo::encoder kiloservo::sim kiloservo::detect)
kiloservo_warnings(calib_encoder_tables)
