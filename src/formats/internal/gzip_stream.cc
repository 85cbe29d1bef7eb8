#include "formats/internal/gzip_stream.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>

#include <zlib.h>

namespace rackdet::internal {
namespace {

gzFile AsGz(void* f) { return static_cast<gzFile>(f); }

std::string GzErrorText(void* f) {
  int code = Z_OK;
  const char* msg = gzerror(AsGz(f), &code);
  if (code == Z_ERRNO) return std::strerror(errno);
  return msg != nullptr ? msg : "zlib error";
}

}  // namespace

bool IsGzipFile(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (f == nullptr) throw std::runtime_error(path + ": cannot open: " + std::strerror(errno));
  unsigned char magic[2] = {0, 0};
  const std::size_t n = std::fread(magic, 1, 2, f);
  std::fclose(f);
  return n == 2 && magic[0] == 0x1f && magic[1] == 0x8b;
}

GzipReadBuf::GzipReadBuf(const std::string& path, std::size_t buffer_size)
    : buffer_(buffer_size) {
  file_ = gzopen(path.c_str(), "rb");
  if (file_ == nullptr) throw std::runtime_error(path + ": cannot open: " + std::strerror(errno));
  // zlib's own input buffer (default 8 KiB) is the read size from the disk.
  gzbuffer(AsGz(file_), 1u << 16);
  setg(buffer_.data(), buffer_.data(), buffer_.data());
}

GzipReadBuf::~GzipReadBuf() {
  if (file_ != nullptr) gzclose(AsGz(file_));
}

GzipReadBuf::int_type GzipReadBuf::underflow() {
  if (gptr() < egptr()) return traits_type::to_int_type(*gptr());
  if (file_ == nullptr || !error_.empty()) return traits_type::eof();
  const int n = gzread(AsGz(file_), buffer_.data(), static_cast<unsigned>(buffer_.size()));
  if (n < 0) {
    error_ = GzErrorText(file_);
    return traits_type::eof();
  }
  if (n == 0) {
    // gzread reports a truncated member as a clean end with the error kept in gzerror.
    int code = Z_OK;
    gzerror(AsGz(file_), &code);
    if (code != Z_OK && code != Z_STREAM_END) error_ = GzErrorText(file_);
    return traits_type::eof();
  }
  setg(buffer_.data(), buffer_.data(), buffer_.data() + n);
  return traits_type::to_int_type(*gptr());
}

GzipWriteBuf::GzipWriteBuf(const std::string& path, int level, std::size_t buffer_size)
    : buffer_(buffer_size) {
  char mode[4] = {'w', 'b', static_cast<char>('0' + (level < 1 ? 1 : level > 9 ? 9 : level)), 0};
  file_ = gzopen(path.c_str(), mode);
  if (file_ == nullptr) throw std::runtime_error(path + ": cannot create: " + std::strerror(errno));
  setp(buffer_.data(), buffer_.data() + buffer_.size());
}

GzipWriteBuf::~GzipWriteBuf() { Close(); }

bool GzipWriteBuf::FlushBuffer() {
  const std::ptrdiff_t n = pptr() - pbase();
  if (n > 0 && file_ != nullptr && error_.empty()) {
    if (gzwrite(AsGz(file_), pbase(), static_cast<unsigned>(n)) != static_cast<int>(n)) {
      error_ = GzErrorText(file_);
    }
  }
  setp(buffer_.data(), buffer_.data() + buffer_.size());
  return error_.empty();
}

GzipWriteBuf::int_type GzipWriteBuf::overflow(int_type ch) {
  if (!FlushBuffer()) return traits_type::eof();
  if (!traits_type::eq_int_type(ch, traits_type::eof())) {
    *pptr() = traits_type::to_char_type(ch);
    pbump(1);
  }
  return traits_type::not_eof(ch);
}

int GzipWriteBuf::sync() { return FlushBuffer() ? 0 : -1; }

bool GzipWriteBuf::Close() {
  if (file_ == nullptr) return error_.empty();
  FlushBuffer();
  const int rc = gzclose(AsGz(file_));
  file_ = nullptr;
  if (rc != Z_OK && error_.empty()) error_ = "gzclose failed (" + std::to_string(rc) + ")";
  return error_.empty();
}

}  // namespace rackdet::internal
