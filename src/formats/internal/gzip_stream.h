// std::streambuf adapters over zlib's gzFile, so that the text formats read and write
// gzip with the same line code as plain files. Private to rackdet_io.
//
// Contract: one buffer per stream, not thread-safe (like any streambuf). A read error or a
// truncated gzip member is not silently taken for the end of the file: underflow() returns
// eof and error() then holds zlib's message, which the parser turns into a FormatError.
#pragma once

#include <cstddef>
#include <istream>
#include <memory>
#include <streambuf>
#include <string>
#include <vector>

namespace rackdet::internal {

/// True when the file starts with the gzip magic bytes 0x1f 0x8b. False for a file shorter
/// than two bytes; throws std::runtime_error if it cannot be opened.
bool IsGzipFile(const std::string& path);

/// Reads a gzip file (gzread also passes a plain file through unchanged).
class GzipReadBuf : public std::streambuf {
 public:
  /// Throws std::runtime_error naming the path if the file cannot be opened.
  explicit GzipReadBuf(const std::string& path, std::size_t buffer_size = 1 << 16);
  ~GzipReadBuf() override;
  GzipReadBuf(const GzipReadBuf&) = delete;
  GzipReadBuf& operator=(const GzipReadBuf&) = delete;

  /// Empty, or what went wrong (e.g. "unexpected end of file" for a truncated stream).
  const std::string& error() const { return error_; }

 protected:
  int_type underflow() override;

 private:
  void* file_ = nullptr;  // gzFile, kept opaque so that zlib.h stays out of this header
  std::vector<char> buffer_;
  std::string error_;
};

/// Writes a gzip file; Close() reports a write error, the destructor closes silently.
class GzipWriteBuf : public std::streambuf {
 public:
  /// `level` 1 (fast) .. 9 (small). Throws std::runtime_error if the file cannot be created.
  explicit GzipWriteBuf(const std::string& path, int level = 1, std::size_t buffer_size = 1 << 16);
  ~GzipWriteBuf() override;
  GzipWriteBuf(const GzipWriteBuf&) = delete;
  GzipWriteBuf& operator=(const GzipWriteBuf&) = delete;

  /// Flushes and closes; false (with error()) if anything could not be written.
  bool Close();
  const std::string& error() const { return error_; }

 protected:
  int_type overflow(int_type ch) override;
  int sync() override;

 private:
  bool FlushBuffer();

  void* file_ = nullptr;  // gzFile
  std::vector<char> buffer_;
  std::string error_;
};

/// An istream that owns its GzipReadBuf.
class GzipInputStream : public std::istream {
 public:
  explicit GzipInputStream(const std::string& path)
      : std::istream(nullptr), buf_(std::make_unique<GzipReadBuf>(path)) {
    rdbuf(buf_.get());
  }
  const std::string& error() const { return buf_->error(); }

 private:
  std::unique_ptr<GzipReadBuf> buf_;
};

}  // namespace rackdet::internal
