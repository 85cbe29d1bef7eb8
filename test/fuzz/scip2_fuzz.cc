// libFuzzer target: the SCIP 2.0 decoder. The bytes go through ReplyParser twice, in one
// piece and in pieces whose sizes come from the bytes themselves, and the two must give
// the same replies (the parser's contract: bytes may arrive in any pieces). Every reply
// then goes through ParseFields, ParseParameters and DecodeMeasurement, and a measurement
// with the last good PP geometry becomes a Scan, as the sensor driver does.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "fuzz_util.h"
#include "rackdet/core/types.h"
#include "rackdet/sensors/scip2.h"

namespace scip2 = rackdet::scip2;

namespace {

bool SameReply(const scip2::Reply& a, const scip2::Reply& b) {
  return a.echo == b.echo && a.status == b.status && a.lines == b.lines;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes = rackdet::fuzz::AsText(data, size);
  // Small limits so that the overlong-line and too-many-lines paths are reachable.
  scip2::ReplyParser::Options options;
  options.max_line_bytes = 256;
  options.max_lines = 64;

  scip2::ReplyParser whole(options);
  const scip2::ParseResult all = whole.Feed(bytes);

  // In pieces as the sensor driver feeds them: into one result, recycled after each piece.
  scip2::ReplyParser pieces(options);
  std::vector<scip2::Reply> replies;
  scip2::ParseResult r;
  for (std::size_t pos = 0; pos < size;) {
    const std::size_t n = std::min<std::size_t>(size - pos, static_cast<std::size_t>(data[pos] % 37) + 1);
    pieces.Feed(bytes.substr(pos, n), &r);
    for (const auto& reply : r.replies) replies.push_back(reply);
    pieces.Recycle(&r);
    pos += n;
  }
  if (replies.size() != all.replies.size()) rackdet::fuzz::Finding("scip2: reply count depends on the pieces");
  for (std::size_t i = 0; i < replies.size(); ++i) {
    if (!SameReply(replies[i], all.replies[i])) rackdet::fuzz::Finding("scip2: a reply depends on the pieces");
  }
  if (whole.buffered() != pieces.buffered()) rackdet::fuzz::Finding("scip2: buffered() depends on the pieces");

  std::optional<scip2::SensorParameters> params;
  volatile double sink = 0.0;
  scip2::Measurement reused;  // decoded into again and again, as the driver does
  for (const scip2::Reply& reply : all.replies) {
    for (const auto& [key, value] : scip2::ParseFields(reply)) sink = sink + static_cast<double>(key.size() + value.size());
    if (auto p = scip2::ParseParameters(reply)) params = *p.value;
    const auto m = scip2::DecodeMeasurement(reply);
    const std::string error = scip2::DecodeMeasurement(reply, &reused);
    if (error != m.error || (m && (reused.ranges != m.value->ranges ||
                                   reused.timestamp != m.value->timestamp)))
      rackdet::fuzz::Finding("scip2: decoding into a used measurement differs");
    if (m && params) {
      const rackdet::Scan scan = scip2::ToScan(*m.value, *params);
      for (float r : scan.ranges) sink = sink + static_cast<double>(r);
      sink = sink + scan.angle_min + scan.angle_increment;
    }
    for (const std::string& line : reply.lines) {
      if (line.size() <= 5) {
        if (auto v = scip2::DecodeValue(line)) sink = sink + *v.value;
      }
    }
  }
  pieces.Reset();
  if (pieces.buffered() != 0) rackdet::fuzz::Finding("scip2: Reset() left bytes buffered");
  return 0;
}
