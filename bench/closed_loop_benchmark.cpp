// SPDX-License-Identifier: MIT
// The closed loop in simulation against real time: one iteration simulates 0.5 s; the counter
// real_time_factor = simulated / CPU seconds. Beside it, its parts on the same frames: the
// renderer alone (the camera simulator's exact pixel integrals and noise) and the plant alone,
// so the ratio shows what limits the factor.
#include <benchmark/benchmark.h>

#include "kiloservo/control/closed_loop.hpp"
#include "kiloservo/core/image.hpp"
#include "kiloservo/sim/camera_simulator.hpp"
#include "kiloservo/sim/xy_stage.hpp"

namespace {

using namespace kiloservo;

void run_loop(benchmark::State& state, control::LoopMode mode) {
  control::ClosedLoopConfig c;
  c.mode = mode;
  c.duration_s = 0.5;
  for (auto _ : state) {
    auto r = control::run_closed_loop(c);
    benchmark::DoNotOptimize(r);
  }
  state.counters["real_time_factor"] = benchmark::Counter(
      c.duration_s * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

void BM_ClosedLoop_ConstantVelocity(benchmark::State& state) {
  run_loop(state, control::LoopMode::kConstantVelocity);
}
void BM_ClosedLoop_StopAndGo(benchmark::State& state) {
  run_loop(state, control::LoopMode::kStopAndGo);
}

// The renderer alone over the same 500 frames at 20 mm/s.
void BM_ClosedLoop_RenderOnly(benchmark::State& state) {
  auto sim = sim::CameraSimulator::create(sim::SceneConfig{}).value();
  Image image(sim.width(), sim.height());
  for (auto _ : state) {
    for (std::uint64_t k = 0; k < 500; ++k) {
      sim.render({20.0 * static_cast<double>(k), 0.0}, {20000.0, 0.0}, k, image.view());
    }
    benchmark::DoNotOptimize(image.pixels().data());
  }
  state.counters["real_time_factor"] = benchmark::Counter(
      0.5 * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

// The plant alone: 500 frames, two ZOH intervals each.
void BM_ClosedLoop_PlantOnly(benchmark::State& state) {
  auto stage = sim::XyStage::create(sim::StageConfig{}).value();
  for (auto _ : state) {
    stage.reset();
    for (int k = 0; k < 500; ++k) {
      stage.step({1.0, -0.5}, 0.85e-3);
      stage.step({1.0, -0.5}, 0.15e-3);
    }
    benchmark::DoNotOptimize(stage.position_um());
  }
  state.counters["real_time_factor"] = benchmark::Counter(
      0.5 * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

}  // namespace

BENCHMARK(BM_ClosedLoop_ConstantVelocity)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ClosedLoop_StopAndGo)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ClosedLoop_RenderOnly)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ClosedLoop_PlantOnly)->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
