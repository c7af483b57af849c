#include "audit/image_check.h"

// clang-format off
#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <jpeglib.h>
#include <png.h>
// clang-format on

#include <string>

namespace visa::audit {
namespace {

std::string Size(int64_t w, int64_t h) { return std::to_string(w) + "x" + std::to_string(h); }

// ---- JPEG. libjpeg reports errors through callbacks that must not return: they longjmp back
// to CheckJpegDecodes, past libjpeg's C frames only. No C++ object lives across the setjmp.

struct JpegCheck {
  jpeg_error_mgr err;
  jpeg_progress_mgr progress;
  std::jmp_buf jump;
  char message[JMSG_LENGTH_MAX + 160];
  int64_t max_scans;
};

JpegCheck* CheckOf(j_common_ptr c) { return static_cast<JpegCheck*>(c->client_data); }

[[noreturn]] void JpegFail(j_common_ptr c) {
  JpegCheck* k = CheckOf(c);
  char text[JMSG_LENGTH_MAX];
  (*c->err->format_message)(c, text);
  std::snprintf(k->message, sizeof k->message, "JPEG does not decode cleanly: %s", text);
  std::longjmp(k->jump, 1);
}

// msg_level -1 is a warning (corrupt or missing data that libjpeg would paper over): an error
// here. Levels >= 0 are trace messages.
void JpegMessage(j_common_ptr c, int msg_level) {
  if (msg_level < 0) JpegFail(c);
}

void JpegSilent(j_common_ptr) {}

// Called by libjpeg at least once per iMCU row while it reads the scans.
void JpegProgress(j_common_ptr c) {
  if (!c->is_decompressor) return;
  JpegCheck* k = CheckOf(c);
  const int scan = reinterpret_cast<j_decompress_ptr>(c)->input_scan_number;
  if (scan > k->max_scans) {
    std::snprintf(k->message, sizeof k->message,
                  "JPEG has more than %lld scans, the limit (limits.max_jpeg_scans); a "
                  "progressive JPEG needs about 10",
                  static_cast<long long>(k->max_scans));
    std::longjmp(k->jump, 1);
  }
}

// ---- PNG: the same pattern with libpng's callbacks.

struct PngCheck {
  std::jmp_buf jump;
  char message[256];
  const unsigned char* data;
  size_t size;
  size_t pos;
};

[[noreturn]] void PngFail(png_structp p, png_const_charp msg) {
  auto* k = static_cast<PngCheck*>(png_get_error_ptr(p));
  std::snprintf(k->message, sizeof k->message, "PNG does not decode: %s", msg);
  std::longjmp(k->jump, 1);
}

void PngWarning(png_structp, png_const_charp) {}

void PngRead(png_structp p, png_bytep out, size_t n) {
  auto* k = static_cast<PngCheck*>(png_get_io_ptr(p));
  if (n > k->size - k->pos) png_error(p, "the file ends before IEND (truncated)");
  std::memcpy(out, k->data + k->pos, n);
  k->pos += n;
}

}  // namespace

Status CheckJpegDecodes(std::string_view bytes, int64_t max_scans, int64_t width, int64_t height) {
  JpegCheck k{};
  k.max_scans = max_scans;
  jpeg_decompress_struct cinfo;
  std::memset(&cinfo, 0, sizeof cinfo);  // jpeg_destroy is a no-op until created
  cinfo.err = jpeg_std_error(&k.err);
  k.err.error_exit = JpegFail;
  k.err.emit_message = JpegMessage;
  k.err.output_message = JpegSilent;
  if (setjmp(k.jump) != 0) {
    jpeg_destroy_decompress(&cinfo);
    return Status::InvalidArgument(k.message);
  }
  jpeg_create_decompress(&cinfo);
  cinfo.client_data = &k;
  k.progress.progress_monitor = JpegProgress;
  cinfo.progress = &k.progress;
  jpeg_mem_src(&cinfo, reinterpret_cast<const unsigned char*>(bytes.data()),
               static_cast<unsigned long>(bytes.size()));
  jpeg_read_header(&cinfo, TRUE);
  if (cinfo.image_width != width || cinfo.image_height != height) {
    std::snprintf(k.message, sizeof k.message, "JPEG: libjpeg reads %ux%u, the header walk %s",
                  cinfo.image_width, cinfo.image_height, Size(width, height).c_str());
    std::longjmp(k.jump, 1);
  }
  cinfo.scale_num = 1;
  cinfo.scale_denom = 8;
  if (cinfo.jpeg_color_space == JCS_YCbCr || cinfo.jpeg_color_space == JCS_GRAYSCALE) {
    cinfo.out_color_space = JCS_GRAYSCALE;
  }
  cinfo.dct_method = JDCT_IFAST;
  cinfo.do_fancy_upsampling = FALSE;
  jpeg_start_decompress(&cinfo);
  JSAMPARRAY row = (*cinfo.mem->alloc_sarray)(reinterpret_cast<j_common_ptr>(&cinfo), JPOOL_IMAGE,
                                              cinfo.output_width * cinfo.output_components, 1);
  while (cinfo.output_scanline < cinfo.output_height) jpeg_read_scanlines(&cinfo, row, 1);
  jpeg_finish_decompress(&cinfo);  // reads on to EOI: data missing there is a warning too
  jpeg_destroy_decompress(&cinfo);
  return Status::Ok();
}

Status CheckPngDecodes(std::string_view bytes, int64_t width, int64_t height) {
  PngCheck k{};
  k.data = reinterpret_cast<const unsigned char*>(bytes.data());
  k.size = bytes.size();
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &k, PngFail, PngWarning);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (png == nullptr || info == nullptr) {
    png_destroy_read_struct(&png, &info, nullptr);
    return Status::ResourceExhausted("PNG: no memory for a decoder");
  }
  if (setjmp(k.jump) != 0) {
    png_destroy_read_struct(&png, &info, nullptr);
    return Status::InvalidArgument(k.message);
  }
  png_set_read_fn(png, &k, PngRead);
  png_set_user_limits(png, 65535, 65535);
  png_set_chunk_cache_max(png, 128);
  png_set_chunk_malloc_max(png, 8 << 20);
  png_read_info(png, info);
  if (png_get_image_width(png, info) != width || png_get_image_height(png, info) != height) {
    png_error(png, "IHDR changed between reads");
  }
  const int passes = png_set_interlace_handling(png);
  png_read_update_info(png, info);
  // No row buffer of ours: libpng still inflates and unfilters each row into its own.
  for (int pass = 0; pass < passes; ++pass) {
    for (int64_t y = 0; y < height; ++y) png_read_row(png, nullptr, nullptr);
  }
  png_read_end(png, nullptr);
  png_destroy_read_struct(&png, &info, nullptr);
  return Status::Ok();
}

}  // namespace visa::audit
