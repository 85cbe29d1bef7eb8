// libFuzzer target: the CoLa-A decoder. The bytes go through TelegramParser in one piece
// and in pieces whose sizes come from the bytes, which must give the same telegrams; each
// telegram, and the whole input as one body (the captured sample is a bare body), goes
// through DecodeScanData and ToScan, as the sensor driver does.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "fuzz_util.h"
#include "rackdet/core/types.h"
#include "rackdet/sensors/cola_a.h"

namespace cola_a = rackdet::cola_a;

namespace {

// Decoded into a used ScanData and Scan as the driver does, and fresh: the same.
cola_a::ScanData reused_data;
std::vector<std::string_view> reused_tokens;
rackdet::Scan reused_scan;

void DecodeBody(std::string_view body) {
  volatile double sink = 0.0;
  for (std::string_view token : cola_a::Tokenize(body)) sink = sink + static_cast<double>(token.size());
  const auto data = cola_a::DecodeScanData(body);
  const std::string error = cola_a::DecodeScanData(body, &reused_data, &reused_tokens);
  if (error != data.error) rackdet::fuzz::Finding("cola_a: decoding into a used ScanData differs");
  if (!data) return;
  if (reused_data.channels16.size() != data.value->channels16.size() ||
      reused_data.channels8.size() != data.value->channels8.size())
    rackdet::fuzz::Finding("cola_a: a used ScanData keeps other channels");
  for (const cola_a::Channel& c : data.value->channels16) sink = sink + static_cast<double>(c.values.size());
  if (const cola_a::Channel* dist = data.value->Find("DIST1")) sink = sink + dist->scale;
  for (double range_max : {0.0, 20.0}) {
    cola_a::ScanOptions options;
    options.range_max = range_max;
    const auto scan = cola_a::ToScan(*data.value, options);
    const std::string scan_error = cola_a::ToScan(reused_data, options, &reused_scan);
    if (scan_error != scan.error ||
        (scan && (reused_scan.intensities != scan.value->intensities ||
                  reused_scan.ranges.size() != scan.value->ranges.size())))
      rackdet::fuzz::Finding("cola_a: a scan from a used ScanData differs");
    if (!scan) continue;
    for (float r : scan.value->ranges) sink = sink + static_cast<double>(r);
    for (float i : scan.value->intensities) sink = sink + static_cast<double>(i);
    sink = sink + scan.value->angle_min + scan.value->angle_increment;
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes = rackdet::fuzz::AsText(data, size);
  cola_a::TelegramParser::Options options;
  options.max_telegram_bytes = 16384;  // below -max_len, so that the overlong path is reachable

  cola_a::TelegramParser whole(options);
  const cola_a::FrameResult all = whole.Feed(bytes);

  // In pieces as the sensor driver feeds them: into one result, recycled after each piece.
  cola_a::TelegramParser pieces(options);
  std::vector<std::string> telegrams;
  cola_a::FrameResult r;
  for (std::size_t pos = 0; pos < size;) {
    const std::size_t n = std::min<std::size_t>(size - pos, static_cast<std::size_t>(data[pos] % 37) + 1);
    pieces.Feed(bytes.substr(pos, n), &r);
    for (const auto& t : r.telegrams) telegrams.push_back(t);
    pieces.Recycle(&r);
    pos += n;
  }
  if (telegrams != all.telegrams) rackdet::fuzz::Finding("cola_a: telegrams depend on the pieces");
  if (whole.buffered() != pieces.buffered()) rackdet::fuzz::Finding("cola_a: buffered() depends on the pieces");

  for (const std::string& body : all.telegrams) DecodeBody(body);
  DecodeBody(bytes);
  return 0;
}
