# The generated protobuf and gRPC code, in one library that server, client, trainer and tests link.
# Add a .proto file to VISA_PROTOS to have it compiled.
set(VISA_PROTOS
  visa/v1/version.proto
  visa/v1/audit_service.proto
  grpc/health/v1/health.proto
)

set(gen_dir ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${gen_dir})
get_target_property(grpc_cpp_plugin gRPC::grpc_cpp_plugin LOCATION)

set(gen_srcs)
foreach(proto ${VISA_PROTOS})
  string(REGEX REPLACE "\\.proto$" "" stem ${proto})
  set(outs ${gen_dir}/${stem}.pb.cc ${gen_dir}/${stem}.pb.h
           ${gen_dir}/${stem}.grpc.pb.cc ${gen_dir}/${stem}.grpc.pb.h)
  add_custom_command(
    OUTPUT ${outs}
    COMMAND protobuf::protoc
      --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
      --cpp_out=${gen_dir} --grpc_out=${gen_dir}
      --plugin=protoc-gen-grpc=${grpc_cpp_plugin}
      ${CMAKE_CURRENT_SOURCE_DIR}/${proto}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${proto} protobuf::protoc
    COMMENT "protoc ${proto}")
  list(APPEND gen_srcs ${outs})
endforeach()

add_library(visa_proto ${gen_srcs})
add_library(visa::proto ALIAS visa_proto)
# Generated code: no -Werror, and a system include for its users, so that warnings about the
# generated headers (clang's -Woverloaded-virtual on WithRawCallbackMethod_*, which the audit
# service uses) are not reported as ours.
target_include_directories(visa_proto SYSTEM PUBLIC ${gen_dir})
target_link_libraries(visa_proto PUBLIC protobuf::libprotobuf gRPC::grpc++ PRIVATE visa_build_flags)

visa_test(NAME proto_test SOURCES proto_test.cc LIBS visa::proto)
