#include "server/curl_info.h"

#include <curl/curl.h>

#include <cstring>

namespace visa::server {

std::string CurlVersion() { return curl_version_info(CURLVERSION_NOW)->version; }

bool CurlSupportsHttps() {
  const curl_version_info_data* info = curl_version_info(CURLVERSION_NOW);
  for (const char* const* p = info->protocols; *p != nullptr; ++p) {
    if (std::strcmp(*p, "https") == 0) return true;
  }
  return false;
}

}  // namespace visa::server
