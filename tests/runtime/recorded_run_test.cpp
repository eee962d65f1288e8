// SPDX-License-Identifier: MIT
// The loop on recorded frames with no drive: every frame is servoed, from the first (no stream
// warm-up), the forces are logged but act on nothing, and the encoder follows the recorded motion.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>

#include "kiloservo/camera/file_source.hpp"
#include "kiloservo/io/image_file.hpp"
#include "kiloservo/runtime/runtime.hpp"
#include "kiloservo/sim/camera_simulator.hpp"

namespace kiloservo::runtime {
namespace {

TEST(Runtime, ARecordingIsServoedFromItsFirstFrameAndItsMotionMeasured) {
  const auto dir = std::filesystem::temp_directory_path() / "kiloservo_recorded_run";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  RuntimeConfig rc;
  rc.duration_s = 5.0;
  rc.loop.duration_s = 5.0;
  rc.realtime = {};  // the normal scheduler: nothing here depends on timing
  // A stage already moving at 20 mm/s when the recording starts, fewer frames than a stream's
  // warm-up takes.
  const int frames = 12;
  const double v = 20000.0;
  auto render = sim::CameraSimulator::create(rc.loop.scene).value();
  Image image(rc.loop.scene.camera.width_px, rc.loop.scene.camera.height_px);
  for (int k = 0; k < frames; ++k) {
    render.render({v * k * 1e-3, 0.0}, {v, 0.0}, static_cast<std::uint64_t>(k), image.view());
    char name[32];
    std::snprintf(name, sizeof name, "f%03d.pgm", k);
    ASSERT_TRUE(io::write_image((dir / name).string(), image.view()));
  }
  auto source = camera::FileSource::create((dir / "f*.pgm").string(), 1000.0);
  ASSERT_TRUE(source) << source.error().what();
  auto res = run_runtime(rc, **source, nullptr, nullptr, nullptr);
  ASSERT_TRUE(res) << res.error().what();
  EXPECT_EQ(res->loop.faults, 0u) << res->stop_reason;
  EXPECT_EQ(res->stop_reason, "the recording ended: its 12 frames played");
  ASSERT_EQ(res->loop.frames.size(), static_cast<std::size_t>(frames));
  EXPECT_EQ(res->frames_complete, static_cast<std::uint64_t>(frames));
  // From the first frame on (its position the origin): 20 µm a frame.
  for (int k = 0; k < frames; ++k) {
    const auto& f = res->loop.frames[static_cast<std::size_t>(k)];
    EXPECT_NEAR(f.measured_um.x, v * k * 1e-3, 0.05) << k;
    EXPECT_NEAR(f.measured_um.y, 0.0, 0.05) << k;
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace kiloservo::runtime
