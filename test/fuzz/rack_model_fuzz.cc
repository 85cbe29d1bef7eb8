// libFuzzer target: the rack model loader (ParseRackModel, models/*.rack), through its
// istream overload. Expected errors are FormatError.
#include <cstddef>
#include <cstdint>
#include <exception>
#include <sstream>
#include <string>

#include "fuzz_util.h"
#include "rackdet/formats/model_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::istringstream in{std::string(rackdet::fuzz::AsText(data, size))};
  try {
    const rackdet::RackModel model = rackdet::ParseRackModel(in, "fuzz.rack");
    volatile double sink = static_cast<double>(model.name.size());
    for (const rackdet::RackLeg& leg : model.legs) sink = sink + leg.size + leg.center.x();
    (void)sink;
  } catch (const std::exception&) {
    // FormatError naming the line: the expected outcome for a bad file.
  }
  return 0;
}
