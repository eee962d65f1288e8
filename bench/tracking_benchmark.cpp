// SPDX-License-Identifier: MIT
// Tracking detection against full-frame detection on the same frames of a moving stage (quote
// the ratio): a sequence at 20 mm/s (1 kHz, 100 µs motion blur) rendered once, then cycled; the
// tracker gets the true image shift as its prediction, as the encoder would give it.
//
//   BM_FullDetection_Sequence/619/75       edge-fit on every frame
//   BM_TrackingDetection_Sequence/619/75   windows around the predicted edges, with fallbacks
//   .../640/480                            a full VGA frame of the same pattern
#include <benchmark/benchmark.h>

#include <vector>

#include "kiloservo/detect/tracking_detector.hpp"
#include "kiloservo/sim/camera_simulator.hpp"

namespace {

using namespace kiloservo;

struct Sequence {
  std::vector<Image> frames;
  Vec2 shift_px;  // per frame
};

Sequence rendered(int width, int height) {
  sim::SceneConfig scene;
  scene.camera.width_px = width;
  scene.camera.height_px = height;
  auto simulator = sim::CameraSimulator::create(scene);
  Sequence s;
  const Vec2 v_um_s{20000.0, 0.0};
  s.shift_px = -1e-3 / scene.camera.um_per_px_x * v_um_s;
  if (!simulator) return s;
  // 12 frames per pitch of 240 µm: a sequence of 120 covers every phase and the fallbacks of
  // features entering.
  for (int k = 0; k < 120; ++k) {
    Image image(width, height);
    (void)simulator->render(1e-3 * k * v_um_s, v_um_s, static_cast<std::uint64_t>(k), image.view());
    s.frames.push_back(std::move(image));
  }
  return s;
}

void BM_FullDetection_Sequence(benchmark::State& state) {
  const Sequence s = rendered(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  detect::DetectorConfig config;
  config.max_features = 8192;
  detect::DetectorWorkspace ws(config, s.frames[0].width(), s.frames[0].height());
  std::size_t k = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(detect::detect(s.frames[k].view(), config, ws));
    k = (k + 1) % s.frames.size();
  }
  state.counters["features"] = static_cast<double>(ws.features().size());
}

void BM_TrackingDetection_Sequence(benchmark::State& state) {
  const Sequence s = rendered(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  detect::TrackingConfig config;
  config.detector.max_features = 8192;
  detect::TrackingWorkspace ws(config, s.frames[0].width(), s.frames[0].height());
  std::size_t k = 0;
  (void)detect::track(s.frames[0].view(), {}, config, ws);
  for (auto _ : state) {
    k = (k + 1) % s.frames.size();
    // The wrap back to frame 0 jumps: the prediction is then wrong and the tracker falls back.
    const Vec2 shift = k == 0 ? Vec2{} : s.shift_px;
    benchmark::DoNotOptimize(detect::track(s.frames[k].view(), shift, config, ws));
  }
  const double frames = static_cast<double>(ws.tracked_frames() + ws.full_detections());
  state.counters["full_fraction"] = static_cast<double>(ws.full_detections()) / frames;
  state.counters["features"] = static_cast<double>(ws.features().size());
}

// One frame over and over (cache-hot, no fallbacks): the windows' arithmetic alone.
void BM_TrackingDetection_StillFrame(benchmark::State& state) {
  const Sequence s = rendered(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  detect::TrackingConfig config;
  config.detector.max_features = 8192;
  detect::TrackingWorkspace ws(config, s.frames[0].width(), s.frames[0].height());
  (void)detect::track(s.frames[0].view(), {}, config, ws);
  for (auto _ : state) benchmark::DoNotOptimize(detect::track(s.frames[0].view(), {}, config, ws));
  state.counters["full_detections"] = static_cast<double>(ws.full_detections());
}
void BM_FullDetection_StillFrame(benchmark::State& state) {
  const Sequence s = rendered(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  detect::DetectorConfig config;
  config.max_features = 8192;
  detect::DetectorWorkspace ws(config, s.frames[0].width(), s.frames[0].height());
  for (auto _ : state) benchmark::DoNotOptimize(detect::detect(s.frames[0].view(), config, ws));
}

BENCHMARK(BM_FullDetection_StillFrame)->Args({619, 75});
BENCHMARK(BM_TrackingDetection_StillFrame)->Args({619, 75});
BENCHMARK(BM_FullDetection_Sequence)->Args({619, 75})->Args({640, 480});
BENCHMARK(BM_TrackingDetection_Sequence)->Args({619, 75})->Args({640, 480});

}  // namespace

BENCHMARK_MAIN();
