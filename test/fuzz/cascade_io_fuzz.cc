// libFuzzer target: the cascade loader (ParseHaarCascade, models/*.cascade), through its
// istream overload. A cascade that parses is evaluated on a few windows (a loader that let a
// feature reach outside the 25x21 window would read out of bounds here), written, read
// back, and must decide identically (the file format's promise of an exact round trip).
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <sstream>
#include <string>
#include <vector>

#include "fuzz_util.h"
#include "rackdet/detect/haar_cascade.h"
#include "rackdet/formats/cascade_io.h"

namespace {

std::vector<rackdet::Window> TestWindows() {
  std::vector<rackdet::Window> windows(3);
  for (int row = 0; row < rackdet::kWindowRows; ++row) {
    for (int col = 0; col < rackdet::kWindowCols; ++col) {
      windows[1].set(col, row, 255);
      windows[2].set(col, row, static_cast<std::uint8_t>((col * 7 + row * 13) % 256));
    }
  }
  return windows;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::istringstream in{std::string(rackdet::fuzz::AsText(data, size))};
  rackdet::HaarCascade cascade;
  try {
    cascade = rackdet::ParseHaarCascade(in, "fuzz.cascade");
  } catch (const std::exception&) {
    return 0;  // FormatError naming the line: the expected outcome for a bad file.
  }
  std::ostringstream out;
  rackdet::WriteHaarCascade(out, cascade, "round trip");
  std::istringstream back_in(out.str());
  rackdet::HaarCascade back;
  try {
    back = rackdet::ParseHaarCascade(back_in, "written.cascade");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    rackdet::fuzz::Finding("cascade: a written cascade does not read back");
  }
  if (back.stage_count() != cascade.stage_count() || back.weak_count() != cascade.weak_count() ||
      back.rack() != cascade.rack() || back.resolution() != cascade.resolution()) {
    rackdet::fuzz::Finding("cascade: the written cascade reads back different");
  }
  for (const rackdet::Window& w : TestWindows()) {
    const rackdet::CascadeResult a = cascade.Evaluate(w);
    const rackdet::CascadeResult b = back.Evaluate(w);
    if (a.accepted != b.accepted || a.stages_passed != b.stages_passed || a.score != b.score) {
      rackdet::fuzz::Finding("cascade: the written cascade decides differently");
    }
  }
  return 0;
}
