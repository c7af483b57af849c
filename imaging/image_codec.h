// OpenCV's image codecs (libopencv_imgcodecs) loaded only when a command first needs them:
// Debian's build links GDAL, GDCM, libheif and ~130 other libraries into it, whose loading
// and symbol binding took about 170 ms of CPU at every start of every `visa` command (three
// quarters of a `visa version`), whether or not it decodes anything. The functions have
// the meaning and arguments of cv::imdecode, cv::imencode and cv::imwrite; the library is
// opened (dlopen) at the first call, once per process.
//
//   cv::Mat img = imaging::Decode(bytes, cv::IMREAD_COLOR);   // empty Mat: not decodable
//   std::vector<uchar> jpg;
//   bool ok = imaging::Encode(".jpg", img, jpg, {cv::IMWRITE_JPEG_QUALITY, 90});
//
// Errors: as OpenCV's (an empty Mat, false; OpenCV's exceptions pass through); when the library
// cannot be loaded, the same, with LoadError() saying why. Thread safety: safe from any thread
// (the load happens once). Include <opencv2/imgcodecs.hpp> for the flag constants only: its
// functions are not linked into the binaries that use this.
#ifndef VISA_IMAGING_IMAGE_CODEC_H_
#define VISA_IMAGING_IMAGE_CODEC_H_

#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace visa::imaging {

cv::Mat Decode(cv::InputArray buf, int flags);
bool Encode(const std::string& ext, cv::InputArray img, std::vector<uchar>& buf,
            const std::vector<int>& params = {});
bool Write(const std::string& path, cv::InputArray img, const std::vector<int>& params = {});

// "" once the library is loaded (or before the first call); otherwise why it could not be.
std::string LoadError();

// The file dlopen opens (the imgcodecs library the build found, by its soname).
const char* LibraryName();

}  // namespace visa::imaging

#endif  // VISA_IMAGING_IMAGE_CODEC_H_
