#include "imaging/image_codec.h"

#include <dlfcn.h>

#include <mutex>

namespace visa::imaging {
namespace {

// The functions' own types (OpenCV 4: cv::String is std::string), resolved by their mangled
// names; image_codec_test checks each against the linked library's own address.
using DecodeFn = cv::Mat (*)(cv::InputArray, int);
using EncodeFn = bool (*)(const std::string&, cv::InputArray, std::vector<uchar>&,
                          const std::vector<int>&);
using WriteFn = bool (*)(const std::string&, cv::InputArray, const std::vector<int>&);

struct Codecs {
  DecodeFn decode = nullptr;
  EncodeFn encode = nullptr;
  WriteFn write = nullptr;
  std::string error;
};

const Codecs& Load() {
  static const Codecs* codecs = [] {
    auto* c = new Codecs;
    void* lib = dlopen(LibraryName(), RTLD_NOW | RTLD_LOCAL);
    if (lib == nullptr) {
      c->error = std::string("cannot load OpenCV's image codecs: ") + dlerror();
      return c;
    }
    c->decode = reinterpret_cast<DecodeFn>(dlsym(lib, "_ZN2cv8imdecodeERKNS_11_InputArrayEi"));
    c->encode = reinterpret_cast<EncodeFn>(
        dlsym(lib,
              "_ZN2cv8imencodeERKNSt7__cxx1112basic_stringIcSt11char_traitsIcESaIcEEERKNS_11_"
              "InputArrayERSt6vectorIhSaIhEERKSB_IiSaIiEE"));
    c->write = reinterpret_cast<WriteFn>(
        dlsym(lib,
              "_ZN2cv7imwriteERKNSt7__cxx1112basic_stringIcSt11char_traitsIcESaIcEEERKNS_11_"
              "InputArrayERKSt6vectorIiSaIiEE"));
    if (c->decode == nullptr || c->encode == nullptr || c->write == nullptr) {
      c->error = std::string(LibraryName()) + " lacks cv::imdecode, imencode or imwrite";
      c->decode = nullptr;
      c->encode = nullptr;
      c->write = nullptr;
    }
    return c;  // never freed: the library stays loaded for the process's life
  }();
  return *codecs;
}

}  // namespace

const char* LibraryName() { return VISA_IMGCODECS_SONAME; }

cv::Mat Decode(cv::InputArray buf, int flags) {
  const Codecs& c = Load();
  return c.decode ? c.decode(buf, flags) : cv::Mat();
}

bool Encode(const std::string& ext, cv::InputArray img, std::vector<uchar>& buf,
            const std::vector<int>& params) {
  const Codecs& c = Load();
  return c.encode ? c.encode(ext, img, buf, params) : false;
}

bool Write(const std::string& path, cv::InputArray img, const std::vector<int>& params) {
  const Codecs& c = Load();
  return c.write ? c.write(path, img, params) : false;
}

std::string LoadError() {
  // Only once a call has loaded (or failed to load) the library.
  return Load().error;
}

}  // namespace visa::imaging
