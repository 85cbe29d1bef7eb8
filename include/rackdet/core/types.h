// The vocabulary every stage of rackdet speaks: scans, poses, rack models, candidates and
// detections. Value types only; no I/O, no threads.
//
// Frames follow ROS REP-103: x forward, y left, angles counter-clockwise positive. A
// transform is named by its frames, T_a_b maps coordinates in frame b into frame a, and
// transforms compose left to right: T_a_c = T_a_b * T_b_c (the paper's eq. (9)).
#pragma once

#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/StdVector>

namespace rackdet {

constexpr double kPi = 3.14159265358979323846;

inline double DegToRad(double deg) { return deg * kPi / 180.0; }
inline double RadToDeg(double rad) { return rad * 180.0 / kPi; }

/// Wraps an angle into (-pi, pi].
inline double WrapAngle(double a) {
  a = std::fmod(a + kPi, 2.0 * kPi);
  if (a <= 0.0) a += 2.0 * kPi;
  return a - kPi;
}

/// Angle difference a - b taken modulo `period` (2*pi for an asymmetric object, pi for a
/// half-turn-symmetric one), in (-period/2, period/2].
inline double AngleDiff(double a, double b, double period = 2.0 * kPi) {
  double d = std::fmod(a - b + period / 2.0, period);
  if (d <= 0.0) d += period;
  return d - period / 2.0;
}

/// A 2-D point; Eigen::Vector2d is 16 bytes and vectorizable on amd64, so containers of
/// it use Eigen's aligned allocator (safe on 32-bit ARM too).
using Point2 = Eigen::Vector2d;
using Points2 = std::vector<Point2, Eigen::aligned_allocator<Point2>>;

/// A rigid transform in SE(2). Named T_a_b: maps points in frame b into frame a.
struct Pose2 {
  double x = 0.0;    ///< [m]
  double y = 0.0;    ///< [m]
  double yaw = 0.0;  ///< [rad]

  Pose2() = default;
  Pose2(double x_, double y_, double yaw_) : x(x_), y(y_), yaw(yaw_) {}

  /// T_a_c = T_a_b * T_b_c.
  Pose2 operator*(const Pose2& o) const {
    const double c = std::cos(yaw), s = std::sin(yaw);
    return {x + c * o.x - s * o.y, y + s * o.x + c * o.y, WrapAngle(yaw + o.yaw)};
  }
  /// p_a = T_a_b * p_b.
  Point2 operator*(const Point2& p) const {
    const double c = std::cos(yaw), s = std::sin(yaw);
    return {x + c * p.x() - s * p.y(), y + s * p.x() + c * p.y()};
  }
  /// T_b_a from T_a_b.
  Pose2 Inverse() const {
    const double c = std::cos(yaw), s = std::sin(yaw);
    return {-c * x - s * y, s * x - c * y, WrapAngle(-yaw)};
  }
};

/// A pose's transform of many points with its sine and cosine taken once: (*this)(p) is
/// T * p, bit for bit (the same arithmetic), without a sincos per point.
struct PointTransform {
  double x, y, c, s;
  explicit PointTransform(const Pose2& T)
      : x(T.x), y(T.y), c(std::cos(T.yaw)), s(std::sin(T.yaw)) {}
  Point2 operator()(const Point2& p) const {
    return {x + c * p.x() - s * p.y(), y + s * p.x() + c * p.y()};
  }
};

/// One 2-D LiDAR revolution, as the sensor reports it (sensor frame, REP-103).
/// Beam i points at angle_min + i * angle_increment.
struct Scan {
  double stamp = 0.0;            ///< [s] time of the first beam
  double angle_min = 0.0;        ///< [rad]
  double angle_increment = 0.0;  ///< [rad], positive counter-clockwise
  double range_min = 0.0;        ///< [m] returns below are invalid (e.g. Hokuyo error codes)
  double range_max = 0.0;        ///< [m] returns above are no echo
  std::vector<float> ranges;     ///< [m]; inf = no echo, nan = invalid
  std::vector<float> intensities;  ///< empty, or one per beam

  double Angle(std::size_t i) const {
    return angle_min + static_cast<double>(i) * angle_increment;
  }
  /// True for a beam that measured a distance: finite and within [range_min, range_max].
  bool IsValid(std::size_t i) const {
    const float r = ranges[i];
    return std::isfinite(r) && r >= range_min && r <= range_max;
  }
};

/// The scan's valid beams as points in the sensor frame. Invalid beams (NaN, inf, outside
/// [range_min, range_max]) are excluded, never turned into points.
Points2 ScanToPoints(const Scan& scan);

/// The scan's valid beams as points in the sensor frame together with their beams, both
/// ways: computed once per scan, so that every stage cutting points (the cascade's window,
/// the ICP's crop, the leg fit) and every stage reading beams (the leg checks) use the same
/// points, and none turns a range into a point again.
struct ScanPoints {
  Points2 points;                  ///< [m] ScanToPoints(scan): the valid beams, in beam order
  std::vector<int> beam;           ///< beam index of points[k], increasing
  std::vector<int> point_of_beam;  ///< per beam of the scan: index into points, -1 if invalid

  /// The point of beam i, which must be valid (point_of_beam[i] >= 0).
  const Point2& AtBeam(std::size_t i) const {
    return points[static_cast<std::size_t>(point_of_beam[i])];
  }

  /// cos and sin of every beam's angle, kept for the next scan of the same geometry (a
  /// sensor's scans all share theirs: a sin and a cos per beam once, not per scan).
  std::vector<double> beam_cos, beam_sin;
  double table_angle_min = 0.0, table_angle_increment = 0.0;
};

/// ScanToPoints with the beam index of each point and the point of each beam.
ScanPoints ScanToBeamPoints(const Scan& scan);
/// The same into *out, whose buffers are reused (no allocation once they are large enough).
void ScanToBeamPoints(const Scan& scan, ScanPoints* out);

/// A wheel-odometry reading: the robot base's pose in its odometry frame, T_odom_base, at
/// `stamp`, as the robot's odometry reports it (a scan log's `odom` line, a ROS
/// nav_msgs/Odometry, the daemon's `odometry` request). Values are as received: readers do
/// not judge them; the tracker counts and ignores NaN, stamps that go back and jumps.
struct OdomSample {
  double stamp = 0.0;  ///< [s]
  Pose2 T_odom_base;
};

/// The fixed geometry of a sensor model (what a `sensor` line of a scan log carries).
struct SensorSpec {
  std::string name;
  double angle_min = 0.0;        ///< [rad]
  double angle_increment = 0.0;  ///< [rad]
  int beam_count = 0;
  double range_min = 0.0;        ///< [m]
  double range_max = 0.0;        ///< [m]
  double scan_period = 0.0;      ///< [s]
};

/// A leg of a rack, in the rack frame.
struct RackLeg {
  enum class Shape { kSquare, kRound };
  Shape shape = Shape::kSquare;
  Point2 center = Point2::Zero();  ///< [m] in the rack frame
  double size = 0.0;  ///< [m] side of a square leg (aligned with the rack axes) or diameter
};

/// A panel (a skirt, a cross bar at scan height) as a segment in the rack frame.
struct RackPanel {
  Point2 a = Point2::Zero();  ///< [m]
  Point2 b = Point2::Zero();  ///< [m]
};

/// A rack: origin at the centre of its footprint, x along its length.
struct RackModel {
  std::string name;
  std::vector<RackLeg> legs;
  std::vector<RackPanel> panels;
  /// Order of rotational symmetry: 1 none, 2 a half turn, 4 a quarter turn. A reported yaw
  /// is meaningful modulo 2*pi / symmetry.
  int symmetry = 1;

  double YawPeriod() const { return 2.0 * kPi / symmetry; }
};

/// A rack's true pose in a scan, as a `truth` line gives it.
struct TruthRack {
  std::string rack;     ///< rack type name
  Pose2 T_sensor_rack;  ///< rack frame in the sensor frame
};

/// A hypothesis of the 1st classifier (template matcher) or of the ROI merge.
struct Candidate {
  int rack_index = 0;   ///< index into the detector's rack list
  Pose2 T_sensor_rack;  ///< coarse pose: a raster cell and a heading step
  double score = 0.0;   ///< eq. (5)
  int heading_index = 0;
  int col = 0, row = 0;  ///< raster cell of the rack origin

  /// Best first; ties broken by the lowest (heading, row, col) so that the order never
  /// depends on threads.
  bool operator<(const Candidate& o) const {
    if (score != o.score) return score > o.score;
    if (heading_index != o.heading_index) return heading_index < o.heading_index;
    if (row != o.row) return row < o.row;
    return col < o.col;
  }
};

/// A rack found in a scan, with the diagnostics of each stage.
struct Detection {
  std::string rack;      ///< rack type name
  Pose2 T_sensor_rack;   ///< refined pose of the rack frame in the sensor frame
  double score = 0.0;    ///< the cascade's confidence (sum of the last stage's margins)
  double match_score = 0.0;  ///< the 1st classifier's eq. (5) score
  double fit_error = 0.0;    ///< [m] RMS point-to-point error of the winning ICP fit
  int reference = -1;        ///< index of the winning reference view, -1 without ICP
  std::string reference_name;
  int icp_iterations = 0;
  int inliers = 0;
  bool converged = false;
  bool leg_fit = false;      ///< the leg fit moved the pose (leg_fit.h); false: the ICP's
  bool range_fit = false;    ///< the pose is the range fit's (range_fit.h)
  int range_beams = 0;       ///< beams the range fit used
  /// [m^2, m rad, rad^2] covariance of (x, y, yaw) of T_sensor_rack: the range fit's (its
  /// inverse Fisher information); zero when the range fit did not apply.
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  /// The beams' log-likelihood ratio for the rack at this pose (beam_verifier.h); 0 when the
  /// verifier did not run.
  double beam_llr = 0.0;

  Pose2 T_rack_sensor() const { return T_sensor_rack.Inverse(); }
};

/// Optional prior for one scan: restrict the search to one rack type and/or a window
/// around a prior pose (the daemon's `set_target`).
struct SearchHint {
  std::string rack;                 ///< empty: every rack type
  std::optional<Pose2> T_sensor_rack;  ///< prior pose
  double radius = 0.5;              ///< [m] search window half-size around the prior
  double yaw_window = 0.35;         ///< [rad] heading window half-size around the prior
};

}  // namespace rackdet
