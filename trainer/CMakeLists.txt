# visa::trainer: audit fetching, track-to-voxel grounding, the VISA losses and gradients,
# occupancy label readers and metrics.
add_library(visa_trainer
  grid.cc
)
add_library(visa::trainer ALIAS visa_trainer)
target_include_directories(visa_trainer PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(visa_trainer PUBLIC visa::core Eigen3::Eigen)
visa_strict(visa_trainer)

visa_test(NAME trainer_test SOURCES grid_test.cc LIBS visa::trainer)
