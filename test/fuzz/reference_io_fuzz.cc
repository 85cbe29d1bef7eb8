// libFuzzer target: the reference view loader (ParseReferences, models/*.refs), both forms.
// The input is read as it is, and, when it starts like a binary file, also with its header's
// payload size and checksum made right, so that mutations reach the binary payload reader
// instead of stopping at the checksum. A set that parses must survive both writers: the
// binary form reads back bit for bit, the text form with the same views and point counts
// (the writers' promise to `rackdet reference`).
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <exception>
#include <sstream>
#include <string>

#include "fuzz_util.h"
#include "rackdet/formats/reference_io.h"

namespace {

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

bool SamePoints(const rackdet::Points2& a, const rackdet::Points2& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (!SameBits(a[i].x(), b[i].x()) || !SameBits(a[i].y(), b[i].y())) return false;
  }
  return true;
}

rackdet::ReferenceSet ReadBack(const std::string& data, const char* source) {
  try {
    return rackdet::ParseReferences(data, source);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    rackdet::fuzz::Finding("refs: a written set does not read back");
  }
}

void CheckRoundTrips(const rackdet::ReferenceSet& set) {
  std::ostringstream binary;
  rackdet::WriteBinaryReferences(binary, set, "round trip");
  const rackdet::ReferenceSet exact = ReadBack(binary.str(), "written-binary.refs");
  if (exact.rack != set.rack || exact.views.size() != set.views.size()) {
    rackdet::fuzz::Finding("refs: the binary set reads back different");
  }
  for (std::size_t i = 0; i < set.views.size(); ++i) {
    const rackdet::ReferenceView &a = set.views[i], &b = exact.views[i];
    if (a.name != b.name || !SameBits(a.T_rack_viewpoint.x, b.T_rack_viewpoint.x) ||
        !SameBits(a.T_rack_viewpoint.y, b.T_rack_viewpoint.y) ||
        !SameBits(a.T_rack_viewpoint.yaw, b.T_rack_viewpoint.yaw) ||
        !SamePoints(a.points_rack, b.points_rack) || !SamePoints(a.normals_rack, b.normals_rack)) {
      rackdet::fuzz::Finding("refs: a binary view reads back different");
    }
  }

  std::ostringstream text;
  rackdet::WriteReferences(text, set, "round trip");
  const rackdet::ReferenceSet back = ReadBack(text.str(), "written.refs");
  if (back.rack != set.rack || back.views.size() != set.views.size()) {
    rackdet::fuzz::Finding("refs: the written set reads back different");
  }
  for (std::size_t i = 0; i < set.views.size(); ++i) {
    if (back.views[i].name != set.views[i].name ||
        back.views[i].points_rack.size() != set.views[i].points_rack.size() ||
        back.views[i].normals_rack.size() != set.views[i].normals_rack.size()) {
      rackdet::fuzz::Finding("refs: a written view reads back different");
    }
  }
}

void Parse(const std::string& data) {
  rackdet::ReferenceSet set;
  try {
    set = rackdet::ParseReferences(data, "fuzz.refs");
  } catch (const std::exception&) {
    return;  // FormatError naming the line or byte: the expected outcome for a bad file.
  }
  CheckRoundTrips(set);
}

void PutU64(std::string* s, std::size_t at, std::uint64_t v) {
  for (int i = 0; i < 8; ++i)
    (*s)[at + static_cast<std::size_t>(i)] = static_cast<char>(v >> (8 * i));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string input(rackdet::fuzz::AsText(data, size));
  Parse(input);
  const std::size_t header = rackdet::kBinaryReferenceHeaderSize;
  if (input.size() >= header && input.compare(0, 8, rackdet::kBinaryReferenceMagic) == 0) {
    std::string sealed = input;
    PutU64(&sealed, 16, sealed.size() - header);
    PutU64(&sealed, 24, rackdet::BinaryReferenceChecksum(std::string_view(sealed).substr(header)));
    Parse(sealed);
  }
  return 0;
}
