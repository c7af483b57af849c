# visa::server: the gRPC audit service, the VLM client (libcurl), workers, retries, auth.
add_subdirectory(vlm)  # visa::vlm, the VLM client

add_library(visa_server
  curl_info.cc
)
add_library(visa::server ALIAS visa_server)
target_include_directories(visa_server PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(visa_server PUBLIC visa::core visa::storage visa::proto visa::vlm gRPC::grpc++
                      PRIVATE CURL::libcurl)
visa_strict(visa_server)

visa_test(NAME server_test SOURCES curl_info_test.cc LIBS visa::server)
