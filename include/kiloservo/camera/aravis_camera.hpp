// SPDX-License-Identifier: MIT
// AravisCamera: a GigE Vision or USB3 Vision camera through Aravis (the only code that includes
// <arv.h> is src/camera/). Opens a camera by its Aravis id (as `arv-tool-0.8` lists it, e.g.
// "Allied Vision Technologies-02-2142A-06178", or an IP address), sets it up and streams into a
// pool of buffers allocated at start() and re-queued by release().
//
// GenICam features written (SFNC names, as the Prosilica GE680 and most GigE Vision cameras have
// them; a feature a camera lacks is reported, not ignored):
//   Width, Height, OffsetX, OffsetY   region of interest (619 × 75 by default, centred on the
//                                     sensor when the offsets are negative)
//   PixelFormat = Mono8
//   AcquisitionMode = Continuous
//   AcquisitionFrameRate (or AcquisitionFrameRateAbs on Prosilica), through
//   arv_camera_set_frame_rate,
//                                     which also sets TriggerMode = Off for free running
//   ExposureTime (ExposureTimeAbs on Prosilica), through arv_camera_set_exposure_time, µs
//   GevSCPSPacketSize                 packet size in bytes (GigE Vision only; 0 keeps the camera's)
// read: SensorWidth, SensorHeight, PayloadSize. Stream: ArvStream with `buffers` buffers of
// PayloadSize; frame ids and time stamps from the GVSP leader; the stream's own counters give
// the incomplete frames and the id gaps the lost ones.
//
// Time stamps: a camera's time stamp counts on its own clock (GevTimestampTickFrequency). The
// host time of exposure is estimated as camera time + offset, the offset being the smallest
// (system time − camera time) seen so far: it tracks the fastest transport, so exposure-to-command
// latency is a lower bound by the transport's jitter. A TruthSource (the virtual camera) gives
// the exact one.
//
// Missing packets: with packet_resend, Aravis asks the camera to resend them (GVCP PACKETRESEND)
// within the frame retention; stream_statistics() counts missing and resent packets.
//
// Arrival (Frame::arrival_s) is when the receiving thread closed the buffer, its last packet
// in: stamped from the stream's BUFFER_DONE callback. Aravis' own system time stamp is the
// leader's, the frame's first packet; with the camera's time stamp it gives the clock offset.
//
// The stream uses plain UDP sockets, not Aravis' packet-socket ring (whose block retire timeout
// delays frames by milliseconds). With stream_fifo_priority the receiving thread runs SCHED_FIFO
// (set from its own start-up callback); a refusal is a warning in start_warnings(). With poll_s
// the caller's thread polls for each frame from shortly before it is due (the arrivals' early
// edge, a period after the last one's): the frame is taken as it arrives, not a wake-up later.
#pragma once

#include <memory>
#include <string>

#include "kiloservo/camera/frame_source.hpp"

namespace kiloservo::camera {

struct AravisConfig {
  std::string id;  // Aravis device id or IP address
  int width_px = 619, height_px = 75;
  int offset_x_px = -1, offset_y_px = -1;  // negative: centred
  double fps = 1000.0;
  double exposure_us = 100.0;
  int packet_size_bytes = 0;  // 0: keep the camera's
  int buffers = 32;
  int stream_fifo_priority = 0;  // >0: Aravis' receiving thread at this SCHED_FIFO priority
  // GVSP packet resend requests for missing packets (GigE Vision only). Off for a camera that
  // cannot resend: Aravis 0.8's fake camera (the virtual camera) answers none.
  bool packet_resend = true;
  // How long a frame with missing packets is held for them before it is given up (incomplete).
  // Negative: 1.5 frame periods (room for one resend round trip); on loopback without resend,
  // a fraction of a period (the packets of a frame come within ~0.1 ms).
  double frame_retention_s = -1.0;
  // next() polls for the frame from this long before it is due (a period after the arrivals'
  // early edge) until half a period after, rather than sleeping until it arrives: the thread is
  // running when the frame comes instead of being woken, which costs tens of µs on a host without
  // a real-time kernel. The CPU is busy meanwhile. 0: no polling.
  double poll_s = 0.0;
};

class AravisCamera final : public FrameSource {
 public:
  // Opens and configures; every setting that fails is reported.
  static Expected<std::unique_ptr<AravisCamera>> open(const AravisConfig& config);
  ~AravisCamera() override;
  AravisCamera(const AravisCamera&) = delete;
  AravisCamera& operator=(const AravisCamera&) = delete;

  Expected<void> start() override;
  FrameStatus next(Frame& frame, double timeout_s) noexcept override;
  void release() noexcept override;
  void stop() noexcept override;
  [[nodiscard]] SourceCounters counters() const noexcept override;
  [[nodiscard]] double frame_period_s() const noexcept override;
  // The settings as the camera took them (frame rate, exposure, packet size).
  [[nodiscard]] std::string describe() const;
  // What the receiving thread could not get (filled once streaming started).
  [[nodiscard]] std::string stream_warning() const;
  // Aravis' stream counters: packets missing, resent, frames completed / failed.
  struct StreamStatistics {
    std::uint64_t missing_packets = 0, resent_packets = 0, completed = 0, failures = 0;
  };
  [[nodiscard]] StreamStatistics stream_statistics() const noexcept;

  struct Impl;

 private:
  explicit AravisCamera(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace kiloservo::camera
