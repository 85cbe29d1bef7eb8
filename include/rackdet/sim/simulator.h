// A realistic 2-D LiDAR simulator: sensor presets, a seeded noise model, scan simulation
// against a RaycastScene, and whole scenarios (docking approaches, aisles, clutter) with
// ground truth. Pure computation: no files, no clocks, no global state.
//
// Determinism: every random draw comes from the std::mt19937_64 passed in (SimulateScan) or
// derived from ScenarioConfig::seed (SimulateScenario), through our own uniform/normal
// transforms (not <random>'s distributions, whose algorithms differ between standard
// libraries). The same inputs give the same scans bit for bit on one platform.
//
// Frames: the scenarios drive the robot's base; the sensor is mounted on it at
// ScenarioConfig::T_base_sensor (default 0 0 0: the sensor frame is the base frame, as
// before mountings existed) and scans at T_world_sensor = T_world_base * T_base_sensor.
//
// Per-beam object ids (`beam_objects`, one int per beam of the scan):
//   >= 0              a true surface return from rack part RackPartObject(rack_index, part)
//                     (raycast.h: rack_index = object / 16, leg = object % 16, 15 = panel);
//                     rack_index is the placed rack's index in the scene (SimulateScenario:
//                     SimFrame::truth_rack_index gives it for each truth rack; 0 is the
//                     target rack in dock-approach, under-rack and docking-run).
//   kBeamClutter (-1) a true surface return from anything else (walls, boxes, people, tables)
//   <= kBeamLookAlike a true surface return from a rack look-alike of the look-alike
//                     scenario: LookAlikeObject(kind) = -16 - kind; the other scenarios
//                     tag their tables, pallets and people as clutter
//   kBeamNoReturn     no point: no echo (inf), dropout, or invalid (nan, below range_min)
//   kBeamArtifact     a point that lies on no surface: a mixed pixel or a spurious return
// "Which points truly lie on the rack's legs": beams with ObjectRackIndex(id) == rack and
// ObjectLegIndex(id) >= 0 (within the range noise).
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "rackdet/core/types.h"
#include "rackdet/sim/raycast.h"

namespace rackdet {

constexpr int kBeamClutter = -1;
constexpr int kBeamNoReturn = -2;
constexpr int kBeamArtifact = -3;

/// What the look-alike scenario places that looks like a rack (object ids above).
enum class LookAlike {
  kPallet,     ///< EUR or US block pallet: 9 blocks, or a solid box when loaded
  kTable,      ///< four legs, spacings unlike (or 10-20 cm off) a rack's
  kChair,      ///< four thin legs 0.38-0.48 m apart
  kShelving,   ///< a row of upright posts
  kCart,       ///< four casters, some with a side panel
  kPerson,     ///< a pair of legs, standing or walking
  kOtherRack,  ///< a rack type's legs on a footprint 15-40 % larger or smaller
};
constexpr int kLookAlikeKinds = 7;
constexpr int kBeamLookAlike = -16;  ///< LookAlikeObject(kPallet); the others below it
inline int LookAlikeObject(LookAlike kind) { return kBeamLookAlike - static_cast<int>(kind); }
/// The look-alike kind of an object id (0 .. kLookAlikeKinds - 1), -1 for anything else.
inline int ObjectLookAlikeKind(int object) {
  const int kind = kBeamLookAlike - object;
  return kind >= 0 && kind < kLookAlikeKinds ? kind : -1;
}

/// The names SensorPreset knows: "tim571", "ust10lx", "r2000".
std::vector<std::string> SensorPresetNames();

/// A preset sensor (centred field of view: angle_min = -FOV/2), or nullopt for an unknown
/// name. tim571: 270 deg, 1/3 deg, 811 beams, 0.05-25 m, 15 Hz; ust10lx: 270 deg, 0.25 deg,
/// 1081 beams, 0.06-30 m, 40 Hz; r2000: 360 deg, 0.1 deg, 3600 beams, 0.1-30 m, 50 Hz.
std::optional<SensorSpec> SensorPreset(const std::string& name);

/// A preset name, or "custom:<fov_deg>,<step_deg>,<beams>,<range_min_m>,<range_max_m>,<hz>"
/// (e.g. "custom:270,0.5,541,0.05,20,25"; angle_min = -fov/2, name "custom"). Throws
/// std::invalid_argument with a message for the user when the text is neither.
SensorSpec ParseSensor(const std::string& text);

/// What the simulated sensor gets wrong. Defaults: a realistic low-cost safety-class LiDAR.
struct NoiseModel {
  double range_sigma = 0.010;               ///< [m] Gaussian range noise, constant part
  double range_sigma_proportional = 0.002;  ///< [-] extra Gaussian sigma per metre of range
  double angle_jitter = 0.0002;             ///< [rad] sigma of each beam's true direction
  double dropout_probability = 0.003;       ///< [-] a beam returns no echo (inf)
  double spurious_probability = 0.001;      ///< [-] a beam returns a short range (dust, glare)
  /// [-] probability that a beam whose footprint straddles a depth edge returns a mixed
  /// pixel: a range between the foreground and the background.
  double mixed_pixel_probability = 0.3;
  double mixed_pixel_min_gap = 0.05;  ///< [m] depth step that makes an edge
  /// [rad] width of a beam's footprint; 0 = one angle increment. Sub-rays at both edges
  /// of the footprint find depth edges.
  double beam_width = 0.0;
  double range_resolution = 0.001;  ///< [m] ranges are reported in steps of this; 0 = exact

  /// No noise at all: exact ranges of the central ray (inf beyond range_max).
  static NoiseModel None();
};

/// One scan of `sensor` at T_world_sensor against `scene` (world frame). Beams whose true
/// range exceeds range_max are inf (no echo); returns closer than range_min are nan
/// (invalid). `beam_objects`, if given, is resized to one id per beam (encoding above).
/// No intensities. Draws from `rng` only when the noise model needs it. The whole revolution
/// is taken at T_world_sensor: no motion distortion within a scan.
Scan SimulateScan(const SensorSpec& sensor, const RaycastScene& scene, const Pose2& T_world_sensor,
                  const NoiseModel& noise, std::mt19937_64& rng, double stamp,
                  std::vector<int>* beam_objects = nullptr);

/// The exact, noise-free scan (NoiseModel::None()); no randomness needed.
Scan SimulateScanExact(const SensorSpec& sensor, const RaycastScene& scene,
                       const Pose2& T_world_sensor, double stamp = 0.0,
                       std::vector<int>* beam_objects = nullptr);

/// How many legs of rack `rack_index` have at least `min_returns` true returns.
int CountVisibleLegs(const std::vector<int>& beam_objects, int rack_index, int min_returns);

/// The beam object ids of the scan's valid beams, in ScanToPoints order: element k belongs
/// to point k of ScanToPoints(scan).
std::vector<int> PointObjects(const Scan& scan, const std::vector<int>& beam_objects);

/// The scenarios SimulateScenario knows: "dock-approach", "under-rack", "aisle",
/// "clutter-negative", "docking-run", "look-alike", "forest".
std::vector<std::string> ScenarioNames();

/// A whole run. The world (racks, walls, clutter, people) is drawn once from the seed; the
/// robot then moves scan after scan at the sensor's rate. People walk (or stand) anywhere
/// but between a rack's legs (25 cm clear of its footprint): nobody stands under a shelf.
///   dock-approach: the target rack with neighbours, walls and clutter; the robot starts
///     3-4 m before the rack with a lateral (+-0.5 m) and heading (+-20 deg) offset, drives a
///     smooth path at 0.3-0.5 m/s, slowing down, enters along the rack's x axis between its
///     legs and stops under it; then, after a short dwell, a new approach from a new start.
///   under-rack: the sensor under the target rack, slow small motions (+-0.1 m, +-8 deg).
///   aisle: a row of racks of every type given, the robot drives along it at ~0.5 m/s.
///   clutter-negative: no rack; tables (leg spacings unlike any rack's), chairs, pallets,
///     walking people, boxes, posts, walls; the robot approaches and enters the tables.
///   docking-run: dock-approach's world, one continuous run with wheel odometry. The base
///     starts 2.5-3.5 m from the target rack's centre before its short side (-x of the
///     rack), with a lateral (+-0.4 m) and a heading (+-15 deg) error, follows a smooth path
///     that aligns with the rack's long (x) axis, drives in between the legs to the lift pose
///     (the base origin at the rack centre, within 1 cm, heading along the rack's x) and
///     stands still there until the scan count is reached (DockingRunScans: 3 s of it).
///     Speed up to 0.4 m/s, 0.15 m/s in under the rack. SimFrame::odom: wheel odometry
///     with a translation scale error (+-3 %), a rotation scale error (+-2 %) and a yaw-rate
///     bias (+-0.2 deg/s while moving), drawn per run from a stream of the seed of its own.
///     The target is world rack 0 and within range all along: truth[0] of every frame.
///   look-alike: a walled warehouse area (18-22 x 11-13 m) full of things that look like
///     racks (LookAlike: pallets, tables, chairs, shelving uprights with a wall or nothing
///     behind, carts, people, racks of other sizes, several of each), with 2-3 real racks
///     (every type given at least once) among them, most with a rack of another size beside
///     them. The robot alternates between head-on approaches, as dock-approach's (from
///     1.8-2.6 m before the face to under a table, a cart or a rack, or to 0.3-0.6 m before
///     a pallet), to a look-alike, then to a real rack, and passes along a lane through the
///     middle at 0.4-0.7 m/s past a real rack; the first approach is to a look-alike. Dock
///     targets stand 1.3-3.2 m beside the lane, anything else anywhere. Only the real racks
///     are truth.
///   forest: the worst case of a detector's cost: a grid of 200 free-standing posts of the
///     racks' leg shapes and sizes (one of each type's legs; jittered +-5 cm, turned at
///     random) at a pitch of 0.5-0.8 m, near the racks' leg spacings, so that four posts
///     often stand where a rack's legs would, with 2-3 racks (the target and any types) among
///     them in a room; the robot approaches the racks one after another as in dock-approach,
///     along corridors kept clear. Only the racks are truth.
struct ScenarioConfig {
  std::string scenario = "dock-approach";
  SensorSpec sensor;  ///< e.g. *SensorPreset("tim571")
  NoiseModel noise;
  std::vector<RackModel> racks;        ///< all known rack types (at least the target)
  std::string target_rack = "rack-a";  ///< rack type docked to / under (dock, under-rack)
  std::uint64_t seed = 1;
  int scans = 300;
  int min_leg_returns = 2;  ///< returns for a leg to count as visible
  /// The sensor's pose on the base (docking-run: e.g. 0.25 0 0, the base's front).
  Pose2 T_base_sensor;
};

struct SimFrame {
  Scan scan;  ///< sensor frame; stamp = index * scan_period
  /// Every rack whose centre is within range_max of the sensor (yaw in (-pi, pi]).
  std::vector<TruthRack> truth;
  std::vector<int> truth_rack_index;  ///< per truth: the rack's index (object ids above)
  std::vector<int> legs_visible;      ///< per truth: CountVisibleLegs(min_leg_returns)
  std::vector<int> beam_objects;      ///< per beam (encoding above)
  Pose2 T_world_sensor;               ///< where the sensor was (the scan's frame)
  Pose2 T_world_base;                 ///< where the robot's base was
  /// docking-run: the wheel odometry samples (50 Hz, T_odom_base, the identity at t = 0)
  /// with stamps in (the previous frame's stamp, this frame's]; the first frame's from
  /// t = 0 on. Empty in the other scenarios.
  std::vector<OdomSample> odom;
};

/// Runs a scenario. Throws std::invalid_argument for an unknown scenario, a target rack
/// not in `racks`, a sensor without beams, or scans < 0.
std::vector<SimFrame> SimulateScenario(const ScenarioConfig& config);

/// The scans docking-run needs with `config`'s seed, sensor and target to arrive at the lift
/// pose and stand still there `dwell` [s]. Throws as SimulateScenario.
int DockingRunScans(const ScenarioConfig& config, double dwell = 3.0);

/// The same frames, handed to `sink` one at a time in order (for long runs that should not
/// be held in memory). Same exceptions, thrown before the first frame.
void SimulateScenario(const ScenarioConfig& config, const std::function<void(SimFrame&&)>& sink);

}  // namespace rackdet
