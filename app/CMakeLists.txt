# The application layer: the `visa` binary's subcommands (one file per subcommand or group) over
# the components' libraries, and the trainer demo. The only library that includes cli/ (tool and
# benchmark mains aside); nothing includes app/.
# `visa audit` and what it shares with the other commands (the configuration's flags, the path
# checks): a library of its own that links no server and no gRPC (CMakeLists.txt checks its
# link closure at every configure), so the batch path is built without them.
visa_library(NAME visa_app_audit ALIAS app_audit SOURCES
  config_flags.cc
  path_kinds.cc
  audit_command.cc
  PUBLIC visa::cli visa::core visa::config visa::storage visa::audit visa::vlm visa::extract)
set_target_properties(visa_app_audit PROPERTIES VISA_FUZZ_COVERAGE OFF)  # no fuzz target reaches

visa_library(NAME visa_app ALIAS app SOURCES
  connection_flags.cc
  message_json.cc
  serve_command.cc
  submit_command.cc
  progress_command.cc
  inspect_commands.cc
  compare_command.cc
  bank_commands.cc
  extract_command.cc
  track_command.cc
  canonicalize_command.cc
  version_command.cc
  loss_command.cc
  eval_command.cc
  report_command.cc
  demo_command.cc
  process.cc
  train_demo.cc
  PUBLIC visa::app_audit visa::cli visa::core visa::fileio visa::storage visa::audit visa::config
         visa::server visa::client visa::extract
         visa::nuscenes visa::tracks visa::trainer visa::fetch visa::report gRPC::grpc++
  PRIVATE OpenCV::imgproc)
# The trainer demo's Eigen arithmetic: -O2 under the sanitizers too; no fuzz target reaches here.
set_target_properties(visa_app PROPERTIES VISA_SANITIZED_OPT 2 VISA_FUZZ_COVERAGE OFF)

visa_tool(NAME visa SOURCES main.cc LIBS visa::app)
visa_tool(NAME visa_train_demo SOURCES train_demo_main.cc LIBS visa::app)

visa_test(NAME demo_process_test SOURCES process_test.cc LIBS visa::app)
visa_test(NAME app_flags_test SOURCES config_flags_test.cc audit_command_test.cc
  LIBS visa::app_audit)
visa_test(NAME trainer_demo_test SOURCES train_demo_test.cc
  LIBS visa::app visa::testing visa::sim LABELS unit slow TIMEOUT 300)
