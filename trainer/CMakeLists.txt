# visa::trainer: track-to-voxel grounding, the VISA losses and gradients, training frames from
# nuScenes, occupancy label readers, metrics and rollouts. No SQLite, no gRPC: where the audits
# come from is visa::fetch, above it (the top-level CMakeLists.txt checks the link closure).
# libzip for the Occ3D labels.npz reader, through pkg-config: Debian's libzip CMake config
# requires the zipcmp/zipmerge tools of another package.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)
visa_library(NAME visa_trainer ALIAS trainer SOURCES
  grid.cc
  oriented_box.cc
  visa_options.cc
  box_target.cc
  skip_reason.cc
  box_usage.cc
  priors.cc
  visa_losses.cc
  grounding.cc
  audit_match.cc
  visa_frame.cc
  fast_exp.cc
  npy.cc
  occupancy_labels.cc
  occupancy_metrics.cc
  rollout.cc
  eval_json.cc
  eval_inputs.cc
  eval_driver.cc
  demo_head.cc
  forecast.cc
  rollout_scorer.cc
  visa_options_json.cc
  loss_json.cc
  nuscenes_frames.cc
  PUBLIC visa::core visa::fileio visa::nuscenes Eigen3::Eigen Threads::Threads
  PRIVATE PkgConfig::LIBZIP)
# Eigen arithmetic: -O2 under the sanitizers too, or the demo test takes ten minutes.
set_target_properties(visa_trainer PROPERTIES VISA_SANITIZED_OPT 2)

visa_test(NAME trainer_test
  SOURCES grid_test.cc oriented_box_test.cc visa_losses_test.cc grounding_test.cc
          audit_match_test.cc priors_test.cc visa_frame_test.cc fast_exp_test.cc
          occupancy_labels_test.cc occupancy_metrics_test.cc occupancy_protocols_test.cc
          eval_inputs_test.cc eval_driver_test.cc
          loss_json_test.cc
          box_usage_test.cc thresholds_test.cc
  LIBS visa::trainer visa::testing)
visa_test(NAME trainer_nuscenes_test SOURCES nuscenes_frames_test.cc rollout_test.cc forecast_test.cc
          tracked_frames_test.cc
  LIBS visa::trainer visa::tracks visa::testing visa::sim)
