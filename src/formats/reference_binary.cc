// The binary form of reference view files (format in reference_io.h).
#include <algorithm>
#include <cmath>
#include <cstring>
#include <ostream>
#include <set>
#include <stdexcept>
#include <string>

#include "formats/internal/line_tokens.h"
#include "formats/internal/reference_rules.h"
#include "rackdet/formats/reference_io.h"

namespace rackdet {
namespace {

constexpr std::size_t kMagicSize = sizeof kBinaryReferenceMagic - 1;  // [bytes] without the NUL
static_assert(kMagicSize == 8, "the magic is 8 bytes");

// The file is little-endian on any host; on a little-endian one (x86, ARM) a load is a copy.
std::uint32_t LoadU32(const char* p) {
  std::uint32_t v;
  std::memcpy(&v, p, sizeof v);
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_BIG_ENDIAN__
  v = __builtin_bswap32(v);
#endif
  return v;
}
std::uint64_t LoadU64(const char* p) {
  std::uint64_t v;
  std::memcpy(&v, p, sizeof v);
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_BIG_ENDIAN__
  v = __builtin_bswap64(v);
#endif
  return v;
}
double BitsToDouble(std::uint64_t bits) {
  double v;
  std::memcpy(&v, &bits, sizeof v);
  return v;
}

void AppendU32(std::string* out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out->push_back(static_cast<char>((v >> (8 * i)) & 0xffu));
}
void AppendU64(std::string* out, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) out->push_back(static_cast<char>((v >> (8 * i)) & 0xffu));
}
void AppendDouble(std::string* out, double v) {
  std::uint64_t bits;
  std::memcpy(&bits, &v, sizeof bits);
  AppendU64(out, bits);
}
/// A count as the u32 the format has; throws std::length_error if it does not fit.
std::uint32_t Count32(std::size_t n, const char* what) {
  // Round-trip test rather than a comparison with 2^32 - 1, which -Wtype-limits flags on
  // 32-bit targets (armhf), where every size_t fits.
  if (static_cast<std::size_t>(static_cast<std::uint32_t>(n)) != n) {
    throw std::length_error(std::string(what) + ": too many for a binary rackdet-refs file");
  }
  return static_cast<std::uint32_t>(n);
}
void AppendString(std::string* out, const std::string& s, const char* what) {
  AppendU32(out, Count32(s.size(), what));
  out->append(s);
}

[[noreturn]] void Fail(const std::string& source, std::size_t at, const std::string& what) {
  throw FormatError(source, at, what + " (binary rackdet-refs)");
}

/// Bounded reads from the payload; every failure names the file and the byte offset.
class Cursor {
 public:
  Cursor(std::string_view data, std::size_t pos, const std::string& source)
      : data_(data), pos_(pos), source_(source) {}

  [[noreturn]] void Fail(std::size_t at, const std::string& what) const {
    rackdet::Fail(source_, at, what);
  }
  std::size_t pos() const { return pos_; }
  std::size_t left() const { return data_.size() - pos_; }

  /// Fails unless `bytes` remain for `what` (64-bit: count x size cannot wrap on 32 bits).
  void Need(std::uint64_t bytes, const std::string& what) const {
    if (bytes > left()) {
      Fail(pos_, "truncated: " + what + " needs " + std::to_string(bytes) + " bytes, " +
                     std::to_string(left()) + " remain");
    }
  }
  std::uint32_t U32(const char* what) {
    Need(4, what);
    const std::uint32_t v = LoadU32(data_.data() + pos_);
    pos_ += 4;
    return v;
  }
  double Double(const char* what) {
    Need(8, what);
    const double v = BitsToDouble(LoadU64(data_.data() + pos_));
    if (!std::isfinite(v)) Fail(pos_, std::string("expected ") + what + " (a finite number)");
    pos_ += 8;
    return v;
  }
  std::string_view String(const char* what) {
    const std::uint32_t n = U32(what);
    Need(n, what);
    const std::string_view s = data_.substr(pos_, n);
    pos_ += n;
    return s;
  }
  std::string_view Name(const char* what) {
    const std::size_t at = pos_;
    const std::string_view s = String(what);
    if (!internal::IsTokenName(s)) {
      Fail(at, std::string("expected ") + what + " (non-empty, no white space), got '" +
                   std::string(s) + "'");
    }
    return s;
  }
  /// `count` points of 2 doubles; normals are checked to be unit.
  void Points(std::uint32_t count, bool unit, const std::string& what, Points2* out) {
    Need(std::uint64_t{count} * 16u, what);
    out->resize(count);
    const char* p = data_.data() + pos_;
    constexpr std::uint64_t kExponent = 0x7ff0000000000000u;  // all ones: an inf or a NaN
    for (std::uint32_t i = 0; i < count; ++i, p += 16) {
      const std::uint64_t bx = LoadU64(p), by = LoadU64(p + 8);
      if ((bx & kExponent) == kExponent || (by & kExponent) == kExponent) {
        Fail(pos_ + 16u * i, what + ": point " + std::to_string(i) + " is not finite");
      }
      const double x = BitsToDouble(bx), y = BitsToDouble(by);
      // |n|^2 - 1 = (|n| - 1)(|n| + 1): about twice the tolerance on |n|, and no square root.
      if (unit && !(std::fabs(x * x + y * y - 1.0) <= 2.0 * internal::kBinaryNormalTolerance)) {
        Fail(pos_ + 16u * i, what + ": normal " + std::to_string(i) + " is not of unit length");
      }
      (*out)[i] = Point2(x, y);
    }
    pos_ += 16u * std::size_t{count};
  }

 private:
  std::string_view data_;
  std::size_t pos_;
  const std::string& source_;
};

std::string Payload(const ReferenceSet& set, const std::string& comment) {
  std::size_t bytes = 64 + comment.size() + set.rack.size();
  for (const ReferenceView& v : set.views) bytes += 40 + v.name.size() + 32 * v.points_rack.size();
  std::string out;
  out.reserve(bytes);
  AppendString(&out, comment, "the comment");
  AppendString(&out, set.rack, "the rack name");
  AppendU32(&out, Count32(set.views.size(), "views"));
  for (const ReferenceView& view : set.views) {
    const bool normals =
        !view.points_rack.empty() && view.normals_rack.size() == view.points_rack.size();
    AppendString(&out, view.name, "a view name");
    AppendDouble(&out, view.T_rack_viewpoint.x);
    AppendDouble(&out, view.T_rack_viewpoint.y);
    AppendDouble(&out, view.T_rack_viewpoint.yaw);
    AppendU32(&out, Count32(view.points_rack.size(), "points"));
    AppendU32(&out, normals ? 1u : 0u);
    for (const Point2& p : view.points_rack) AppendDouble(&out, p.x()), AppendDouble(&out, p.y());
    if (!normals) continue;
    for (const Point2& n : view.normals_rack) AppendDouble(&out, n.x()), AppendDouble(&out, n.y());
  }
  return out;
}

}  // namespace

std::uint64_t BinaryReferenceChecksum(std::string_view payload) {
  constexpr std::uint64_t kMultiplier = 0x9e3779b97f4a7c15u;
  // Rotating before the multiply carries every bit into the low half, where the next
  // multiply spreads it up again (a multiply alone only moves bits upwards).
  const auto mix = [](std::uint64_t h, std::uint64_t w) {
    h ^= w;
    return ((h << 29) | (h >> 35)) * kMultiplier;
  };
  std::uint64_t h = 0xcbf29ce484222325u;
  const char* p = payload.data();
  std::size_t left = payload.size();
  for (; left >= 16; p += 16, left -= 16) h = mix(mix(h, LoadU64(p)), LoadU64(p + 8));
  for (; left >= 8; p += 8, left -= 8) h = mix(h, LoadU64(p));
  if (left > 0) {
    char tail[8] = {};
    std::memcpy(tail, p, left);
    h = mix(h, LoadU64(tail));
  }
  return h;
}

void WriteBinaryReferences(std::ostream& out, const ReferenceSet& set, const std::string& comment) {
  const std::string payload = Payload(set, comment);
  std::string header(kBinaryReferenceMagic, kMagicSize);
  AppendU32(&header, kBinaryReferenceVersion);
  AppendU32(&header, 0);
  AppendU64(&header, payload.size());
  AppendU64(&header, BinaryReferenceChecksum(payload));
  out.write(header.data(), static_cast<std::streamsize>(header.size()));
  out.write(payload.data(), static_cast<std::streamsize>(payload.size()));
}

namespace internal {

bool LooksBinary(std::string_view data) {
  const std::string_view magic(kBinaryReferenceMagic, kMagicSize);
  return !data.empty() && magic.substr(0, std::min(data.size(), kMagicSize)) ==
                              data.substr(0, std::min(data.size(), kMagicSize));
}

bool IsTokenName(std::string_view name) {
  if (name.empty()) return false;
  for (const char c : name) {
    if (IsBlank(c)) return false;
  }
  return true;
}

ReferenceSet ParseBinaryReferences(std::string_view data, const std::string& source) {
  if (data.size() < kBinaryReferenceHeaderSize) {
    Fail(source, 0,
         "truncated: " + std::to_string(data.size()) + " bytes, the header alone is " +
             std::to_string(kBinaryReferenceHeaderSize));
  }
  const std::uint32_t version = LoadU32(data.data() + 8);
  if (version != kBinaryReferenceVersion) {
    Fail(source, 8,
         "unsupported version " + std::to_string(version) + " (this build reads version " +
             std::to_string(kBinaryReferenceVersion) + ")");
  }
  if (LoadU32(data.data() + 12) != 0) Fail(source, 12, "the reserved header field is not 0");
  const std::uint64_t payload_size = LoadU64(data.data() + 16);
  const std::size_t have = data.size() - kBinaryReferenceHeaderSize;
  if (payload_size != have) {
    Fail(source, 16,
         std::string(payload_size > have ? "truncated" : "trailing bytes") +
             ": the header gives a payload of " + std::to_string(payload_size) +
             " bytes, the file has " + std::to_string(have));
  }
  const std::string_view payload = data.substr(kBinaryReferenceHeaderSize);
  if (BinaryReferenceChecksum(payload) != LoadU64(data.data() + 24)) {
    Fail(source, 24, "checksum mismatch: the file is corrupt");
  }

  Cursor c(data, kBinaryReferenceHeaderSize, source);
  ReferenceSet set;
  c.String("the comment");
  set.rack = std::string(c.Name("the rack name"));
  const std::size_t count_at = c.pos();
  const std::uint32_t view_count = c.U32("the view count");
  if (view_count < 1) c.Fail(count_at, "no view in the file");
  std::set<std::string_view> names;
  for (std::uint32_t v = 0; v < view_count; ++v) {
    const std::size_t view_at = c.pos();
    ReferenceView view;
    const std::string_view name = c.Name("a view name");
    if (!names.insert(name).second) {
      c.Fail(view_at, "a second view named '" + std::string(name) + "'");
    }
    view.name = std::string(name);
    const double x = c.Double("the viewpoint x [m]");
    const double y = c.Double("the viewpoint y [m]");
    const double yaw = c.Double("the viewpoint yaw [rad]");
    view.T_rack_viewpoint = Pose2(x, y, yaw);
    const std::size_t counts_at = c.pos();
    const std::uint32_t points = c.U32("the point count");
    const std::uint32_t normals = c.U32("the normals flag");
    if (points < 1) c.Fail(counts_at, "view '" + view.name + "' has no points");
    if (normals > 1) c.Fail(counts_at + 4, "the normals flag must be 0 or 1");
    c.Points(points, false, "the points of view '" + view.name + "'", &view.points_rack);
    if (normals == 1) {
      c.Points(points, true, "the normals of view '" + view.name + "'", &view.normals_rack);
    }
    set.views.push_back(std::move(view));
  }
  if (c.left() != 0) c.Fail(c.pos(), "unexpected bytes after the last view");
  return set;
}

}  // namespace internal
}  // namespace rackdet
