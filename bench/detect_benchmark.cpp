// SPDX-License-Identifier: MIT
// Speed of the feature detector on whole frames, beside OpenCV's pipeline in the same binary
// (quote the ratio, not the time). OpenCV's pipeline is the one a user would write: Otsu
// threshold, external contours, boundingRect and moments per contour — no sub-pixel edge work.
//
//   BM_FeatureDetector_EdgeFit/619/75      the default scene (16 features)
//   BM_FeatureDetector_Paper/619/75
//   BM_OpenCvPipeline_Contours/619/75
//   .../640/480, .../2048/2048             cost against image size (the pattern tiled over it)
#include <benchmark/benchmark.h>

#include <vector>

#include "kiloservo/detect/feature_detector.hpp"
#include "kiloservo/sim/camera_simulator.hpp"

#ifdef KILOSERVO_HAVE_OPENCV
#include <opencv2/imgproc.hpp>
#endif

namespace {

using namespace kiloservo;

Image rendered_frame(int width, int height) {
  sim::SceneConfig scene;
  scene.camera.width_px = width;
  scene.camera.height_px = height;
  auto simulator = sim::CameraSimulator::create(scene);
  if (!simulator) return Image(width, height);
  Image image(width, height);
  (void)simulator->render({}, {}, 0, image.view());
  return image;
}

void run_detector(benchmark::State& state, detect::Method method) {
  const Image image =
      rendered_frame(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  detect::DetectorConfig config;
  config.method = method;
  config.polarity = detect::Polarity::bright;
  config.max_features = 8192;
  detect::DetectorWorkspace workspace(config, image.width(), image.height());
  (void)detect::detect(image.view(), config, workspace);
  for (auto _ : state) {
    benchmark::DoNotOptimize(detect::detect(image.view(), config, workspace));
    benchmark::ClobberMemory();
  }
  state.counters["features"] = static_cast<double>(workspace.features().size());
  state.SetItemsProcessed(state.iterations() * image.width() * image.height());
}

void BM_FeatureDetector_EdgeFit(benchmark::State& state) {
  run_detector(state, detect::Method::edge_fit);
}
void BM_FeatureDetector_Paper(benchmark::State& state) {
  run_detector(state, detect::Method::paper);
}

void sizes(benchmark::internal::Benchmark* b) {
  b->Args({619, 75})->Args({640, 480})->Args({2048, 2048})->Unit(benchmark::kMicrosecond);
}
BENCHMARK(BM_FeatureDetector_EdgeFit)->Apply(sizes);
BENCHMARK(BM_FeatureDetector_Paper)->Apply(sizes);

#ifdef KILOSERVO_HAVE_OPENCV
void BM_OpenCvPipeline_Contours(benchmark::State& state) {
  const Image image =
      rendered_frame(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  const cv::Mat grey(image.height(), image.width(), CV_8UC1,
                     const_cast<std::uint8_t*>(image.view().data()));
  cv::Mat binary;
  std::vector<std::vector<cv::Point>> contours;
  std::size_t found = 0;
  for (auto _ : state) {
    cv::threshold(grey, binary, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
    cv::findContours(binary, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
    found = 0;
    for (const auto& c : contours) {
      const cv::Rect r = cv::boundingRect(c);
      const cv::Moments m = cv::moments(c);
      benchmark::DoNotOptimize(r);
      benchmark::DoNotOptimize(m);
      ++found;
    }
  }
  state.counters["features"] = static_cast<double>(found);
  state.SetItemsProcessed(state.iterations() * image.width() * image.height());
}
BENCHMARK(BM_OpenCvPipeline_Contours)->Apply(sizes);
#endif

}  // namespace

BENCHMARK_MAIN();
