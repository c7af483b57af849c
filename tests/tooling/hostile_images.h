// Hostile crop images for the intake's tests, the fault campaign and the fuzz seeds: each is an
// attack that an image check must refuse cheaply (or, for the PNG, accept with bounded cost).
//
//   std::string bomb = EmptyScanBomb(4000);        // 4096x4096 SOF2, 4000 empty DC scans
//   std::string many = ManyScanJpeg(150);          // every scan well formed, 150 of them
//   std::string lie = JpegClaimingSize(PaintCropJpeg({}), 4096, 4096);
//
// Thread safety: pure functions.
#ifndef VISA_TESTS_TOOLING_HOSTILE_IMAGES_H_
#define VISA_TESTS_TOOLING_HOSTILE_IMAGES_H_

#include <cstdint>
#include <string>

namespace visa::testing {

// The scan bomb as it was found: SOI, DQT, SOF2 of side x side pixels and one component, a DC
// Huffman table, `scans` scan headers with no data between them, EOI (~10 bytes a scan).
// Without a scan limit and with libjpeg's warnings ignored, each scan walks every block.
std::string EmptyScanBomb(int scans, int side = 4096);

// A progressive JPEG of side x side (a multiple of 1024) grey pixels whose `scans` scans
// (2..883) all decode without a warning: a DC scan, then one-coefficient AC scans with
// successive approximation, each coded as end-of-band runs. The scan limit alone refuses it.
std::string ManyScanJpeg(int scans, int side = 4096);

// `jpeg` (a real one) with its frame header's size replaced: its data covers far fewer blocks.
std::string JpegClaimingSize(const std::string& jpeg, int width, int height);

// The first half of `jpeg`, then an end-of-image marker.
std::string HalfJpegWithEnd(const std::string& jpeg);

// `jpeg`'s segments up to its first scan header, `bytes` random bytes of scan data, then EOI.
std::string RandomScanJpeg(const std::string& jpeg, int bytes, uint64_t seed);

// A width x height PNG of 16-bit RGBA (a smooth gradient: it compresses a lot; zlib level 1,
// quick to write).
std::string Png16Rgba(int width, int height);

}  // namespace visa::testing

#endif  // VISA_TESTS_TOOLING_HOSTILE_IMAGES_H_
