// libFuzzer target: the ROS 1 bag reader (RosbagReader), which only takes a path: the input
// is a memfd. Each input is read twice, through the index (with the sequential fallback the
// reader takes on a bad index) and forced sequential, every LaserScan topic selected.
#include <cstddef>
#include <cstdint>
#include <exception>

#include "fuzz_util.h"
#include "rackdet/formats/rosbag_reader.h"
#include "scan_source_drain.h"

namespace {

void ReadBag(const std::string& path, bool use_index) {
  try {
    rackdet::RosbagReaderConfig config;
    config.use_index = use_index;
    rackdet::RosbagReader reader(path, config);
    rackdet::fuzz::DrainSource(reader);
    volatile std::size_t sink = reader.note().size() + reader.warnings().size();
    for (const rackdet::BagConnection& c : reader.connections()) sink = sink + c.topic.size() + c.rejected.size();
    (void)sink;
  } catch (const std::exception&) {
    // Not a bag, or an unreadable bag header: FormatError, the expected outcome.
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const rackdet::fuzz::MemFile file(data, size);
  ReadBag(file.path(), true);
  ReadBag(file.path(), false);
  return 0;
}
