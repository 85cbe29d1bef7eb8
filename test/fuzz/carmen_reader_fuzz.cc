// libFuzzer target: the CARMEN log reader (CarmenReader; plain or gzip, both through zlib's
// gzopen on a path, so the input is a memfd). Read once with the no-echo value detected from
// the records, as `rackdet replay` does.
#include <cstddef>
#include <cstdint>
#include <exception>

#include "fuzz_util.h"
#include "rackdet/formats/carmen_reader.h"
#include "scan_source_drain.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const rackdet::fuzz::MemFile file(data, size);
  try {
    rackdet::CarmenReader reader(file.path());
    rackdet::fuzz::DrainSource(reader);
    volatile double sink = reader.flaser_max_range() + static_cast<double>(reader.warnings().size());
    (void)sink;
  } catch (const std::exception&) {
    // The reader counts malformed lines; a gzip read error may still throw.
  }
  return 0;
}
