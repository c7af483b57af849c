# visa::server: the gRPC front end of the audit service over the engine (visa::audit): handlers
# and stream reactors, intake, auth, health, progress board; its options are visa::config's.
visa_library(NAME visa_server ALIAS server SOURCES
  audit_record_cache.cc
  audit_server.cc
  audit_service.cc
  auth.cc
  crop_intake.cc
  curl_info.cc
  grpc_edge.cc
  health_service.cc
  meta_service.cc
  progress_board.cc
  stream_slots.cc
  submit_reactor.cc
  ticker.cc
  version_info.cc
  PUBLIC visa::core visa::fileio visa::storage visa::proto visa::proto_convert visa::audit
         visa::config gRPC::grpc++
  PRIVATE gRPC::grpc++_reflection CURL::libcurl OpenCV::imgproc)
# version_info.cc: the project version and the commit, for `visa version` and MetaService/GetVersion.
target_compile_definitions(visa_server PRIVATE VISA_VERSION="${PROJECT_VERSION}")
target_include_directories(visa_server PRIVATE ${VISA_GEN_DIR})
add_dependencies(visa_server visa_git_revision)

visa_test(NAME server_test SOURCES curl_info_test.cc LIBS visa::server LABELS unit server)
# WatchProgress against a server in this process over loopback gRPC, its bank's SQL observed:
# one count query per tick for all watchers, none on the ticker's thread.
visa_test(NAME progress_watch_test SOURCES progress_watch_test.cc
  LIBS visa::server visa::testing visa::storage_testing LABELS unit server)
visa_test(NAME service_unit_test
  SOURCES audit_record_cache_test.cc auth_test.cc stream_slots_test.cc
  LIBS visa::server visa::testing visa::storage_testing
  LABELS unit server)
