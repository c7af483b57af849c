// Facts about the libcurl the VLM client is built on.
#ifndef VISA_SERVER_CURL_INFO_H_
#define VISA_SERVER_CURL_INFO_H_

#include <string>

namespace visa::server {

// The version of the libcurl linked at run time, e.g. "7.88.1".
std::string CurlVersion();
// Whether that libcurl speaks HTTPS (needed for hosted endpoints).
bool CurlSupportsHttps();

}  // namespace visa::server

#endif  // VISA_SERVER_CURL_INFO_H_
