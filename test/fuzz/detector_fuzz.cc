// libFuzzer target: the whole detector (Detector::Detect with the bundled models of
// models/, the default DetectorConfig, a 1-thread pool) on arbitrary scans: NaN, +-inf,
// negative and denormal ranges, all ranges equal, 1 to 100 000 beams, fields of view from
// nearly nothing to many turns, with and without a search hint. Nothing may crash, and the
// result must stay within the bounds the pipeline's stages guarantee (CheckResult).
//
// Input (little-endian; missing bytes read as zero):
//   u8  mode         bits 0-1: the ranges' fill (kFill*), bit 2: also run with a hint
//   u32 beams        top bit set: 1 + (the low 31 bits) % 100000, else 1 + beams % 4096 (a
//                    mutated count is a cheap one half of the time: a 100 000-beam scan
//                    costs about 100 times an 800-beam one here)
//   f64 angle_min, f64 angle_increment  [rad], any bit pattern (see the domain below)
//   f32 range_min, f32 range_max        [m], any bit pattern
//   (bit 2 only) u8 rack, f32 prior x, y [m], yaw [rad], radius [m], yaw_window [rad]
//   f32 ranges...    [m] raw bit patterns, repeated cyclically up to the beam count, so a
//                    short input makes a 100 000-beam scan
//
// The domain: Detect() documents no preconditions, but the daemon only passes it scans
// that ScanPipeline's MalformedScan accepts (finite angles, a non-zero increment, finite
// range limits with range_max > range_min; scan logs are stricter) and hints that
// CheckTarget accepts (finite prior, finite positive radius and yaw_window <= pi). Inputs
// outside that are mapped into it (MapScan, MapHint), so every scan the daemon can hand
// to the detector is reachable and nothing else: a finite increment still lets the beam
// angles overflow to inf on a long scan, the ranges keep every bit pattern.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <exception>
#include <memory>
#include <string>
#include <vector>

#include "fuzz_util.h"
#include "rackdet/core/thread_pool.h"
#include "rackdet/core/types.h"
#include "rackdet/detect/detector.h"
#include "rackdet/formats/detector_io.h"

namespace {

using rackdet::fuzz::Finding;

constexpr std::uint32_t kMaxBeams = 100000;
constexpr std::uint32_t kSmallBeams = 4096;  ///< the counts without the top bit
constexpr std::uint32_t kLargeCount = 0x80000000u;
constexpr std::uint8_t kFillMask = 3;
constexpr std::uint8_t kFillRaw = 0;    ///< the given ranges, cyclically
constexpr std::uint8_t kFillEqual = 1;  ///< every beam the first given range
constexpr std::uint8_t kFillNan = 2;    ///< every beam NaN (invalid)
constexpr std::uint8_t kFillInf = 3;    ///< every beam +inf (no echo)
constexpr std::uint8_t kWithHint = 4;

/// Reads the input front to back; past its end every value is zero.
class Reader {
 public:
  Reader(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}

  template <typename T>
  T Get() {
    unsigned char bytes[sizeof(T)] = {};
    const std::size_t n = std::min(sizeof(T), size_ - pos_);
    if (n > 0) std::memcpy(bytes, data_ + pos_, n);
    pos_ += n;
    T value;
    std::memcpy(&value, bytes, sizeof(T));
    return value;
  }
  const std::uint8_t* rest() const { return data_ + pos_; }
  std::size_t rest_size() const { return size_ - pos_; }

 private:
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t pos_ = 0;
};

/// The scan of the input, mapped into the daemon's domain (see the top of the file).
/// Its ranges are left empty; *beams is the beam count FillRanges makes.
rackdet::Scan MapScan(Reader& in, std::uint32_t* beams) {
  rackdet::Scan scan;
  const std::uint32_t count = in.Get<std::uint32_t>();
  *beams =
      1 + ((count & kLargeCount) != 0 ? (count & ~kLargeCount) % kMaxBeams : count % kSmallBeams);
  scan.angle_min = in.Get<double>();
  scan.angle_increment = in.Get<double>();
  scan.range_min = in.Get<float>();
  scan.range_max = in.Get<float>();
  if (!std::isfinite(scan.angle_min)) scan.angle_min = 0.0;
  if (!std::isfinite(scan.angle_increment) || scan.angle_increment == 0.0) {
    scan.angle_increment = 2.0 * rackdet::kPi / *beams;  // one turn
  }
  if (!std::isfinite(scan.range_min)) scan.range_min = 0.0;
  if (!std::isfinite(scan.range_max)) scan.range_max = 30.0;
  if (!(scan.range_max > scan.range_min)) {
    scan.range_max = std::max(scan.range_min + 30.0, std::nextafter(scan.range_min, HUGE_VAL));
  }
  return scan;
}

void FillRanges(const std::uint8_t* data, std::size_t size, std::uint8_t mode, std::uint32_t beams,
                rackdet::Scan* scan) {
  std::vector<float> given(size / sizeof(float));
  if (!given.empty()) std::memcpy(given.data(), data, given.size() * sizeof(float));
  const float inf = HUGE_VALF;
  const float nan = std::nanf("");
  std::uint8_t fill = mode & kFillMask;
  if (given.empty() && (fill == kFillRaw || fill == kFillEqual)) fill = kFillInf;
  switch (fill) {
    case kFillRaw:
      scan->ranges.resize(beams);
      for (std::uint32_t i = 0; i < beams; ++i) scan->ranges[i] = given[i % given.size()];
      break;
    case kFillEqual:
      scan->ranges.assign(beams, given[0]);
      break;
    case kFillNan:
      scan->ranges.assign(beams, nan);
      break;
    default:
      scan->ranges.assign(beams, inf);
      break;
  }
}

/// A hint as set_target gives one: a rack type (any, one of the bundled, or unknown: no
/// candidates), a finite prior, radius in (0, 30] m, yaw_window in (0, pi].
rackdet::SearchHint MapHint(Reader& in, const std::vector<std::string>& racks) {
  rackdet::SearchHint hint;
  const std::uint8_t rack = in.Get<std::uint8_t>();
  const std::size_t pick = rack % (racks.size() + 2);
  if (pick > 0 && pick <= racks.size()) hint.rack = racks[pick - 1];
  if (pick == racks.size() + 1) hint.rack = "no-such-rack";
  const auto finite = [](float v) { return std::isfinite(v) ? static_cast<double>(v) : 0.0; };
  const double x = finite(in.Get<float>());
  const double y = finite(in.Get<float>());
  const double yaw = finite(in.Get<float>());
  if ((rack & 0x80) == 0) hint.T_sensor_rack = rackdet::Pose2(x, y, yaw);
  const double radius = std::fabs(finite(in.Get<float>()));
  const double yaw_window = std::fabs(finite(in.Get<float>()));
  if (radius > 0.0) hint.radius = std::min(radius, 30.0);
  if (yaw_window > 0.0) hint.yaw_window = std::min(yaw_window, rackdet::kPi);
  return hint;
}

struct Fixture {
  std::unique_ptr<rackdet::Detector> detector;
  std::unique_ptr<rackdet::ThreadPool> pool;
};

const Fixture& TheFixture() {
  static const Fixture* fixture = [] {
    auto* f = new Fixture;
    try {
      f->detector = rackdet::LoadDetector(std::string(RACKDET_SOURCE_DIR) + "/models", {},
                                          rackdet::DetectorConfig{});
    } catch (const std::exception& e) {
      std::fprintf(stderr, "detector_fuzz: cannot load the bundled models: %s\n", e.what());
      std::abort();
    }
    f->pool = std::make_unique<rackdet::ThreadPool>(1);
    return f;
  }();
  return *fixture;
}

bool Finite(const rackdet::Pose2& p) {
  return std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.yaw);
}

bool Wanted(const std::string& rack, const rackdet::SearchHint& hint) {
  return hint.rack.empty() || hint.rack == rack;
}

/// The bounds of one result; each says why the code guarantees it.
void CheckResult(const rackdet::Detector& detector, const rackdet::DetectionResult& r,
                 const rackdet::SearchHint& hint) {
  const rackdet::DetectorConfig& c = detector.config();
  const std::vector<std::string> racks = detector.rack_names();
  // The matcher of each wanted rack type returns at most max_candidates (its final
  // resize); FindCandidates concatenates those of the wanted types only (Wanted()).
  long max_candidates = 0;
  for (const std::string& rack : racks) {
    if (Wanted(rack, hint)) max_candidates += std::max(0, c.matcher.max_candidates);
  }
  if (r.candidates < 0 || r.candidates > max_candidates) Finding("detector: too many candidates");
  // MergeRois keeps each sorted candidate at most once and stops at max_rois; Run makes one
  // RoiOutcome per ROI.
  if (r.rois.size() > static_cast<std::size_t>(r.candidates) ||
      r.rois.size() > static_cast<std::size_t>(std::max(0, c.merge.max_rois))) {
    Finding("detector: more ROIs than candidates or than max_rois");
  }
  // Run counts the accepted outcomes of exactly these ROIs.
  const long accepted = std::count_if(r.rois.begin(), r.rois.end(),
                                      [](const rackdet::RoiOutcome& o) { return o.accepted; });
  if (r.accepted != accepted) Finding("detector: accepted is not the accepted ROIs' count");
  // Arbitrate reports only ok hypotheses, and Verify sets ok only for an accepted ROI.
  if (r.detections.size() > static_cast<std::size_t>(r.accepted)) {
    Finding("detector: more detections than accepted ROIs");
  }
  // A ROI's pose is a matcher cell centre (< half_extent + res/2 from the sensor on each
  // axis: the raster has ceil(2 half_extent / res) cells) or one moved by the cascade's
  // jitter (roi_jitter cells along each rack axis: sqrt(2) roi_jitter res at most). A
  // detection's is that pose after an ICP moving it at most max_icp_shift (RefinePose
  // rejects more) and a leg fit moving it at most leg_fit.max_shift (FitLegs keeps the
  // ICP pose otherwise); the arbitration changes only the yaw.
  const double res = c.raster.resolution;
  const double roi_bound =
      c.raster.half_extent + res * (0.5 + std::sqrt(2.0) * std::max(0.0, c.roi_jitter)) + 1e-9;
  const double bound = roi_bound + c.max_icp_shift + c.leg_fit.max_shift;
  for (const rackdet::RoiOutcome& o : r.rois) {
    if (o.rack_index < 0 || o.rack_index >= static_cast<int>(racks.size()) ||
        !Wanted(racks[static_cast<std::size_t>(o.rack_index)], hint)) {
      Finding("detector: a ROI of a rack type not searched");
    }
    if (!Finite(o.T_sensor_rack)) Finding("detector: a ROI pose is not finite");
    if (std::fabs(o.T_sensor_rack.x) > roi_bound || std::fabs(o.T_sensor_rack.y) > roi_bound) {
      Finding("detector: a ROI outside the raster");
    }
  }
  for (const rackdet::Detection& d : r.detections) {
    if (!Finite(d.T_sensor_rack)) Finding("detector: a detection pose is not finite");
    if (std::fabs(d.T_sensor_rack.x) > bound || std::fabs(d.T_sensor_rack.y) > bound) {
      Finding("detector: a detection outside the raster (plus the refinements' shifts)");
    }
    if (std::find(racks.begin(), racks.end(), d.rack) == racks.end() || !Wanted(d.rack, hint)) {
      Finding("detector: a detection of a rack type not searched");
    }
  }
}

void CheckYaws(const rackdet::Detector& detector, const rackdet::DetectionResult& r,
               const rackdet::SearchHint& hint) {
  // CanonicalYaw: AngleDiff's (-period/2, period/2], around the prior's yaw if there is one.
  for (const rackdet::Detection& d : r.detections) {
    double period = 2.0 * rackdet::kPi;
    for (const rackdet::RackModel& m : detector.models()) {
      if (m.name == d.rack) period = m.YawPeriod();
    }
    const double centre = hint.T_sensor_rack ? hint.T_sensor_rack->yaw : 0.0;
    const double slack = 1e-9 * std::max(1.0, std::fabs(centre));
    if (std::fabs(d.T_sensor_rack.yaw - centre) > period / 2.0 + slack) {
      Finding("detector: a reported yaw outside its canonical range");
    }
  }
}

void Run(const rackdet::Scan& scan, const rackdet::SearchHint& hint) {
  const Fixture& f = TheFixture();
  rackdet::DetectionResult result;
  try {
    result = f.detector->Detect(scan, *f.pool, hint);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    Finding("detector: Detect threw on a scan the daemon accepts");
  }
  CheckResult(*f.detector, result, hint);
  CheckYaws(*f.detector, result, hint);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Reader in(data, size);
  const std::uint8_t mode = in.Get<std::uint8_t>();
  std::uint32_t beams = 0;
  rackdet::Scan scan = MapScan(in, &beams);
  rackdet::SearchHint hint;
  const bool with_hint = (mode & kWithHint) != 0;
  if (with_hint) hint = MapHint(in, TheFixture().detector->rack_names());
  FillRanges(in.rest(), in.rest_size(), mode, beams, &scan);
  Run(scan, {});
  if (with_hint) Run(scan, hint);
  return 0;
}
