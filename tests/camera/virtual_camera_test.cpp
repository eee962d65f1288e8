// SPDX-License-Identifier: MIT
// The virtual GigE Vision camera, read through the real Aravis path on loopback.
#include "kiloservo/camera/virtual_camera.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "kiloservo/camera/aravis_camera.hpp"
#include "kiloservo/sim/camera_simulator.hpp"

namespace kiloservo::camera {
namespace {

AravisConfig client(const VirtualCamera& vc, const sim::SceneConfig& scene) {
  AravisConfig ac;
  ac.id = vc.address();
  ac.width_px = scene.camera.width_px;
  ac.height_px = scene.camera.height_px;
  ac.offset_x_px = 0;
  ac.offset_y_px = 0;
  ac.fps = 200.0;
  ac.exposure_us = scene.camera.exposure_s * 1e6;
  ac.packet_size_bytes = 8192;
  return ac;
}

TEST(VirtualCamera, ServesRenderedFramesOverGigEVisionWithTheirTruth) {
  VirtualCameraConfig vcc;
  vcc.interface_address = "127.0.0.1";
  vcc.serial = "KST1";
  auto vc = VirtualCamera::create(vcc);
  ASSERT_TRUE(vc) << vc.error().what();
  EXPECT_EQ((*vc)->device_id(), "Aravis-Fake-KST1");
  auto cam = AravisCamera::open(client(**vc, vcc.scene));
  ASSERT_TRUE(cam) << cam.error().what();
  ASSERT_TRUE((*cam)->start());
  auto reference = sim::CameraSimulator::create(vcc.scene);
  ASSERT_TRUE(reference);
  Image expected(vcc.scene.camera.width_px, vcc.scene.camera.height_px);
  int complete = 0, with_truth = 0, identical = 0, on_grid = 0;
  std::string off_grid;  // the periods between exposures that are not whole
  double last_exposure = 0.0, last_arrival = 0.0;
  Frame f;
  for (int i = 0; i < 100; ++i) {
    const FrameStatus s = (*cam)->next(f, 1.0);
    const double returned = host_now_s();
    if (s == FrameStatus::kTimeout) continue;
    ASSERT_NE(s, FrameStatus::kClosed);
    // Arrival: the buffer closed by the receiving thread, this frame's and not a stamp of the
    // buffer's last use, before next() gave it.
    EXPECT_GT(f.arrival_s, last_arrival);
    EXPECT_LE(f.arrival_s, returned);
    last_arrival = f.arrival_s;
    if (s == FrameStatus::kOk) {
      ++complete;
      ASSERT_EQ(f.image.width(), vcc.scene.camera.width_px);
      ASSERT_EQ(f.image.height(), vcc.scene.camera.height_px);
      ExposureTruth t;
      if ((*vc)->truth(f.frame_id, t)) {
        ++with_truth;
        // The stage is at rest at the origin: the frame is the renderer's, noise stream and all.
        reference->render(t.stage_um, t.velocity_um_s, f.frame_id, expected.view());
        bool same = true;
        for (int y = 0; y < f.image.height() && same; ++y) {
          for (int x = 0; x < f.image.width(); ++x) {
            if (f.image(x, y) != expected.view()(x, y)) {
              same = false;
              break;
            }
          }
        }
        identical += same ? 1 : 0;
        EXPECT_LE(t.exposure_s, f.arrival_s + 1e-4);
        // Exposures on the camera's timer: whole periods apart, however late its thread woke.
        if (last_exposure > 0.0) {
          const double periods = (t.exposure_s - last_exposure) * vcc.scene.camera.fps;
          EXPECT_GE(periods, 0.5);
          if (std::abs(periods - std::round(periods)) < 2e-3) {
            ++on_grid;
          } else {
            off_grid += " " + std::to_string(periods);
          }
        }
        last_exposure = t.exposure_s;
      }
    }
    (*cam)->release();
  }
  (*cam)->stop();
  EXPECT_GE(complete, 80);
  EXPECT_GE(with_truth, complete - 2);
  EXPECT_EQ(identical, with_truth);
  EXPECT_EQ(on_grid, with_truth - 1) << "periods off the grid:" << off_grid;
  EXPECT_EQ((*cam)->counters().frames, static_cast<std::uint64_t>(complete));
}

// Polling for the frames from shortly before each is due (AravisConfig::poll_s): every frame
// comes, in order, each given after it arrived; and a wait for a frame that does not come (the
// camera stopped) still ends at its timeout, polling or not.
TEST(VirtualCamera, PollingBeforeEachFrameIsDueLosesNone) {
  VirtualCameraConfig vcc;
  vcc.serial = "KST3";
  auto vc = VirtualCamera::create(vcc);  // on loopback, the default interface
  ASSERT_TRUE(vc) << vc.error().what();
  AravisConfig ac = client(**vc, vcc.scene);
  ac.poll_s = 150e-6;
  auto cam = AravisCamera::open(ac);
  ASSERT_TRUE(cam) << cam.error().what();
  ASSERT_TRUE((*cam)->start());
  int complete = 0, in_order = 0;
  bool have_last = false;
  std::uint64_t last_id = 0;
  double last_arrival = 0.0;
  Frame f;
  for (int i = 0; i < 200; ++i) {
    const FrameStatus s = (*cam)->next(f, 1.0);
    const double returned = host_now_s();
    ASSERT_NE(s, FrameStatus::kClosed);
    if (s == FrameStatus::kTimeout) continue;
    EXPECT_GT(f.arrival_s, last_arrival);
    EXPECT_LE(f.arrival_s, returned);
    last_arrival = f.arrival_s;
    // The next id after those missed; GigE Vision 1's 16-bit block ids skip 0.
    std::uint64_t next = last_id + 1 + f.missed_before;
    if (next > 0xFFFFu) next -= 0xFFFFu;
    if (have_last && f.frame_id == next) ++in_order;
    have_last = true;
    last_id = f.frame_id;
    complete += s == FrameStatus::kOk ? 1 : 0;
    (*cam)->release();
  }
  EXPECT_GE(complete, 190);
  EXPECT_EQ(in_order, complete - 1);
  EXPECT_LE((*cam)->counters().lost, 10u);
  (*vc)->stall_for(1.0);  // the camera silent for a while: each wait ends at its timeout
  int timeouts = 0;
  for (int i = 0; i < 5; ++i) {
    const double t0 = host_now_s();
    const FrameStatus s = (*cam)->next(f, 0.02);
    if (s == FrameStatus::kTimeout) {
      ++timeouts;
      EXPECT_GE(host_now_s() - t0, 0.02);
      EXPECT_LT(host_now_s() - t0, 0.5);
    }
  }
  (*cam)->stop();
  EXPECT_GE(timeouts, 4);  // a frame already on its way may still come
}

TEST(VirtualCamera, PacketLossMakesIncompleteFramesThatAreFlagged) {
  VirtualCameraConfig vcc;
  vcc.interface_address = "127.0.0.1";
  vcc.serial = "KST2";
  vcc.packet_loss = 0.2;
  auto vc = VirtualCamera::create(vcc);
  ASSERT_TRUE(vc) << vc.error().what();
  auto cam = AravisCamera::open(client(**vc, vcc.scene));
  ASSERT_TRUE(cam) << cam.error().what();
  ASSERT_TRUE((*cam)->start());
  Frame f;
  int incomplete = 0;
  for (int i = 0; i < 150; ++i) {
    const FrameStatus s = (*cam)->next(f, 0.5);
    if (s == FrameStatus::kIncomplete) {
      ++incomplete;
      EXPECT_TRUE(f.image.empty());
    }
    (*cam)->release();
  }
  (*cam)->stop();
  const auto c = (*cam)->counters();
  EXPECT_GT(incomplete + static_cast<int>(c.lost), 10);
  EXPECT_EQ(c.incomplete, static_cast<std::uint64_t>(incomplete));
}

TEST(VirtualCamera, RejectsBadSettingsNamingThem) {
  VirtualCameraConfig vcc;
  vcc.packet_loss = 0.9;
  vcc.interface_address = "not-an-address";
  auto vc = VirtualCamera::create(vcc);
  ASSERT_FALSE(vc);
  const std::string m = vc.error().what();
  EXPECT_NE(m.find("packet loss"), std::string::npos) << m;
  EXPECT_NE(m.find("not-an-address"), std::string::npos) << m;
}

TEST(AravisCamera, AMissingCameraIsAClearError) {
  AravisConfig ac;
  ac.id = "kiloservo-no-such-camera";
  auto cam = AravisCamera::open(ac);
  ASSERT_FALSE(cam);
  EXPECT_NE(cam.error().what().find("cannot open"), std::string::npos);
}

}  // namespace
}  // namespace kiloservo::camera
