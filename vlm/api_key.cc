#include "vlm/api_key.h"

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>

namespace visa::vlm {
namespace {

std::string Trim(std::string s) {
  const char* ws = " \t\r\n";
  size_t b = s.find_first_not_of(ws);
  if (b == std::string::npos) return "";
  size_t e = s.find_last_not_of(ws);
  return s.substr(b, e - b + 1);
}

Status CheckKey(const std::string& key, const std::string& source) {
  if (key.empty()) return Status::InvalidArgument("API key " + source + " is empty");
  for (char c : key) {
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) {
      return Status::InvalidArgument("API key " + source + " holds a control character");
    }
  }
  return Status::Ok();
}

}  // namespace

StatusOr<std::string> LoadApiKey(const std::string& env_name, const std::string& file_path) {
  if (!env_name.empty() && !file_path.empty()) {
    return Status::InvalidArgument(
        "API key: give an environment variable or a file, not both (variable " + env_name +
        ", file " + file_path + ")");
  }
  if (!env_name.empty()) {
    const char* v = std::getenv(env_name.c_str());
    if (v == nullptr) {
      return Status::InvalidArgument("API key environment variable " + env_name + " is not set");
    }
    std::string key = Trim(v);
    VISA_RETURN_IF_ERROR(CheckKey(key, "environment variable " + env_name));
    return key;
  }
  if (!file_path.empty()) {
    std::ifstream in(file_path);
    if (!in) {
      return Status::InvalidArgument("API key file " + file_path +
                                     " cannot be read: " + std::strerror(errno));
    }
    std::string line;
    std::getline(in, line);
    std::string key = Trim(line);
    VISA_RETURN_IF_ERROR(CheckKey(key, "file " + file_path));
    return key;
  }
  return std::string();
}

std::string RedactUrl(const std::string& url) {
  size_t scheme = url.find("://");
  size_t start = scheme == std::string::npos ? 0 : scheme + 3;
  size_t end = url.find_first_of("/?#", start);
  if (end == std::string::npos) end = url.size();
  size_t at = url.rfind('@', end);
  if (at == std::string::npos || at < start) return url;
  return url.substr(0, start) + url.substr(at + 1);
}

}  // namespace visa::vlm
