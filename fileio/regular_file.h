// Reads a file named by input (a manifest's image_path, a dataset's camera image) with its cost
// bounded: only a regular file (a link is followed, so a link to /dev/zero, a FIFO or a
// directory is refused without reading), and at most max_bytes, checked from its size before
// reading and again while reading (a file that grows is refused, never read past the bound).
//
//   StatusOr<std::string> b = ReadRegularFile(path, 8 << 20);
//   StatusOr<std::string> pem = ReadFileToString(flag_value);   // no cap: the operator's file
//
// Errors: NOT_FOUND (no such file), INVALID_ARGUMENT naming the path and what it is ("not a
// regular file (a character device)", "20971520 bytes, over the limit of 8388608"), UNAVAILABLE
// for a read error. Thread safety: a function of its arguments.
#ifndef VISA_FILEIO_REGULAR_FILE_H_
#define VISA_FILEIO_REGULAR_FILE_H_

#include <cstdint>
#include <string>

#include "core/status.h"

namespace visa::fileio {

StatusOr<std::string> ReadRegularFile(const std::string& path, int64_t max_bytes);

// The whole content of a file the operator names by flag or config (a TLS key, a config file,
// an array to load, a crop of our own), read as an input stream reads it: no type check and no
// size cap (ReadRegularFile is for files named by input). NOT_FOUND naming the path when it
// cannot be opened; a read error ends the content (a directory reads as empty), as with
// std::ifstream. Callers that report their own message replace the status.
StatusOr<std::string> ReadFileToString(const std::string& path);

}  // namespace visa::fileio

#endif  // VISA_FILEIO_REGULAR_FILE_H_
