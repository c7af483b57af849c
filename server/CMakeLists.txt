# visa::server: the gRPC audit service: intake, queue workers over visa::vlm, auth, limits, health.
find_package(tomlplusplus CONFIG REQUIRED)
# libjpeg-turbo and libpng directly: the intake's image check needs their warnings and a scan
# limit, which OpenCV's imdecode hides.
find_package(JPEG REQUIRED)
find_package(PNG REQUIRED)
visa_library(NAME visa_server ALIAS server SOURCES
  audit_pipeline.cc
  audit_record_cache.cc
  audit_server.cc
  audit_service.cc
  audit_worker.cc
  audit_worker_writes.cc
  bank_lock.cc
  auth.cc
  crop_intake.cc
  crop_resize.cc
  curl_info.cc
  grpc_edge.cc
  health_service.cc
  image_check.cc
  limits.cc
  log.cc
  manifest_enqueuer.cc
  meta_service.cc
  progress_board.cc
  serve_config.cc
  stream_slots.cc
  submit_reactor.cc
  task_pool.cc
  ticker.cc
  version_info.cc
  PUBLIC visa::core visa::fileio visa::storage visa::proto visa::proto_convert visa::vlm
         gRPC::grpc++
  PRIVATE gRPC::grpc++_reflection CURL::libcurl visa::imaging OpenCV::imgproc
          tomlplusplus::tomlplusplus JPEG::JPEG PNG::PNG)
# version_info.cc: the project version and the commit, for `visa version` and MetaService/GetVersion.
target_compile_definitions(visa_server PRIVATE VISA_VERSION="${PROJECT_VERSION}")
target_include_directories(visa_server PRIVATE ${VISA_GEN_DIR})
add_dependencies(visa_server visa_git_revision)

visa_test(NAME server_test SOURCES curl_info_test.cc LIBS visa::server LABELS unit server)
visa_test(NAME audit_pipeline_test SOURCES audit_pipeline_test.cc manifest_enqueuer_test.cc
  LIBS visa::server visa::testing visa::sim visa::storage_testing LABELS unit server)
# WatchProgress against a server in this process over loopback gRPC, its bank's SQL observed:
# one count query per tick for all watchers, none on the ticker's thread.
visa_test(NAME progress_watch_test SOURCES progress_watch_test.cc
  LIBS visa::server visa::testing visa::storage_testing LABELS unit server)
visa_test(NAME service_unit_test
  SOURCES audit_record_cache_test.cc auth_test.cc limits_test.cc log_test.cc
          serve_config_test.cc stream_slots_test.cc
          image_check_test.cc task_pool_test.cc crop_resize_test.cc
  LIBS visa::server visa::testing visa::sim visa::storage_testing OpenCV::imgcodecs
  LABELS unit server)
