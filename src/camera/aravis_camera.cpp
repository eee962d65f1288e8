// SPDX-License-Identifier: MIT
#include "kiloservo/camera/aravis_camera.hpp"

#include <arv.h>
#include <pthread.h>
#include <sched.h>

#include <atomic>
#include <cstring>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>
#include <vector>

namespace kiloservo::camera {

struct AravisCamera::Impl {
  AravisConfig config;
  ArvCamera* camera = nullptr;
  ArvStream* stream = nullptr;
  ArvBuffer* current = nullptr;
  std::vector<ArvBuffer*> pool;
  // Per buffer (its user data): when the receiving thread closed it, on the host's steady clock.
  std::unique_ptr<std::atomic<double>[]> closed_s;
  SourceCounters counters;
  double period_s = 1e-3;
  double last_exposure_s = 0.0;  // the last frame's (for one without a time stamp)
  double exposure_s = 1e-4;
  bool acquiring = false;
  bool have_last_id = false;
  std::uint64_t last_id = 0;
  double clock_offset_s = std::numeric_limits<double>::infinity();  // host − camera, smallest
  double last_arrival_s = -1.0;  // the last frame's (negative: none yet)
  double due_s = -1.0;           // when the next frame is due to arrive (negative: not known yet)
  std::atomic<int> stream_priority_error{0};  // errno of the receiving thread's priority

  ~Impl() {
    if (acquiring && camera != nullptr) arv_camera_stop_acquisition(camera, nullptr);
    if (stream != nullptr) {
      if (current != nullptr) arv_stream_push_buffer(stream, current);
      g_object_unref(stream);  // frees the buffers it holds
    }
    if (camera != nullptr) g_object_unref(camera);
  }
};

namespace {

// Aravis calls this from its receiving thread: at INIT that thread takes its priority; at
// BUFFER_DONE the buffer's arrival (its last packet, or its giving up) is stamped.
void on_stream_event(void* user_data, ArvStreamCallbackType type, ArvBuffer* buffer) {
  auto* m = static_cast<AravisCamera::Impl*>(user_data);
  if (type == ARV_STREAM_CALLBACK_TYPE_BUFFER_DONE && buffer != nullptr) {
    const void* slot = arv_buffer_get_user_data(buffer);
    if (slot != nullptr) {
      static_cast<std::atomic<double>*>(const_cast<void*>(slot))
          ->store(host_now_s(), std::memory_order_release);
    }
    return;
  }
  if (type != ARV_STREAM_CALLBACK_TYPE_INIT || m->config.stream_fifo_priority <= 0) return;
  sched_param sp{};
  sp.sched_priority = m->config.stream_fifo_priority;
  m->stream_priority_error.store(pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp));
}

std::string take(GError*& error) {
  std::string m = error != nullptr ? error->message : "unknown error";
  g_clear_error(&error);
  return m;
}

// The host's steady clock minus its real-time clock (Aravis stamps arrivals in real time).
double steady_minus_real_s() noexcept {
  const double real = static_cast<double>(g_get_real_time()) * 1e-6;
  return host_now_s() - real;
}

}  // namespace

AravisCamera::AravisCamera(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
AravisCamera::~AravisCamera() = default;

Expected<std::unique_ptr<AravisCamera>> AravisCamera::open(const AravisConfig& cfg) {
  Error errors;
  const std::string name = "aravis:" + cfg.id;
  if (cfg.id.empty()) errors.add("aravis: camera id is empty: give the id arv-tool lists");
  if (cfg.width_px < 1 || cfg.height_px < 1) {
    errors.add(name + ": region " + std::to_string(cfg.width_px) + "×" +
               std::to_string(cfg.height_px) + ": must be at least 1×1");
  }
  if (!(cfg.fps > 0.0))
    errors.add(name + ": frame rate " + std::to_string(cfg.fps) + ": must be > 0");
  if (!(cfg.exposure_us > 0.0) || cfg.exposure_us * 1e-6 * cfg.fps > 1.0) {
    errors.add(name + ": exposure " + std::to_string(cfg.exposure_us) +
               " µs: must be > 0 and within the frame period");
  }
  if (cfg.buffers < 2 || cfg.buffers > 1024) {
    errors.add(name + ": buffers " + std::to_string(cfg.buffers) + ": must be in [2, 1024]");
  }
  if (cfg.packet_size_bytes < 0 || cfg.packet_size_bytes > 65000) {
    errors.add(name + ": packet size " + std::to_string(cfg.packet_size_bytes) +
               ": must be 0 (keep) or in [576, 65000]");
  }
  if (!errors.empty()) return errors;
  auto impl = std::make_unique<Impl>();
  impl->config = cfg;
  GError* e = nullptr;
  impl->camera = arv_camera_new(cfg.id.c_str(), &e);
  if (impl->camera == nullptr) {
    return Error(name + ": cannot open: " + take(e) + " (is it connected and listed by arv-tool?)");
  }
  ArvCamera* c = impl->camera;
  gint sensor_w = 0, sensor_h = 0;
  arv_camera_get_sensor_size(c, &sensor_w, &sensor_h, &e);
  if (e != nullptr) errors.add(name + ": SensorWidth/SensorHeight: " + take(e));
  if (cfg.width_px > sensor_w || cfg.height_px > sensor_h) {
    errors.add(name + ": region " + std::to_string(cfg.width_px) + "×" +
               std::to_string(cfg.height_px) + ": must fit the sensor " + std::to_string(sensor_w) +
               "×" + std::to_string(sensor_h));
  }
  if (!errors.empty()) return errors;
  const int ox = cfg.offset_x_px >= 0 ? cfg.offset_x_px : (sensor_w - cfg.width_px) / 2;
  const int oy = cfg.offset_y_px >= 0 ? cfg.offset_y_px : (sensor_h - cfg.height_px) / 2;
  arv_camera_set_pixel_format(c, ARV_PIXEL_FORMAT_MONO_8, &e);
  if (e != nullptr) errors.add(name + ": PixelFormat = Mono8: " + take(e));
  arv_camera_set_region(c, ox, oy, cfg.width_px, cfg.height_px, &e);
  if (e != nullptr) errors.add(name + ": Width/Height/OffsetX/OffsetY: " + take(e));
  arv_camera_set_acquisition_mode(c, ARV_ACQUISITION_MODE_CONTINUOUS, &e);
  if (e != nullptr) errors.add(name + ": AcquisitionMode = Continuous: " + take(e));
  arv_camera_set_exposure_time(c, cfg.exposure_us, &e);
  if (e != nullptr)
    errors.add(name + ": ExposureTime = " + std::to_string(cfg.exposure_us) + " µs: " + take(e));
  arv_camera_set_frame_rate(c, cfg.fps, &e);
  if (e != nullptr)
    errors.add(name + ": AcquisitionFrameRate = " + std::to_string(cfg.fps) + ": " + take(e));
  if (arv_camera_is_gv_device(c) && cfg.packet_size_bytes > 0) {
    arv_camera_gv_set_packet_size(c, cfg.packet_size_bytes, &e);
    if (e != nullptr)
      errors.add(name + ": GevSCPSPacketSize = " + std::to_string(cfg.packet_size_bytes) + ": " +
                 take(e));
  }
  if (!errors.empty()) return errors;
  // Read back what the camera took.
  gint x = 0, y = 0, w = 0, h = 0;
  arv_camera_get_region(c, &x, &y, &w, &h, &e);
  if (e != nullptr) errors.add(name + ": reading the region back: " + take(e));
  if (w != cfg.width_px || h != cfg.height_px) {
    errors.add(name + ": region: the camera took " + std::to_string(w) + "×" + std::to_string(h) +
               " for " + std::to_string(cfg.width_px) + "×" + std::to_string(cfg.height_px) +
               " (its increment?)");
  }
  const double fps = arv_camera_get_frame_rate(c, &e);
  if (e != nullptr) errors.add(name + ": reading AcquisitionFrameRate back: " + take(e));
  if (std::abs(fps - cfg.fps) > 1e-3 * cfg.fps) {
    errors.add(name + ": frame rate: the camera took " + std::to_string(fps) + " fps for " +
               std::to_string(cfg.fps) + " (its maximum at this region and exposure?)");
  }
  impl->period_s = 1.0 / cfg.fps;
  impl->exposure_s = arv_camera_get_exposure_time(c, nullptr) * 1e-6;
  if (!errors.empty()) return errors;
  return std::unique_ptr<AravisCamera>(new AravisCamera(std::move(impl)));
}

Expected<void> AravisCamera::start() {
  Impl& m = *impl_;
  const std::string name = "aravis:" + m.config.id;
  GError* e = nullptr;
  if (m.stream == nullptr) {
    // The packet-socket ring (PF_PACKET, TPACKET_V3) hands blocks over on a millisecond retire
    // timeout: frames would reach the loop up to several periods late. Plain UDP sockets do not.
    if (arv_camera_is_gv_device(m.camera)) {
      arv_gv_device_set_stream_options(ARV_GV_DEVICE(arv_camera_get_device(m.camera)),
                                       ARV_GV_STREAM_OPTION_PACKET_SOCKET_DISABLED);
    }
    m.stream = arv_camera_create_stream(m.camera, &on_stream_event, &m, &e);
    if (m.stream == nullptr) return Error(name + ": cannot create the stream: " + take(e));
    const auto payload = static_cast<guint>(arv_camera_get_payload(m.camera, &e));
    if (e != nullptr) return Error(name + ": PayloadSize: " + take(e));
    if (ARV_IS_GV_STREAM(m.stream)) {
      // A frame with a missing packet is given up after 1.5 frame periods, not the default 100 ms:
      // the loop predicts across it and must not wait (frame_retention_s, packet_resend).
      const double retention_s =
          m.config.frame_retention_s >= 0.0 ? m.config.frame_retention_s : 1.5 * m.period_s;
      const auto retention_us = static_cast<guint>(std::max(100.0, retention_s * 1e6));
      // The socket holds 16 frames (at least 1 MiB; the kernel caps it at net.core.rmem_max):
      // a receiving thread held off the CPU for a few periods catches up instead of the kernel
      // dropping the packets meanwhile (Aravis' default holds one frame).
      g_object_set(m.stream, "socket-buffer", ARV_GV_STREAM_SOCKET_BUFFER_FIXED,
                   "socket-buffer-size", std::max(1 << 20, 16 * static_cast<gint>(payload)),
                   nullptr);
      // The packet timeout is at least 1 ms: while a frame is open, Aravis' receiving thread
      // polls its socket with that timeout in whole milliseconds, and below 1 ms that is
      // poll(0), a busy loop. On a 2-core host it starved the virtual camera's sending thread:
      // a frame's data packets came after its leader by more than the retention.
      g_object_set(m.stream, "frame-retention", retention_us, "packet-timeout",
                   static_cast<guint>(std::max(1000.0, 0.5 * m.period_s * 1e6)), "packet-resend",
                   m.config.packet_resend ? ARV_GV_STREAM_PACKET_RESEND_ALWAYS
                                          : ARV_GV_STREAM_PACKET_RESEND_NEVER,
                   nullptr);
    }
    m.closed_s =
        std::make_unique<std::atomic<double>[]>(static_cast<std::size_t>(m.config.buffers));
    for (int i = 0; i < m.config.buffers; ++i) {
      m.closed_s[static_cast<std::size_t>(i)].store(-1.0);
      ArvBuffer* b =
          arv_buffer_new_full(payload, nullptr, &m.closed_s[static_cast<std::size_t>(i)], nullptr);
      arv_stream_push_buffer(m.stream, b);
    }
  }
  m.counters = {};
  m.have_last_id = false;
  m.due_s = -1.0;
  arv_camera_start_acquisition(m.camera, &e);
  if (e != nullptr) return Error(name + ": AcquisitionStart: " + take(e));
  m.acquiring = true;
  return {};
}

namespace {

// The next buffer by `deadline_s`, or none. With `poll_s` > 0 and the next frame's arrival
// known (`due_s`), the wait sleeps until `poll_s` before the frame is due and from then polls,
// until half a period after it is due: a frame that arrives meanwhile is taken at once, not a
// thread wake-up later. Then, or without polling, it sleeps until the frame or the deadline.
ArvBuffer* wait_for_buffer(ArvStream* stream, double poll_s, double due_s, double period_s,
                           double deadline_s) noexcept {
  if (poll_s > 0.0 && due_s > 0.0) {
    const double left_s = std::min(due_s - poll_s, deadline_s) - host_now_s();
    if (left_s > 0.0) {
      ArvBuffer* b = arv_stream_timeout_pop_buffer(stream, static_cast<guint64>(left_s * 1e6));
      if (b != nullptr) return b;
    }
    const double until_s = std::min(due_s + 0.5 * period_s, deadline_s);
    do {
      ArvBuffer* b = arv_stream_try_pop_buffer(stream);
      if (b != nullptr) return b;
    } while (host_now_s() < until_s);
  }
  const double left_s = deadline_s - host_now_s();
  return left_s > 0.0 ? arv_stream_timeout_pop_buffer(stream, static_cast<guint64>(left_s * 1e6))
                      : arv_stream_try_pop_buffer(stream);
}

}  // namespace

FrameStatus AravisCamera::next(Frame& frame, double timeout_s) noexcept {
  Impl& m = *impl_;
  if (m.current != nullptr) release();
  if (m.stream == nullptr || !m.acquiring) {
    frame.status = FrameStatus::kClosed;
    return frame.status;
  }
  const double deadline_s = host_now_s() + std::max(0.0, timeout_s);
  ArvBuffer* b = nullptr;
  std::uint64_t id = 0;
  for (;;) {
    b = wait_for_buffer(m.stream, m.config.poll_s, m.due_s, m.period_s, deadline_s);
    if (b == nullptr) {
      ++m.counters.timeouts;
      frame.status = FrameStatus::kTimeout;
      return frame.status;
    }
    id = arv_buffer_get_frame_id(b);
    // A frame older than the last one delivered (an incomplete frame given up after a newer one
    // completed): already counted as lost by the gap, and too late to use.
    // GigE Vision 1 block ids are 16 bits: ids are compared modulo 2^16.
    const std::uint64_t ahead = (id - m.last_id) & 0xFFFFu;
    const bool stale = m.have_last_id && (ahead == 0 || ahead >= 32768);
    if (!stale) break;
    arv_stream_push_buffer(m.stream, b);
  }
  const double popped_s = host_now_s();
  m.current = b;
  const double steady_minus_real = steady_minus_real_s();
  std::uint64_t missed = 0;
  if (m.have_last_id) {
    missed = ((id - m.last_id) & 0xFFFFu) - 1;
    // GigE Vision 1's 16-bit block ids skip 0: 65535 is followed by 1, no frame missed between.
    // (Wider ids, GigE Vision 2's or USB3 Vision's, pass through 0 and grow past 0xFFFF.)
    if (missed > 0 && id < m.last_id && m.last_id <= 0xFFFFu) --missed;
  }
  m.have_last_id = true;
  m.last_id = id;
  missed = std::min<std::uint64_t>(missed, 1000000);
  m.counters.lost += missed;
  frame.missed_before = missed;
  frame.frame_id = id;
  // Arrival: when the receiving thread closed the buffer. Aravis queues a buffer before it calls
  // back, so a stamp not newer than the last frame's is this buffer's previous one: the buffer
  // was closed just now, as it was taken.
  const auto* slot = static_cast<const std::atomic<double>*>(arv_buffer_get_user_data(b));
  const double closed_s = slot != nullptr ? slot->load(std::memory_order_acquire) : -1.0;
  frame.arrival_s = closed_s > m.last_arrival_s ? closed_s : popped_s;
  m.last_arrival_s = frame.arrival_s;
  // The arrivals' early edge: a frame arrives a period after the last, or earlier (the last one
  // came late). It creeps towards arrivals a little later (a camera clock slower than the
  // host's) and starts anew after a gap in time the frame ids do not show (a camera that
  // stalled and resumed on a later slot).
  const double expected_s = m.due_s + static_cast<double>(missed) * m.period_s;
  const double late_s = frame.arrival_s - expected_s;
  m.due_s = (m.due_s < 0.0 || late_s < 0.0 || late_s > 0.5 * m.period_s)
                ? frame.arrival_s
                : expected_s + 0.01 * late_s;
  m.due_s += m.period_s;
  // The leader's host time (its first packet) for the camera clock's offset.
  const double leader_s =
      static_cast<double>(arv_buffer_get_system_timestamp(b)) * 1e-9 + steady_minus_real;
  const double camera_s = static_cast<double>(arv_buffer_get_timestamp(b)) * 1e-9;
  if (camera_s > 0.0 && leader_s > 0.0) {
    m.clock_offset_s = std::min(m.clock_offset_s, leader_s - camera_s);
    frame.exposure_s = camera_s + m.clock_offset_s + 0.5 * m.exposure_s;
  } else {
    // No time stamp (the frame's leader packet was lost): a period per frame id after the last.
    frame.exposure_s = m.last_exposure_s + static_cast<double>(missed + 1) * m.period_s;
  }
  m.last_exposure_s = frame.exposure_s;
  if (arv_buffer_get_status(b) != ARV_BUFFER_STATUS_SUCCESS) {
    ++m.counters.incomplete;
    frame.image = {};
    frame.status = FrameStatus::kIncomplete;
    return frame.status;
  }
  std::size_t size = 0;
  const auto* data = static_cast<const std::uint8_t*>(arv_buffer_get_data(b, &size));
  const int w = arv_buffer_get_image_width(b), h = arv_buffer_get_image_height(b);
  if (data == nullptr || w <= 0 || h <= 0 ||
      size < static_cast<std::size_t>(w) * static_cast<std::size_t>(h)) {
    ++m.counters.incomplete;
    frame.image = {};
    frame.status = FrameStatus::kIncomplete;
    return frame.status;
  }
  frame.image = ConstGrayView(data, w, h);
  ++m.counters.frames;
  frame.status = FrameStatus::kOk;
  return frame.status;
}

void AravisCamera::release() noexcept {
  Impl& m = *impl_;
  if (m.current != nullptr && m.stream != nullptr) arv_stream_push_buffer(m.stream, m.current);
  m.current = nullptr;
}

void AravisCamera::stop() noexcept {
  Impl& m = *impl_;
  release();
  if (m.acquiring) arv_camera_stop_acquisition(m.camera, nullptr);
  m.acquiring = false;
}

SourceCounters AravisCamera::counters() const noexcept { return impl_->counters; }

std::string AravisCamera::stream_warning() const {
  const int e = impl_->stream_priority_error.load();
  if (e == 0) return {};
  return "Aravis' receiving thread: SCHED_FIFO priority " +
         std::to_string(impl_->config.stream_fifo_priority) + " refused: " + std::strerror(e);
}
double AravisCamera::frame_period_s() const noexcept { return impl_->period_s; }

AravisCamera::StreamStatistics AravisCamera::stream_statistics() const noexcept {
  StreamStatistics st;
  ArvStream* s = impl_->stream;
  if (s == nullptr) return st;
  const guint n = arv_stream_get_n_infos(s);
  for (guint i = 0; i < n; ++i) {
    const char* name = arv_stream_get_info_name(s, i);
    if (name == nullptr || arv_stream_get_info_type(s, i) != G_TYPE_UINT64) continue;
    const std::uint64_t v = arv_stream_get_info_uint64(s, i);
    if (std::strcmp(name, "n_missing_packets") == 0) st.missing_packets = v;
    if (std::strcmp(name, "n_resent_packets") == 0) st.resent_packets = v;
    if (std::strcmp(name, "n_completed_buffers") == 0) st.completed = v;
    if (std::strcmp(name, "n_failures") == 0) st.failures = v;
  }
  return st;
}

std::string AravisCamera::describe() const {
  const Impl& m = *impl_;
  std::ostringstream s;
  const char* vendor = arv_camera_get_vendor_name(m.camera, nullptr);
  const char* model = arv_camera_get_model_name(m.camera, nullptr);
  s << (vendor != nullptr ? vendor : "?") << ' ' << (model != nullptr ? model : "?") << ", "
    << m.config.width_px << "×" << m.config.height_px << " Mono8 at "
    << arv_camera_get_frame_rate(m.camera, nullptr) << " fps, exposure "
    << arv_camera_get_exposure_time(m.camera, nullptr) << " µs";
  if (arv_camera_is_gv_device(m.camera)) {
    s << ", packet size " << arv_camera_gv_get_packet_size(m.camera, nullptr) << " B";
  }
  return s.str();
}

}  // namespace kiloservo::camera
