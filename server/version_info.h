// What this build is made of: the project version, the commit it was built from and the versions
// of the libraries it links. `visa version` prints it; visa.v1.MetaService/GetVersion returns it.
//
// Thread safety: safe from any thread (reads constants and the libraries' version calls).
#ifndef VISA_SERVER_VERSION_INFO_H_
#define VISA_SERVER_VERSION_INFO_H_

#include <string>

#include "visa/v1/version.pb.h"

namespace visa::server {

// Every field of VersionInfo, none empty (a build outside git says "unknown").
v1::VersionInfo BuildVersionInfo();

// The text `visa version` prints: one line for the build, one per library.
std::string VersionText(const v1::VersionInfo& v);

}  // namespace visa::server

#endif  // VISA_SERVER_VERSION_INFO_H_
