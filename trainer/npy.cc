#include "trainer/npy.h"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <fstream>

#include "fileio/regular_file.h"

namespace visa::trainer {
namespace {

// The value text of `key` in the header dictionary, up to the next top-level comma or brace.
bool FindValue(std::string_view header, std::string_view key, std::string_view* out) {
  for (char quote : {'\'', '"'}) {
    std::string pat = std::string(1, quote) + std::string(key) + std::string(1, quote);
    size_t at = header.find(pat);
    if (at == std::string_view::npos) continue;
    size_t colon = header.find(':', at + pat.size());
    if (colon == std::string_view::npos) return false;
    size_t begin = colon + 1;
    while (begin < header.size() && header[begin] == ' ') ++begin;
    int depth = 0;
    size_t end = begin;
    for (; end < header.size(); ++end) {
      char c = header[end];
      if (c == '(' || c == '[') ++depth;
      if (c == ')' || c == ']') --depth;
      if (depth == 0 && (c == ',' || c == '}')) break;
      if (depth < 0) break;
    }
    *out = header.substr(begin, end - begin);
    return true;
  }
  return false;
}

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\'' || s.front() == '"')) {
    s.remove_prefix(1);
  }
  while (!s.empty() && (s.back() == ' ' || s.back() == '\'' || s.back() == '"')) s.remove_suffix(1);
  return s;
}

Status ParseShape(std::string_view v, std::vector<int64_t>* shape) {
  v = Trim(v);
  if (v.size() < 2 || v.front() != '(' || v.back() != ')') {
    return Status::InvalidArgument("npy: shape is not a tuple: " + std::string(v));
  }
  v = v.substr(1, v.size() - 2);
  while (!v.empty()) {
    while (!v.empty() && (v.front() == ' ' || v.front() == ',')) v.remove_prefix(1);
    if (v.empty()) break;
    int64_t n = 0;
    size_t k = 0;
    while (k < v.size() && v[k] >= '0' && v[k] <= '9') {
      n = n * 10 + (v[k] - '0');
      if (n > (int64_t{1} << 40)) return Status::InvalidArgument("npy: dimension too large");
      ++k;
    }
    if (k == 0) return Status::InvalidArgument("npy: bad shape entry: " + std::string(v));
    shape->push_back(n);
    v.remove_prefix(k);
  }
  return Status::Ok();
}

}  // namespace

int64_t NpyArray::size() const {
  // ParseNpy bounds the product by the data's size, except that a zero dimension makes any
  // others legal: (2^40, 2^40, 0) is empty, and multiplying in order would overflow first.
  if (std::find(shape.begin(), shape.end(), 0) != shape.end()) return 0;
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

int64_t NpyArray::IntAt(int64_t i) const {
  const uint8_t* p = data.data() + i * item_size;
  uint64_t u = 0;
  for (int b = 0; b < item_size; ++b) u |= static_cast<uint64_t>(p[b]) << (8 * b);
  if (is_signed && item_size < 8 && (u >> (8 * item_size - 1)) & 1) {
    u |= ~uint64_t{0} << (8 * item_size);
  }
  return static_cast<int64_t>(u);
}

StatusOr<NpyArray> ParseNpy(std::string_view bytes) {
  if (bytes.size() < 10 || bytes.substr(0, 6) != "\x93NUMPY") {
    return Status::InvalidArgument("npy: not a .npy file (bad magic)");
  }
  const int major = static_cast<uint8_t>(bytes[6]);
  size_t header_len = 0, offset = 0;
  if (major == 1) {
    header_len = static_cast<uint8_t>(bytes[8]) | (static_cast<uint8_t>(bytes[9]) << 8);
    offset = 10;
  } else if (major == 2 || major == 3) {
    if (bytes.size() < 12) return Status::InvalidArgument("npy: truncated header");
    for (int b = 0; b < 4; ++b)
      header_len |= static_cast<size_t>(static_cast<uint8_t>(bytes[8 + b])) << (8 * b);
    offset = 12;
  } else {
    return Status::InvalidArgument("npy: unsupported format version " + std::to_string(major));
  }
  if (header_len > bytes.size() - offset) return Status::InvalidArgument("npy: truncated header");
  std::string_view header = bytes.substr(offset, header_len);
  NpyArray a;
  std::string_view v;
  if (!FindValue(header, "descr", &v)) return Status::InvalidArgument("npy: header has no descr");
  a.descr = std::string(Trim(v));
  if (!FindValue(header, "fortran_order", &v)) {
    return Status::InvalidArgument("npy: header has no fortran_order");
  }
  a.fortran_order = Trim(v) == "True";
  if (!FindValue(header, "shape", &v)) return Status::InvalidArgument("npy: header has no shape");
  VISA_RETURN_IF_ERROR(ParseShape(v, &a.shape));

  const std::string& d = a.descr;
  if (d.size() != 3 || (d[0] != '<' && d[0] != '|' && d[0] != '=') ||
      (d[1] != 'u' && d[1] != 'i' && d[1] != 'b') || d[2] < '1' || d[2] > '8') {
    return Status::InvalidArgument("npy: unsupported dtype '" + d + "' (integers or bool only)");
  }
  a.item_size = d[2] - '0';
  if (a.item_size != 1 && a.item_size != 2 && a.item_size != 4 && a.item_size != 8) {
    return Status::InvalidArgument("npy: unsupported dtype '" + d + "'");
  }
  if (d[1] == 'b' && a.item_size != 1) return Status::InvalidArgument("npy: bad bool dtype " + d);
  a.is_signed = d[1] == 'i';
  const size_t data_begin = offset + header_len;
  // The element count, refused before it can overflow (a header may claim any shape).
  const size_t available = bytes.size() - data_begin;
  uint64_t count = 1;
  for (int64_t d : a.shape) {
    if (d != 0 && count > available / static_cast<uint64_t>(d)) count = available + 1;
    count *= static_cast<uint64_t>(d);
  }
  if (count > available) {
    return Status::InvalidArgument("npy: data truncated: " + std::to_string(available) +
                                   " bytes for more elements than that");
  }
  const size_t need = static_cast<size_t>(count) * a.item_size;
  if (available < need) {
    return Status::InvalidArgument(
        "npy: data truncated: " + std::to_string(bytes.size() - data_begin) + " bytes for " +
        std::to_string(need));
  }
  a.data.assign(bytes.begin() + data_begin, bytes.begin() + data_begin + need);
  return a;
}

std::string EncodeNpy(std::string_view descr, const std::vector<int64_t>& shape,
                      std::string_view data) {
  std::string dims;
  for (size_t i = 0; i < shape.size(); ++i) dims += (i ? ", " : "") + std::to_string(shape[i]);
  if (shape.size() == 1) dims += ",";  // a one-element tuple: "(5,)"
  std::string header =
      "{'descr': '" + std::string(descr) + "', 'fortran_order': False, 'shape': (" + dims + "), }";
  size_t total = 10 + header.size() + 1;
  header.append((64 - total % 64) % 64, ' ');
  header += '\n';
  std::string out = "\x93NUMPY";
  out += '\x01';
  out += '\x00';
  out += static_cast<char>(header.size() & 0xff);
  out += static_cast<char>(header.size() >> 8);
  out += header;
  out += data;
  return out;
}

Status WriteNpyFile(const std::string& path, std::string_view descr,
                    const std::vector<int64_t>& shape, std::string_view data) {
  std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return Status::Unavailable(path + ": cannot create");
    std::string bytes = EncodeNpy(descr, shape, data);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    if (!out) return Status::Unavailable(path + ": write failed");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    return Status::Unavailable(path + ": cannot rename the temporary file");
  }
  return Status::Ok();
}

StatusOr<NpyArray> ReadNpyFile(const std::string& path) {
  StatusOr<std::string> bytes = fileio::ReadFileToString(path);
  if (!bytes.ok()) return Status::NotFound(path + ": cannot open");
  StatusOr<NpyArray> a = ParseNpy(*bytes);
  if (!a.ok()) return a.status().WithContext(path);
  return a;
}

}  // namespace visa::trainer
