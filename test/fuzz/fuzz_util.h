// Helpers shared by the libFuzzer targets (test/fuzz/*_fuzz.cc); never linked into rackdet.
//
// A reader that only takes a path gets the fuzz input through a memory-backed file
// (memfd_create), opened by the reader as /proc/self/fd/N: no disk writes, nothing left
// behind, and every iteration starts from a fresh file.
#pragma once

#include <sys/mman.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstdio>
#include <string>
#include <string_view>

namespace rackdet::fuzz {

/// The fuzz input as a file; closed (and freed) by the destructor.
class MemFile {
 public:
  MemFile(const std::uint8_t* data, std::size_t size) {
    fd_ = memfd_create("rackdet-fuzz", MFD_CLOEXEC);
    if (fd_ < 0) Die("memfd_create failed");
    std::size_t done = 0;
    while (done < size) {
      const ssize_t n = write(fd_, data + done, size - done);
      if (n <= 0) Die("write to memfd failed");
      done += static_cast<std::size_t>(n);
    }
    path_ = "/proc/self/fd/" + std::to_string(fd_);
  }
  ~MemFile() { close(fd_); }
  MemFile(const MemFile&) = delete;
  MemFile& operator=(const MemFile&) = delete;

  const std::string& path() const { return path_; }

 private:
  [[noreturn]] static void Die(const char* why) {
    std::fprintf(stderr, "fuzz harness: %s\n", why);
    std::abort();
  }

  int fd_ = -1;
  std::string path_;
};

inline std::string_view AsText(const std::uint8_t* data, std::size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

/// A broken invariant the harness checks (not the reader's own error path): a finding.
[[noreturn]] inline void Finding(const char* what) {
  std::fprintf(stderr, "fuzz finding: %s\n", what);
  std::abort();
}

}  // namespace rackdet::fuzz
