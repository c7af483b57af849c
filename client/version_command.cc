#include "client/version_command.h"

#include <grpcpp/grpcpp.h>

#include <iostream>
#include <opencv2/core/version.hpp>
#include <sstream>

#include "client/flags.h"
#include "server/curl_info.h"
#include "storage/sqlite_info.h"
#include "visa_git_revision.h"  // generated at build time

#ifndef VISA_VERSION
#define VISA_VERSION "unknown"
#endif

namespace visa::cli {

std::string VersionText() {
  std::ostringstream o;
  o << "visa " << VISA_VERSION << " (git " << VISA_GIT_REVISION << ")\n"
    << "  gRPC    " << grpc::Version() << "\n"
    << "  SQLite  " << storage::SqliteVersion() << "\n"
    << "  OpenCV  " << CV_VERSION << "\n"
    << "  libcurl " << server::CurlVersion() << "\n";
  return o.str();
}

int RunVersion(const Args& args) {
  FlagSet flags("visa version", "Prints the version, the git revision and library versions.",
                "visa version");
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
  std::cout << VersionText();
  return 0;
}

}  // namespace visa::cli
