#include "rackdet/detect/detector.h"

#include <algorithm>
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
    max_legs_ = std::max(max_legs_, p.model.legs.size());
    max_panels_ = std::max(max_panels_, p.model.panels.size());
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

// The working memory of one Detect call. Vectors of one element per ROI are grown, never
// shrunk: their first n elements are this scan's, the others keep their buffers.
struct Detector::Scratch {
  ScanPoints beams;
  BinaryImage image;
  TemplateMatcher::Scratch match;
  std::vector<Candidate> candidates;
  RoiMergeScratch merge;
  std::vector<Roi> rois;
  std::vector<Hypothesis> hypotheses;
  std::vector<SlotScratch> slots;  // one per ROI slot
  ArbitrationScratch arbitration;
  PointStrips strips;  // the cascade's windows are cut from these (BinByX)
};

Detector::ScratchPool::ScratchPool() = default;
Detector::ScratchPool::ScratchPool(const ScratchPool&) {}
Detector::ScratchPool& Detector::ScratchPool::operator=(const ScratchPool&) { return *this; }
Detector::ScratchPool::~ScratchPool() = default;

std::unique_ptr<Detector::Scratch> Detector::ScratchPool::Take() {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (!free_.empty()) {
      std::unique_ptr<Scratch> s = std::move(free_.back());
      free_.pop_back();
      return s;
    }
  }
  return std::make_unique<Scratch>();  // more callers at once than ever before
}

void Detector::ScratchPool::Give(std::unique_ptr<Scratch> scratch) {
  const std::lock_guard<std::mutex> lock(mutex_);
  free_.push_back(std::move(scratch));
}

// Borrows one Scratch from the pool for the duration of a call.
class Detector::Lease {
 public:
  explicit Lease(ScratchPool& pool) : pool_(pool), scratch_(pool.Take()) {}
  Lease(const Lease&) = delete;
  Lease& operator=(const Lease&) = delete;
  ~Lease() { pool_.Give(std::move(scratch_)); }
  Scratch& operator*() const { return *scratch_; }

 private:
  ScratchPool& pool_;
  std::unique_ptr<Scratch> scratch_;
};

DetectionResult Detector::Detect(const Scan& scan, ThreadPool& pool, const SearchHint& hint) const {
  DetectionResult result;
  Detect(scan, pool, hint, &result);
  return result;
}

void Detector::Detect(const Scan& scan, ThreadPool& pool, const SearchHint& hint,
                      DetectionResult* result) const {
  const Lease scratch(scratch_);
  // The scan's points once, with their beams: every stage below cuts from these.
  ScanToBeamPoints(scan, &(*scratch).beams);
  const ScanPoints& beams = (*scratch).beams;
  Run(beams.points, &scan, &beams, pool, hint, *scratch, result);
}

DetectionResult Detector::DetectPoints(const Points2& points, ThreadPool& pool,
                                       const SearchHint& hint) const {
  DetectionResult result;
  DetectPoints(points, pool, hint, &result);
  return result;
}

void Detector::DetectPoints(const Points2& points, ThreadPool& pool, const SearchHint& hint,
                            DetectionResult* result) const {
  const Lease scratch(scratch_);
  Run(points, nullptr, nullptr, pool, hint, *scratch, result);
}

void Detector::FindCandidates(const Points2& points, ThreadPool& pool, const SearchHint& hint,
                              Scratch& scratch, DetectionResult* result) const {
  std::vector<Candidate>& candidates = scratch.candidates;
  candidates.clear();
  // The matchers' bound (the sliding baseline may pass it and grow the buffer).
  candidates.reserve(CandidateBound());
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
    return;
  }
  Rasterize(points, config_.raster, &scratch.image);  // Eq. (4)
  result->raster_ms = MsSince(t0);
  const auto t1 = Clock::now();
  const SearchHint* window = hint.T_sensor_rack ? &hint : nullptr;
  for (int r = 0; r < static_cast<int>(racks_.size()); ++r) {
    if (!Wanted(r, hint)) continue;
    const std::size_t before = candidates.size();
    racks_[static_cast<std::size_t>(r)].matcher.Match(scratch.image, pool, window, &candidates,
                                                      &scratch.match);  // Eq. (5)
    const int max = config_.matcher.max_candidates;
    if (max > 0 && candidates.size() - before >= static_cast<std::size_t>(max))
      ++result->candidate_caps;
  }
  result->match_ms = MsSince(t1);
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

std::size_t Detector::CandidateBound() const {
  return racks_.size() * static_cast<std::size_t>(std::max(0, config_.matcher.max_candidates));
}

void Detector::PrepareSlots(std::size_t points, int pool_size, Scratch& scratch) const {
  // Every slot a scan may use gets its buffers at their bounds now: the slots a scan with
  // more ROIs than any before reaches then do not allocate either.
  const std::size_t slots = static_cast<std::size_t>(std::max(0, config_.merge.max_rois));
  const std::size_t candidates = CandidateBound();
  if (scratch.rois.size() < slots) scratch.rois.resize(slots);
  if (scratch.hypotheses.size() < slots) scratch.hypotheses.resize(slots);
  if (scratch.slots.size() < slots) scratch.slots.resize(slots);
  scratch.merge.sorted.reserve(candidates);
  scratch.merge.kept.reserve(candidates);
  scratch.merge.beyond.reserve(candidates);
  for (Roi& roi : scratch.rois) roi.members.reserve(candidates);
  for (Hypothesis& h : scratch.hypotheses) h.legs.reserve(max_legs_);
  for (SlotScratch& s : scratch.slots) {
    s.leg_fit.Reserve(points, max_legs_);
    s.leg_check.Reserve(max_legs_);
    s.range_fit.Reserve(points, max_legs_, max_panels_);
  }
  scratch.arbitration.Reserve(slots);
  scratch.strips.Reserve(points);
  // The ICP's buffers, one set per task that may run at once.
  for (const Rack& rack : racks_) {
    if (const MultiReferenceIcp* icp = IcpOf(rack)) icp->Reserve(points, pool_size);
  }
}

bool Detector::FitAndWeigh(const RackModel& model, const Scan& scan, RoiVerdict* verdict,
                           Detection* refined, SlotScratch& slot) const {
  refined->range_fit = false;  // not fitted
  refined->range_beams = 0;
  refined->covariance.setZero();
  if (*verdict == RoiVerdict::kDetected && config_.range_fit.enabled) {
    const RangeFitResult fit =
        FitRanges(model, scan, refined->T_sensor_rack, config_.range_fit, &slot.range_fit);
    refined->range_fit = fit.applied;
    refined->range_beams = fit.beams;
    refined->covariance = fit.covariance;
    refined->T_sensor_rack = fit.T_sensor_rack;
  }
  refined->beam_llr = 0.0;  // not weighed
  if (*verdict == RoiVerdict::kDetected && config_.verifier.enabled) {
    const BeamEvidence ev =
        ScoreBeams(model, scan, refined->T_sensor_rack, config_.range_fit.noise,
                   config_.verifier, &slot.range_fit.placed, &slot.range_fit.beams,
                   &slot.range_fit.dirs);
    refined->beam_llr = ev.llr;
    if (config_.verifier.reject && ev.llr < config_.verifier.min_llr)
      *verdict = RoiVerdict::kBeamEvidence;
    return true;
  }
  return false;
}

void Detector::Verify(const Points2& points, const Scan* scan, const ScanPoints* beams,
                      Hypothesis& h, SlotScratch& slot) const {
  RoiOutcome& o = h.outcome;
  o.T_refined = o.T_sensor_rack;
  if (!o.accepted) return;
  const Rack& rack = racks_[static_cast<std::size_t>(o.rack_index)];
  const RackModel& model = rack.pipeline.model;
  const MultiReferenceIcp* icp = IcpOf(rack);
  const bool proposed = scan && config_.method == DetectionMethod::kProposed;
  RoiVerdict verdict = RoiVerdict::kDetected;
  slot.runner_up = IcpResult{};
  RefinePose(model, icp, o, points, config_, &verdict, &h.refined, &slot.leg_fit,
             proposed ? &slot.runner_up : nullptr);  // Eqs. (7)-(9), leg fit
  if (proposed) {
    bool weighed = FitAndWeigh(model, *scan, &verdict, &h.refined, slot);
    // Eq. (8)'s truncated cost can prefer a view that shifts onto something beside the rack
    // (the leg of a rack parked against it): when the beams refute the winner's pose, the
    // runner-up view's pose is refined and weighed the same way, and kept if they accept it.
    if (verdict == RoiVerdict::kBeamEvidence && slot.runner_up.converged && icp != nullptr) {
      Detection& alt = slot.alternative;
      RoiVerdict second = RoiVerdict::kDetected;
      RefineFromFit(model, *icp, slot.runner_up, o, points, config_, &second, &alt,
                    &slot.leg_fit);
      const bool alt_weighed = FitAndWeigh(model, *scan, &second, &alt, slot);
      if (second == RoiVerdict::kDetected) {
        std::swap(h.refined, alt);
        verdict = second;
        weighed = alt_weighed;
      }
    }
    if (weighed) o.beam_llr = h.refined.beam_llr;
  }
  o.T_refined = h.refined.T_sensor_rack;
  o.fit_error = h.refined.fit_error;
  if (verdict == RoiVerdict::kDetected && scan && beams && config_.check_legs) {
    h.evidence =
        CheckLegs(*scan, *beams, model, h.refined.T_sensor_rack, config_.legs, &slot.leg_check);
    verdict = LegVerdict(h.evidence, config_.legs);
  }
  o.verdict = verdict;
  h.ok = verdict == RoiVerdict::kDetected;
  if (h.ok) PlaceLegs(model, h.refined.T_sensor_rack, &h.legs);
}

// What the per-ROI tasks of one Run share: one reference for ParallelFor's std::function,
// which then stores its lambda without allocating.
struct Detector::Stage {
  const Points2& points;
  const Scan* scan;
  const ScanPoints* beams;
  Scratch& scratch;
  bool slid;
};

void Detector::Run(const Points2& points, const Scan* scan, const ScanPoints* beams,
                   ThreadPool& pool, const SearchHint& hint, Scratch& scratch,
                   DetectionResult* result) const {
  result->rois.clear();
  result->candidates = result->accepted = 0;
  result->candidate_caps = result->rois_left_out = 0;
  result->raster_ms = result->match_ms = result->merge_ms = result->cascade_ms = result->icp_ms = 0;
  // 1st classifier (or, for the Traditional Haar baseline, the sliding cascade).
  FindCandidates(points, pool, hint, scratch, result);
  result->candidates = static_cast<int>(scratch.candidates.size());

  // The beams bound the points (of every scan of the sensor, not only this one's valid ones).
  PrepareSlots(scan ? std::max(scan->ranges.size(), points.size()) : points.size(), pool.size(),
               scratch);

  // Merge ROIs: one region per rack hypothesis, with its best pose and its members.
  auto t0 = Clock::now();
  const int n =
      MergeRois(scratch.candidates, config_.merge, yaw_periods_, &scratch.rois, &scratch.merge);
  result->merge_ms = MsSince(t0);
  result->rois_left_out = scratch.merge.left_out;

  // One slot per ROI (PrepareSlots made max_rois of them; more only if the merge made more).
  const std::size_t slots = static_cast<std::size_t>(n);
  result->rois.reserve(std::max(slots, scratch.hypotheses.size()));
  result->detections.reserve(std::max(slots, scratch.hypotheses.size()));
  if (scratch.hypotheses.size() < slots) scratch.hypotheses.resize(slots);
  if (scratch.slots.size() < slots) scratch.slots.resize(slots);
  for (std::size_t i = 0; i < slots; ++i) {
    Hypothesis& h = scratch.hypotheses[i];
    h.outcome = RoiOutcome{};
    h.evidence = LegEvidence{};
    h.legs.clear();
    h.ok = false;
  }

  // 2nd classifier, eq. (6), one slot per ROI. The sliding baseline has already applied it.
  t0 = Clock::now();
  const Stage stage{points, scan, beams, scratch,
                    config_.method == DetectionMethod::kTraditionalHaar};
  if (!stage.slid) BinByX(points, &scratch.strips);
  pool.ParallelFor(n, [this, &stage](int i) {
    const Roi& roi = stage.scratch.rois[static_cast<std::size_t>(i)];
    RoiOutcome& o = stage.scratch.hypotheses[static_cast<std::size_t>(i)].outcome;
    if (stage.slid) {
      o.rack_index = roi.best.rack_index;
      o.T_sensor_rack = roi.best.T_sensor_rack;
      o.cascade_score = roi.best.score;
      o.accepted = true;
    } else {
      o = ClassifyRoi(racks_[static_cast<std::size_t>(roi.best.rack_index)].pipeline.cascade, roi,
                      stage.scratch.strips, config_);
    }
  });
  if (!stage.slid) result->cascade_ms = MsSince(t0);

  // Pose refinement and leg evidence of the accepted ROIs, one slot each.
  t0 = Clock::now();
  pool.ParallelFor(n, [this, &stage](int i) {
    const std::size_t k = static_cast<std::size_t>(i);
    Verify(stage.points, stage.scan, stage.beams, stage.scratch.hypotheses[k],
           stage.scratch.slots[k]);
  });
  result->icp_ms = MsSince(t0);

  // One detection per rack.
  std::optional<double> prior_yaw;
  if (hint.T_sensor_rack) prior_yaw = hint.T_sensor_rack->yaw;
  Arbitrate(scratch.hypotheses.data(), n, config_, yaw_periods_, prior_yaw, &result->detections,
            &scratch.arbitration);
  for (std::size_t i = 0; i < slots; ++i) {
    const Hypothesis& h = scratch.hypotheses[i];
    result->accepted += h.outcome.accepted ? 1 : 0;
    result->rois.push_back(h.outcome);
  }
}

}  // namespace rackdet
