// SVG pictures: the one a person looks at when something is wrong (a scan with its truth
// and its detections), and a minimal line plot for PR/ROC curves. Pure string building;
// only WriteSvgFile touches the disk.
//
// A scan picture is drawn in the sensor frame (REP-103) with x forward drawn UP the page and
// y left drawn to the LEFT, the sensor at the centre; the legend says so. Truth racks are
// green and dashed, detections red and solid, each with its outline, legs, x-axis arrow and
// label. A metric grid with a scale bar gives the size.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "rackdet/core/types.h"

namespace rackdet {

/// A rack to draw: its model (legs, panels, footprint) at a pose in the sensor frame.
struct SvgRack {
  const RackModel* model = nullptr;  ///< not owned; nullptr draws only the frame and label
  Pose2 T_sensor_rack;
  std::string label;  ///< e.g. "rack-a" for truth, "rack-a 0.87" for a detection
};

struct ScanPicture {
  std::string title;
  Points2 points;  ///< [m] the scan's valid points, sensor frame
  std::vector<SvgRack> truth, detections;
  double half_extent_m = 0.0;  ///< [m] half the side of the view; 0 fits everything drawn
  Points2 extra_points;        ///< [m] drawn on top, e.g. ICP inliers
  std::string extra_points_label = "extra points";
  /// [rad] the sensor's field of view, drawn as a wedge when fov_max > fov_min.
  double fov_min = 0.0, fov_max = 0.0;
  int size_px = 800;  ///< side of the square plot area
};

/// The picture as a complete SVG document. Points outside the view are left out (and
/// counted in the legend); racks are clipped to the view.
std::string RenderScanSvg(const ScanPicture& picture);

/// One named curve of (x, y) points, drawn in order.
using PlotSeries = std::pair<std::string, std::vector<std::pair<double, double>>>;

/// A line plot of one or more curves with axes, ticks, labels and a legend. When every
/// value lies in [0, 1] both axes span exactly [0, 1] (PR and ROC curves compare at a
/// glance); otherwise they span the data, widened to whole ticks. Non-finite points are
/// skipped.
std::string RenderLinePlotSvg(const std::string& title, const std::string& xlabel,
                              const std::string& ylabel, const std::vector<PlotSeries>& series);

/// Writes `svg` to `path`; throws std::runtime_error naming the path on failure.
void WriteSvgFile(const std::string& path, const std::string& svg);

/// `text` with &, <, >, " and ' escaped for XML text and attribute values.
std::string XmlEscape(const std::string& text);

}  // namespace rackdet
