# visa::trainer: audit fetching, track-to-voxel grounding, the VISA losses and gradients,
# occupancy label readers and metrics. No gRPC here (the gRPC fetcher is its own target).
add_library(visa_trainer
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
  visa_options_json.cc
  loss_json.cc
)
add_library(visa::trainer ALIAS visa_trainer)
target_include_directories(visa_trainer PUBLIC ${PROJECT_SOURCE_DIR})
# libzip for the Occ3D labels.npz reader, through pkg-config: Debian's libzip CMake config
# requires the zipcmp/zipmerge tools of another package.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)
target_link_libraries(visa_trainer PUBLIC visa::core Eigen3::Eigen PRIVATE PkgConfig::LIBZIP)
visa_strict(visa_trainer)
# Eigen arithmetic: -O2 under the sanitizers too, or the demo test takes ten minutes.
set_target_properties(visa_trainer PROPERTIES VISA_SANITIZED_OPT 2)

# visa::trainer_fetch: audits for training frames (LRU cache, prefetch) from a JSONL export or
# a bank directory. The gRPC source has a target of its own (visa::trainer_grpc, below).
add_library(visa_trainer_fetch audit_fetcher.cc jsonl_audit_source.cc bank_audit_source.cc
                              audit_path.cc)
add_library(visa::trainer_fetch ALIAS visa_trainer_fetch)
target_link_libraries(visa_trainer_fetch PUBLIC visa::trainer visa::storage Threads::Threads)
visa_strict(visa_trainer_fetch)

# visa::trainer_nuscenes: training frames (boxes in the occupancy frame) from nuScenes tables.
add_library(visa_trainer_nuscenes nuscenes_frames.cc)
add_library(visa::trainer_nuscenes ALIAS visa_trainer_nuscenes)
target_link_libraries(visa_trainer_nuscenes PUBLIC visa::trainer visa::nuscenes)
visa_strict(visa_trainer_nuscenes)

# The trainer demo (train_demo.h) and its executable visa_train_demo.
add_library(visa_trainer_demo train_demo.cc)
add_library(visa::trainer_demo ALIAS visa_trainer_demo)
target_link_libraries(visa_trainer_demo PUBLIC visa::trainer_nuscenes visa::trainer_fetch)
visa_strict(visa_trainer_demo)
set_target_properties(visa_trainer_demo PROPERTIES VISA_SANITIZED_OPT 2 VISA_FUZZ_COVERAGE OFF)
add_executable(visa_train_demo train_demo_main.cc)
target_link_libraries(visa_train_demo PRIVATE visa::trainer_demo visa::cli)
visa_strict(visa_train_demo)

# visa::trainer_cli: the trainer's `visa` subcommands (loss, eval, report), linked into the
# binary; the rollout needs the nuScenes poses, its plot OpenCV's drawing.
add_library(visa_trainer_cli loss_command.cc eval_command.cc line_plot.cc
  report_command.cc run_report.cc)
add_library(visa::trainer_cli ALIAS visa_trainer_cli)
target_link_libraries(visa_trainer_cli PUBLIC visa::trainer visa::trainer_nuscenes visa::cli
  PRIVATE ${OpenCV_LIBS})
visa_strict(visa_trainer_cli)

visa_test(NAME trainer_test
  SOURCES grid_test.cc oriented_box_test.cc visa_losses_test.cc grounding_test.cc
          audit_match_test.cc priors_test.cc visa_frame_test.cc fast_exp_test.cc
          occupancy_labels_test.cc occupancy_metrics_test.cc loss_json_test.cc
          box_usage_test.cc thresholds_test.cc
  LIBS visa::trainer)

visa_test(NAME trainer_fetch_test SOURCES audit_fetcher_test.cc audit_path_test.cc
  LIBS visa::trainer_fetch)
visa_test(NAME trainer_nuscenes_test SOURCES nuscenes_frames_test.cc rollout_test.cc
  LIBS visa::trainer_nuscenes visa::testing)
visa_test(NAME trainer_cli_test SOURCES run_report_test.cc line_plot_test.cc
  LIBS visa::trainer_cli ${OpenCV_LIBS})
visa_test(NAME trainer_demo_test SOURCES train_demo_test.cc
  LIBS visa::trainer_demo visa::testing LABELS unit slow TIMEOUT 300)

# visa::trainer_grpc: the AuditSource over a running audit server (BatchGetAudits), on the
# small client library only (no command line, OpenCV or server), so the extension can link it.
add_library(visa_trainer_grpc grpc_audit_source.cc)
add_library(visa::trainer_grpc ALIAS visa_trainer_grpc)
target_link_libraries(visa_trainer_grpc PUBLIC visa::trainer_fetch visa::audit_client)
visa_strict(visa_trainer_grpc)
