#include "server/version_info.h"

#include <grpcpp/grpcpp.h>

#include <opencv2/core/version.hpp>
#include <sstream>

#include "server/curl_info.h"
#include "storage/sqlite_info.h"
#include "visa_git_revision.h"  // generated at build time (cmake/GitRevision.cmake)

#ifndef VISA_VERSION
#define VISA_VERSION "unknown"
#endif

namespace visa::server {

v1::VersionInfo BuildVersionInfo() {
  v1::VersionInfo v;
  v.set_version(VISA_VERSION);
  v.set_git_revision(VISA_GIT_REVISION);
  v.set_grpc_version(grpc::Version());
  v.set_sqlite_version(storage::SqliteVersion());
  v.set_opencv_version(CV_VERSION);
  v.set_curl_version(CurlVersion());
  return v;
}

std::string VersionText(const v1::VersionInfo& v) {
  std::ostringstream o;
  o << "visa " << v.version() << " (git " << v.git_revision() << ")\n"
    << "  gRPC    " << v.grpc_version() << "\n"
    << "  SQLite  " << v.sqlite_version() << "\n"
    << "  OpenCV  " << v.opencv_version() << "\n"
    << "  libcurl " << v.curl_version() << "\n";
  return o.str();
}

}  // namespace visa::server
