# The light tests solve their oracle least squares with Eigen (the solver's own library).
target_link_libraries(${target} PRIVATE Eigen3::Eigen)
