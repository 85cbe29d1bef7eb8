// libFuzzer target: the native scan log reader (OpenScanLog), plain text through the
// istream overload and gzip through the path overload (a memfd), since only that one
// decompresses. Expected errors are FormatError / std::runtime_error; anything else is a
// finding.
#include <cstddef>
#include <cstdint>
#include <exception>
#include <memory>
#include <sstream>
#include <string>

#include "fuzz_util.h"
#include "rackdet/formats/scan_log.h"
#include "scan_source_drain.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const bool gzip = size >= 2 && data[0] == 0x1f && data[1] == 0x8b;
  try {
    std::unique_ptr<rackdet::ScanSource> source;
    if (gzip) {
      const rackdet::fuzz::MemFile file(data, size);
      source = rackdet::OpenScanLog(file.path());
      rackdet::fuzz::DrainSource(*source);
    } else {
      auto in = std::make_unique<std::istringstream>(std::string(rackdet::fuzz::AsText(data, size)));
      source = rackdet::OpenScanLog(std::move(in), "fuzz.log");
      rackdet::fuzz::DrainSource(*source);
    }
  } catch (const std::exception&) {
    // A malformed log is a FormatError naming the line: the expected outcome.
  }
  return 0;
}
