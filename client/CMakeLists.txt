# visa::client: the C++ client of the audit service (client/audit_client.h), on proto and gRPC
# only, so that the trainer's gRPC fetcher and the Python extension link it without the command
# line. Position independent: the extension is a shared object.
visa_library(NAME visa_client ALIAS client SOURCES audit_client.cc
  PUBLIC visa::core visa::proto gRPC::grpc++
  PRIVATE visa::proto_convert visa::fileio)
set_target_properties(visa_client PROPERTIES POSITION_INDEPENDENT_CODE ON)
