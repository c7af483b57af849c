# visa::server: the gRPC audit service, the VLM client (libcurl), workers, retries, auth.
add_subdirectory(vlm)  # visa::vlm, the VLM client

# visa::proto_convert: core records <-> visa.v1 messages (core + proto only), shared by the
# server and the small C++ client library. Position independent: the Python extension links it.
add_library(visa_proto_convert proto_convert.cc audit_view.cc)
add_library(visa::proto_convert ALIAS visa_proto_convert)
target_include_directories(visa_proto_convert PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(visa_proto_convert PUBLIC visa::core visa::proto)
set_target_properties(visa_proto_convert PROPERTIES POSITION_INDEPENDENT_CODE ON)
visa_strict(visa_proto_convert)

find_package(tomlplusplus CONFIG REQUIRED)
# libjpeg-turbo and libpng directly: the intake's image check needs their warnings and a scan
# limit, which OpenCV's imdecode hides.
find_package(JPEG REQUIRED)
find_package(PNG REQUIRED)
add_library(visa_server
  audit_record_cache.cc
  audit_server.cc
  audit_service.cc
  audit_command.cc
  audit_worker.cc
  bank_lock.cc
  auth.cc
  crop_intake.cc
  crop_resize.cc
  curl_info.cc
  grpc_edge.cc
  image_check.cc
  limits.cc
  log.cc
  meta_service.cc
  serve_command.cc
  serve_config.cc
  task_pool.cc
  ticker.cc
  version_info.cc
)
add_library(visa::server ALIAS visa_server)
target_include_directories(visa_server PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(visa_server PUBLIC visa::core visa::storage visa::proto visa::proto_convert
                      visa::vlm gRPC::grpc++
                      visa::cli
                      PRIVATE gRPC::grpc++_reflection CURL::libcurl OpenCV::imgcodecs OpenCV::imgproc tomlplusplus::tomlplusplus
                              JPEG::JPEG PNG::PNG)
# version_info.cc: the project version and the commit, for `visa version` and Meta/GetVersion.
target_compile_definitions(visa_server PRIVATE VISA_VERSION="${PROJECT_VERSION}")
target_include_directories(visa_server PRIVATE ${VISA_GEN_DIR})
add_dependencies(visa_server visa_git_revision)
visa_strict(visa_server)

visa_test(NAME server_test SOURCES curl_info_test.cc LIBS visa::server LABELS unit server)
visa_test(NAME service_unit_test
  SOURCES audit_record_cache_test.cc auth_test.cc limits_test.cc log_test.cc
          proto_convert_test.cc serve_config_test.cc audit_view_test.cc
          image_check_test.cc task_pool_test.cc crop_resize_test.cc
  LIBS visa::server visa::testing visa::vlm_sim visa::storage_testing OpenCV::imgcodecs
  LABELS unit server)
