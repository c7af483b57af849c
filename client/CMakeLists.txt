# visa::cli: flag parsing, progress display and interrupt handling shared by every subcommand.
add_library(visa_cli flags.cc progress.cc interrupt.cc regular_file.cc)
add_library(visa::cli ALIAS visa_cli)
target_include_directories(visa_cli PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(visa_cli PUBLIC visa::core)
visa_strict(visa_cli)

# visa::nuscenes: the nuScenes reader and geometry (no OpenCV, no gRPC; the trainer links it).
add_subdirectory(nuscenes)
# visa::extract: crop extraction (OpenCV) and `visa extract`.
add_subdirectory(extract)

# visa::audit_client: the C++ client of the audit service (client/audit_client.h), on proto and
# gRPC only, so that the trainer's gRPC fetcher and the Python extension link it without the
# rest of the command line. Position independent: the extension is a shared object.
add_library(visa_audit_client audit_client.cc)
add_library(visa::audit_client ALIAS visa_audit_client)
target_include_directories(visa_audit_client PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(visa_audit_client PUBLIC visa::core visa::proto gRPC::grpc++
                      PRIVATE visa::proto_convert)
set_target_properties(visa_audit_client PROPERTIES POSITION_INDEPENDENT_CODE ON)
visa_strict(visa_audit_client)

# visa::client: the command line's client side, nuScenes reading and crop extraction.
add_library(visa_client
  canonicalize_command.cc
  client_flags.cc
  gallery/gallery.cc
  inspect/stats_report.cc
  inspect/inspect_commands.cc
  demo/process.cc
  demo/demo_command.cc
  progress_command.cc
  submit_command.cc
  version_command.cc
)
add_library(visa::client ALIAS visa_client)
target_include_directories(visa_client PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(visa_client
  PUBLIC visa::core visa::cli visa::audit_client visa::proto gRPC::grpc++ Eigen3::Eigen ${OpenCV_LIBS} visa::extract
  PUBLIC visa::storage
  PRIVATE visa::server)
visa_strict(visa_client)

# The `visa` binary: every subcommand.
add_executable(visa main.cc)
target_link_libraries(visa PRIVATE visa::client visa::trainer_cli visa::storage_cli)
visa_strict(visa)

visa_test(NAME client_test SOURCES flags_test.cc regular_file_test.cc LIBS visa::cli visa::testing)
visa_test(NAME gallery_test SOURCES gallery/gallery_test.cc LIBS visa::client visa::testing)
visa_test(NAME demo_process_test SOURCES demo/process_test.cc LIBS visa::client)
