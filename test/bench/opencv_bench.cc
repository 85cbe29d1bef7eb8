// Does OpenCV do rackdet's image work faster? The two dense image operations the design
// could give it, each against ours on the same data (the results are checked equal first):
//  - the Traditional-Haar baseline's summed-area table of one heading's occupancy grid
//    (SummedAreaTable, sliding_cascade.h) against cv::integral;
//  - a 3 x 3 dilation of the matcher's raster by one cell (its hit tolerance) against
//    cv::dilate: ours marks the neighbourhood of each occupied cell only.
// README ("OpenCV") gives the figures and the decision.
//   build/host-release/rackdet_opencv_bench --benchmark_repetitions=5
#include <benchmark/benchmark.h>

#include <cstdint>
#include <cstdlib>
#include <random>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "rackdet/detect/sliding_cascade.h"

namespace {

// The baseline's grid for the default raster (4 m half extent, 0.0528 m cells: the rotated
// square's circumscribed square plus a window), and a scan's worth of occupied cells.
constexpr int kGrid = 240;
constexpr int kRaster = 152;
constexpr int kOccupied = 600;

std::vector<std::uint8_t> RandomOccupancy(int width, int height, int border) {
  std::mt19937 rng(42);
  std::vector<std::uint8_t> cells(static_cast<std::size_t>(width) * height, 0);
  std::uniform_int_distribution<int> col(border, width - 1 - border), row(border, height - 1 - border);
  for (int i = 0; i < kOccupied; ++i) cells[static_cast<std::size_t>(row(rng)) * width + col(rng)] = 1;
  return cells;
}

std::vector<std::uint8_t> OurDilate(const std::vector<std::uint8_t>& image, int width, int height) {
  std::vector<std::uint8_t> out(image.size(), 0);
  for (int row = 1; row + 1 < height; ++row) {
    for (int col = 1; col + 1 < width; ++col) {
      if (image[static_cast<std::size_t>(row) * width + col] == 0) continue;
      for (int y = row - 1; y <= row + 1; ++y) {
        for (int x = col - 1; x <= col + 1; ++x) out[static_cast<std::size_t>(y) * width + x] = 1;
      }
    }
  }
  return out;
}

void CheckEqual(bool equal, const char* what) {
  if (!equal) {
    std::fprintf(stderr, "opencv_bench: %s differs from OpenCV's result\n", what);
    std::exit(1);
  }
}

void BM_SummedAreaTableOurs(benchmark::State& state) {
  const std::vector<std::uint8_t> occ = RandomOccupancy(kGrid, kGrid, 0);
  for (auto _ : state) benchmark::DoNotOptimize(rackdet::SummedAreaTable(occ, kGrid));
}
BENCHMARK(BM_SummedAreaTableOurs);

void BM_SummedAreaTableOpenCv(benchmark::State& state) {
  std::vector<std::uint8_t> occ = RandomOccupancy(kGrid, kGrid, 0);
  const cv::Mat image(kGrid, kGrid, CV_8U, occ.data());
  cv::Mat sat;
  cv::integral(image, sat, CV_32S);
  const std::vector<std::int32_t> ours = rackdet::SummedAreaTable(occ, kGrid);
  CheckEqual(std::equal(ours.begin(), ours.end(), sat.ptr<std::int32_t>(0)), "SummedAreaTable");
  for (auto _ : state) {
    cv::integral(image, sat, CV_32S);  // as the baseline would: a new table per heading
    benchmark::DoNotOptimize(sat.data);
  }
}
BENCHMARK(BM_SummedAreaTableOpenCv);

void BM_DilateOurs(benchmark::State& state) {
  const std::vector<std::uint8_t> image = RandomOccupancy(kRaster, kRaster, 1);
  for (auto _ : state) benchmark::DoNotOptimize(OurDilate(image, kRaster, kRaster));
}
BENCHMARK(BM_DilateOurs);

void BM_DilateOpenCv(benchmark::State& state) {
  std::vector<std::uint8_t> image = RandomOccupancy(kRaster, kRaster, 1);
  const cv::Mat in(kRaster, kRaster, CV_8U, image.data());
  const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_RECT, {3, 3});
  cv::Mat out;
  cv::dilate(in, out, kernel);
  const std::vector<std::uint8_t> ours = OurDilate(image, kRaster, kRaster);
  CheckEqual(std::equal(ours.begin(), ours.end(), out.ptr<std::uint8_t>(0)), "dilation");
  for (auto _ : state) {
    cv::dilate(in, out, kernel);
    benchmark::DoNotOptimize(out.data);
  }
}
BENCHMARK(BM_DilateOpenCv);

}  // namespace

BENCHMARK_MAIN();
