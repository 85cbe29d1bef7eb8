#include "rackdet/detect/detector.h"

#include <chrono>
#include <cmath>
#include <stdexcept>

#include "rackdet/core/thread_pool.h"
#include "rackdet/detect/raster.h"
#include "rackdet/detect/refinement.h"
#include "rackdet/detect/roi_cascade.h"
#include "rackdet/detect/roi_merge.h"
#include "rackdet/detect/sliding_cascade.h"

namespace rackdet {

namespace {

using Clock = std::chrono::steady_clock;

double MsSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

}  // namespace

Detector::Detector(std::vector<RackPipeline> racks, const DetectorConfig& config)
    : config_(config) {
  if (racks.empty()) throw std::invalid_argument("Detector needs at least one rack type");
  racks_.reserve(racks.size());
  for (std::size_t i = 0; i < racks.size(); ++i) {
    RackPipeline& p = racks[i];
    if (p.cascade.stage_count() == 0) {
      throw std::invalid_argument("rack " + p.model.name + ": the cascade has no stages");
    }
    if (std::abs(p.cascade.resolution() - config.raster.resolution) > 1e-9) {
      throw std::invalid_argument("rack " + p.model.name + ": the cascade was trained at " +
                                  std::to_string(p.cascade.resolution()) +
                                  " m/cell but the raster resolution is " +
                                  std::to_string(config.raster.resolution));
    }
    std::vector<ReferenceView> views = ViewpointReferences(p.references);
    std::vector<ReferenceView> outline = OutlineReferences(p.references);
    if (views.empty()) views.push_back(BuildOutlineReference(p.model));
    if (outline.empty()) outline.push_back(BuildOutlineReference(p.model));
    TemplateMatcher matcher(p.model, static_cast<int>(i), config.raster, config.matcher);
    MultiReferenceIcp multi(std::move(views), config.icp);
    // The outline holds every face, so back-facing pairs are not rejected there: with the
    // rejection on, the outline baseline does worse than the paper's single ICP would.
    IcpConfig outline_config = config.icp;
    outline_config.reject_back_facing = false;
    MultiReferenceIcp single(std::move(outline), outline_config);
    models_.push_back(p.model);
    yaw_periods_.push_back(p.model.YawPeriod());
    racks_.push_back(Rack{std::move(p), std::move(matcher), std::move(multi), std::move(single)});
  }
}

std::vector<std::string> Detector::rack_names() const {
  std::vector<std::string> names;
  for (const RackModel& m : models_) names.push_back(m.name);
  return names;
}

bool Detector::Wanted(int rack_index, const SearchHint& hint) const {
  return hint.rack.empty() || hint.rack == models_[static_cast<std::size_t>(rack_index)].name;
}

DetectionResult Detector::Detect(const Scan& scan, ThreadPool& pool, const SearchHint& hint) const {
  // The scan's points once, with their beams: every stage below cuts from these.
  const ScanPoints beams = ScanToBeamPoints(scan);
  return Run(beams.points, &scan, &beams, pool, hint);
}

DetectionResult Detector::DetectPoints(const Points2& points, ThreadPool& pool,
                                       const SearchHint& hint) const {
  return Run(points, nullptr, nullptr, pool, hint);
}

std::vector<Candidate> Detector::FindCandidates(const Points2& points, ThreadPool& pool,
                                                const SearchHint& hint,
                                                DetectionResult* result) const {
  std::vector<Candidate> candidates;
  const auto t0 = Clock::now();
  if (config_.method == DetectionMethod::kTraditionalHaar) {
    for (int r = 0; r < static_cast<int>(racks_.size()); ++r) {
      if (!Wanted(r, hint)) continue;
      const Rack& rack = racks_[static_cast<std::size_t>(r)];
      const SlidingHeadings headings{rack.matcher.heading_count(), rack.matcher.heading_step()};
      const std::vector<Candidate> c =
          SlideCascade(rack.pipeline.cascade, r, headings, config_.raster, points);
      candidates.insert(candidates.end(), c.begin(), c.end());
    }
    result->cascade_ms = MsSince(t0);
    return candidates;
  }
  const BinaryImage image = Rasterize(points, config_.raster);  // Eq. (4)
  result->raster_ms = MsSince(t0);
  const auto t1 = Clock::now();
  const SearchHint* window = hint.T_sensor_rack ? &hint : nullptr;
  for (int r = 0; r < static_cast<int>(racks_.size()); ++r) {
    if (!Wanted(r, hint)) continue;
    const std::vector<Candidate> c =
        racks_[static_cast<std::size_t>(r)].matcher.Match(image, pool, window);  // Eq. (5)
    candidates.insert(candidates.end(), c.begin(), c.end());
  }
  result->match_ms = MsSince(t1);
  return candidates;
}

const MultiReferenceIcp* Detector::IcpOf(const Rack& rack) const {
  switch (config_.method) {
    case DetectionMethod::kProposed:
      return &rack.multi_icp;
    case DetectionMethod::kFHaarSingleIcp:
      return &rack.single_icp;
    case DetectionMethod::kTraditionalHaar:
    case DetectionMethod::kFHaar:
      return nullptr;
  }
  return nullptr;
}

void Detector::Verify(const Points2& points, const Scan* scan, const ScanPoints* beams,
                      Hypothesis& h) const {
  RoiOutcome& o = h.outcome;
  o.T_refined = o.T_sensor_rack;
  if (!o.accepted) return;
  const Rack& rack = racks_[static_cast<std::size_t>(o.rack_index)];
  const RackModel& model = rack.pipeline.model;
  RoiVerdict verdict = RoiVerdict::kDetected;
  h.refined =
      RefinePose(model, IcpOf(rack), o, points, config_, &verdict);  // Eqs. (7)-(9), leg fit
  o.T_refined = h.refined.T_sensor_rack;
  o.fit_error = h.refined.fit_error;
  if (verdict == RoiVerdict::kDetected && scan && beams && config_.check_legs) {
    h.evidence = CheckLegs(*scan, *beams, model, h.refined.T_sensor_rack, config_.legs);
    verdict = LegVerdict(h.evidence, config_.legs);
  }
  o.verdict = verdict;
  h.ok = verdict == RoiVerdict::kDetected;
  if (h.ok) h.legs = PlaceLegs(model, h.refined.T_sensor_rack);
}

DetectionResult Detector::Run(const Points2& points, const Scan* scan, const ScanPoints* beams,
                              ThreadPool& pool, const SearchHint& hint) const {
  DetectionResult result;
  // 1st classifier (or, for the Traditional Haar baseline, the sliding cascade).
  const std::vector<Candidate> candidates = FindCandidates(points, pool, hint, &result);
  result.candidates = static_cast<int>(candidates.size());

  // Merge ROIs: one region per rack hypothesis, with its best pose and its members.
  auto t0 = Clock::now();
  const std::vector<Roi> rois = MergeRois(candidates, config_.merge, yaw_periods_);
  result.merge_ms = MsSince(t0);

  // 2nd classifier, eq. (6), one slot per ROI. The sliding baseline has already applied it.
  t0 = Clock::now();
  const int n = static_cast<int>(rois.size());
  std::vector<Hypothesis> hypotheses(rois.size());
  const bool slid = config_.method == DetectionMethod::kTraditionalHaar;
  pool.ParallelFor(n, [&](int i) {
    const Roi& roi = rois[static_cast<std::size_t>(i)];
    RoiOutcome& o = hypotheses[static_cast<std::size_t>(i)].outcome;
    if (slid) {
      o.rack_index = roi.best.rack_index;
      o.T_sensor_rack = roi.best.T_sensor_rack;
      o.cascade_score = roi.best.score;
      o.accepted = true;
    } else {
      o = ClassifyRoi(racks_[static_cast<std::size_t>(roi.best.rack_index)].pipeline.cascade, roi,
                      points, config_);
    }
  });
  if (!slid) result.cascade_ms = MsSince(t0);

  // Pose refinement and leg evidence of the accepted ROIs, one slot each.
  t0 = Clock::now();
  pool.ParallelFor(
      n, [&](int i) { Verify(points, scan, beams, hypotheses[static_cast<std::size_t>(i)]); });
  result.icp_ms = MsSince(t0);

  // One detection per rack.
  std::optional<double> prior_yaw;
  if (hint.T_sensor_rack) prior_yaw = hint.T_sensor_rack->yaw;
  result.detections = Arbitrate(hypotheses, config_, yaw_periods_, prior_yaw);
  for (const Hypothesis& h : hypotheses) {
    result.accepted += h.outcome.accepted ? 1 : 0;
    result.rois.push_back(h.outcome);
  }
  return result;
}

}  // namespace rackdet
