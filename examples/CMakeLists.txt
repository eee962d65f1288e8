# Examples.

# traj: the paper's Figures 4 and 5 and the 8-point case, with plots and a metrics table.
add_executable(paper_figures paper_figures.cpp)
target_link_libraries(paper_figures PRIVATE kiloservo::traj)
kiloservo_warnings(paper_figures)
