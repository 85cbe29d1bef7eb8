// nav_msgs/Odometry in ROS 1 bags: its definition check and its decoding (the pose only).
#include "rackdet/formats/rosbag_reader.h"

#include <cmath>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "formats/internal/ros_definition.h"

namespace rackdet {
namespace {

// Everything after the two strings: pose (position xyz, orientation xyzw), its 6x6
// covariance, twist (linear xyz, angular xyz), its 6x6 covariance; float64 each.
constexpr std::size_t kFixedDoubles = 7 + 36 + 6 + 36;

std::uint32_t LoadU32(const std::uint8_t* p) {
  std::uint32_t v;
  std::memcpy(&v, p, sizeof v);  // bags are little-endian, as are amd64 and armhf
  return v;
}
double LoadF64(const std::uint8_t* p) {
  double v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

// "package/Type name" -> "Type name": a definition may name a type of its own package
// without the package.
std::string WithoutPackage(const std::string& declaration) {
  const auto space = declaration.find(' ');
  const auto slash = declaration.rfind('/', space);
  if (space == std::string::npos || slash == std::string::npos) return declaration;
  return declaration.substr(slash + 1);
}

std::vector<std::string> WithoutPackages(std::vector<std::string> fields) {
  for (std::string& f : fields) f = WithoutPackage(f);
  return fields;
}

}  // namespace

bool IsOdometryDefinition(const std::string& definition) {
  const auto sections = internal::DefinitionSections(definition);
  const std::vector<std::string> top = WithoutPackages(sections.front());
  if (top != std::vector<std::string>{"Header header", "string child_frame_id",
                                      "PoseWithCovariance pose", "TwistWithCovariance twist"}) {
    return false;
  }
  // The embedded definitions that decide the layout, where present, must be the ones we
  // decode (a definition without them is judged by its md5sum).
  const std::vector<std::string> xyz = {"float64 x", "float64 y", "float64 z"};
  const std::pair<const char*, std::vector<std::string>> kEmbedded[] = {
      {"Header", {"uint32 seq", "time stamp", "string frame_id"}},
      {"PoseWithCovariance", {"Pose pose", "float64[36] covariance"}},
      {"Pose", {"Point position", "Quaternion orientation"}},
      {"Point", xyz},
      {"Quaternion", {"float64 x", "float64 y", "float64 z", "float64 w"}},
      {"TwistWithCovariance", {"Twist twist", "float64[36] covariance"}},
      {"Twist", {"Vector3 linear", "Vector3 angular"}},
      {"Vector3", xyz}};
  for (std::size_t s = 1; s < sections.size(); ++s) {
    const auto& sec = sections[s];
    if (sec.empty() || sec[0].rfind("MSG: ", 0) != 0) continue;
    const std::string full = sec[0].substr(5);
    const std::string name = full.substr(full.rfind('/') + 1);
    const std::vector<std::string> fields =
        WithoutPackages(std::vector<std::string>(sec.begin() + 1, sec.end()));
    for (const auto& [type, expected] : kEmbedded) {
      if (name == type && fields != expected) return false;
    }
  }
  return true;
}

std::optional<OdomSample> DecodeOdometry(const std::uint8_t* data, std::size_t size,
                                         std::string* frame_id) {
  std::size_t i = 0;
  const auto need = [&](std::size_t n) { return size - i >= n; };
  // std_msgs/Header: seq, stamp (sec, nsec), frame_id; then child_frame_id.
  if (!need(16)) return std::nullopt;
  const std::uint32_t sec = LoadU32(data + 4);
  const std::uint32_t nsec = LoadU32(data + 8);
  const std::uint32_t frame_len = LoadU32(data + 12);
  i = 16;
  if (!need(frame_len)) return std::nullopt;
  if (frame_id) frame_id->assign(reinterpret_cast<const char*>(data + i), frame_len);
  i += frame_len;
  if (!need(4)) return std::nullopt;
  const std::uint32_t child_len = LoadU32(data + i);
  i += 4;
  if (!need(child_len)) return std::nullopt;
  i += child_len;
  if (size - i != 8 * kFixedDoubles) return std::nullopt;  // not exactly one Odometry
  double v[7];
  for (std::size_t k = 0; k < 7; ++k) v[k] = LoadF64(data + i + 8 * k);
  const double qx = v[3], qy = v[4], qz = v[5], qw = v[6];
  OdomSample odom;
  odom.stamp = static_cast<double>(sec) + 1e-9 * static_cast<double>(nsec);
  odom.T_odom_base.x = v[0];
  odom.T_odom_base.y = v[1];
  // The rotation about z of the quaternion; this form does not need it normalized.
  odom.T_odom_base.yaw =
      std::atan2(2.0 * (qw * qz + qx * qy), qw * qw + qx * qx - qy * qy - qz * qz);
  return odom;
}

}  // namespace rackdet
