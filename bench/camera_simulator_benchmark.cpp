// SPDX-License-Identifier: MIT
// The renderer must feed a 1 kHz virtual camera: one default frame (619 × 75) per call.
#include <benchmark/benchmark.h>

#include "kiloservo/sim/camera_simulator.hpp"

namespace kiloservo::sim {
namespace {

void run(benchmark::State& state, const SceneConfig& scene, Vec2 velocity_um_s) {
  auto sim = CameraSimulator::create(scene);
  if (!sim) {
    state.SkipWithError(sim.error().what().c_str());
    return;
  }
  Image image(sim->width(), sim->height());
  std::uint64_t frame = 0;
  for (auto _ : state) {
    const double x = 0.02 * static_cast<double>(frame);  // a new sub-pixel phase each frame
    sim->render({x, 0.0}, velocity_um_s, frame++, image.view());
    benchmark::DoNotOptimize(image.pixels().data());
  }
  state.counters["features"] = static_cast<double>(sim->truth().size());
}

void BM_CameraSimulator_DefaultStill(benchmark::State& state) { run(state, SceneConfig{}, {}); }
void BM_CameraSimulator_DefaultMoving20mmPerS(benchmark::State& state) {
  run(state, SceneConfig{}, {20000.0, 0.0});
}
void BM_CameraSimulator_DefaultDiagonalMotion(benchmark::State& state) {
  run(state, SceneConfig{}, {20000.0, 5000.0});
}
void BM_CameraSimulator_Rotated2Deg(benchmark::State& state) {
  SceneConfig scene;
  scene.camera.rotation_deg = 2.0;
  run(state, scene, {});
}
void BM_CameraSimulator_NoiseAndQuantisationOnly(benchmark::State& state) {
  auto sim = CameraSimulator::create(SceneConfig{});
  Image image(sim->width(), sim->height());
  sim->render_optical({}, {});
  std::uint64_t frame = 0;
  for (auto _ : state) {
    sim->digitise(frame++, image.view());
    benchmark::DoNotOptimize(image.pixels().data());
  }
}

BENCHMARK(BM_CameraSimulator_DefaultStill)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_CameraSimulator_DefaultMoving20mmPerS)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_CameraSimulator_DefaultDiagonalMotion)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_CameraSimulator_Rotated2Deg)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_CameraSimulator_NoiseAndQuantisationOnly)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace kiloservo::sim

BENCHMARK_MAIN();
