// SPDX-License-Identifier: MIT
#include "kiloservo/camera/virtual_camera.hpp"

#include <arpa/inet.h>
#include <arv.h>
#include <netinet/in.h>
#include <pthread.h>
#include <sched.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <optional>
#include <thread>

#include "kiloservo/sim/camera_simulator.hpp"

namespace kiloservo::camera {

namespace {

// Aravis' slots are on the real-time clock (g_get_real_time), the truth on the host clock. The
// offset between the two is constant but for a step of the real-time clock (the kernel's time
// keeping runs both at one rate), so it is measured once, as the narrowest of a few brackets of a
// real-time reading between two host readings, and every exposure is then on the one grid. Each
// reading's own bracket would move it by its width (a preemption, or a clock read that traps to a
// hypervisor, widens that to microseconds). A bracket that excludes the offset by more than
// kStepS means the real-time clock was set: it is measured again.
class RealClock {
 public:
  RealClock() noexcept { measure(); }

  std::uint64_t now_us() noexcept {
    const Reading r = read();
    if (std::abs(r.offset_s - offset_s_) > r.half_s + half_s_ + kStepS) measure();
    return r.real_us;
  }
  // The host clock's time at a real-time clock's microsecond.
  [[nodiscard]] double to_host_s(std::uint64_t real_us) const noexcept {
    return offset_s_ + since_base_s(real_us);
  }

 private:
  static constexpr double kStepS = 50e-6;
  struct Reading {
    std::uint64_t real_us;
    double offset_s, half_s;
  };
  Reading read() const noexcept {
    const double h0 = host_now_s();
    const auto real_us = static_cast<std::uint64_t>(g_get_real_time());
    const double h1 = host_now_s();
    // The reading is the microsecond, truncated: the clock read it up to 1 us later.
    return {real_us, 0.5 * (h0 + h1) - since_base_s(real_us) - 0.5e-6, 0.5 * (h1 - h0) + 0.5e-6};
  }
  void measure() noexcept {
    base_us_ = static_cast<std::uint64_t>(g_get_real_time());
    half_s_ = std::numeric_limits<double>::infinity();
    for (int i = 0; i < 16; ++i) {
      const Reading r = read();
      if (r.half_s < half_s_) {
        offset_s_ = r.offset_s;
        half_s_ = r.half_s;
      }
    }
  }
  // Seconds from the measurement (small numbers: a double keeps sub-nanoseconds in them).
  [[nodiscard]] double since_base_s(std::uint64_t real_us) const noexcept {
    return 1e-6 * static_cast<double>(static_cast<std::int64_t>(real_us - base_us_));
  }
  std::uint64_t base_us_ = 0;
  double offset_s_ = 0.0, half_s_ = 0.0;
};

}  // namespace

struct VirtualCamera::Impl {
  VirtualCamera* owner = nullptr;
  ArvGvFakeCamera* fake = nullptr;
  std::optional<sim::CameraSimulator> renderer;
  Image scratch;  // for a region other than the scene's
  bool priority_set = false;
  std::atomic<double> last_render_s{0.0};
  double last_exposure_s = 0.0;
  RealClock real_clock;
  std::atomic<bool> kicker_stop{false};
  std::thread kicker;
  int kick_socket = -1;

  ~Impl() {
    stop_kicker();
    if (fake != nullptr) g_object_unref(fake);
  }

  // Aravis 0.8's fake-camera thread computes its poll timeout as (next slot − now) in unsigned
  // arithmetic: when the slot begins between its loop's check and that computation (a race it
  // runs every frame at 1000 fps, and that any preemption there widens), the difference wraps
  // and the thread sleeps the poll's 100 ms clamp, unless a GVCP packet wakes it. The kicker
  // sends it a GVCP register read (the version register: no side effect) when no frame was
  // rendered for 1.2 periods while streaming: the camera's frames resume within ~1.5 periods
  // instead of 100 ms. Counted in kicks(), with those that find the thread merely late
  // (harmless); a real camera has no such thread and needs none.
  void start_kicker(const std::string& address, int fifo_priority) {
    kick_socket = socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK, 0);
    if (kick_socket < 0) return;
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_port = htons(3956);
    if (inet_pton(AF_INET, address.c_str(), &to.sin_addr) != 1) return;
    kicker = std::thread([this, to, fifo_priority] {
      if (fifo_priority > 0) {
        sched_param sp{};
        sp.sched_priority = fifo_priority;
        pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);  // refused: it runs as it is
      }
      // GVCP READREG_CMD (0x0080) of register 0x0000, packet id 1, no acknowledge asked.
      const unsigned char cmd[12] = {0x42, 0x00, 0x00, 0x80, 0x00, 0x04,
                                     0x00, 0x01, 0x00, 0x00, 0x00, 0x00};
      unsigned char sink[64];
      double last_kick_s = 0.0;
      while (!kicker_stop.load(std::memory_order_relaxed)) {
        timespec ts{0, 250000};
        nanosleep(&ts, nullptr);
        while (recv(kick_socket, sink, sizeof sink, MSG_DONTWAIT) > 0) {
        }
        const double last = last_render_s.load(std::memory_order_relaxed);
        guint32 period_us = 0;
        arv_fake_camera_read_register(arv_gv_fake_camera_get_fake_camera(fake),
                                      ARV_FAKE_CAMERA_REGISTER_ACQUISITION_FRAME_PERIOD_US,
                                      &period_us);
        const double period = 1e-6 * period_us, now = host_now_s();
        // A kick that comes early only wakes the thread's poll, which polls on: harmless.
        if (last <= 0.0 || period <= 0.0 || now - last < 1.2 * period ||
            now - last > 1.0 /* not streaming */ || now - last_kick_s < period) {
          continue;
        }
        sendto(kick_socket, cmd, sizeof cmd, 0, reinterpret_cast<const sockaddr*>(&to), sizeof to);
        last_kick_s = now;
        owner->kicks_.fetch_add(1, std::memory_order_relaxed);
      }
    });
  }

  void stop_kicker() noexcept {
    kicker_stop.store(true);
    if (kicker.joinable()) kicker.join();
    if (kick_socket >= 0) close(kick_socket);
    kick_socket = -1;
  }

  static void fill(ArvBuffer* buffer, void* data, guint32 /*exposure_us*/, guint32 /*gain*/,
                   ArvPixelFormat pixel_format) {
    static_cast<Impl*>(data)->render(buffer, pixel_format);
  }

  void render(ArvBuffer* buffer, ArvPixelFormat pixel_format) noexcept {
    std::size_t size = 0;
    auto* out = static_cast<std::uint8_t*>(const_cast<void*>(arv_buffer_get_data(buffer, &size)));
    // The region the client set, from the camera's registers (the buffer's own image fields are
    // filled in only after this callback).
    guint32 rw = 0, rh = 0;
    ArvFakeCamera* fc = arv_gv_fake_camera_get_fake_camera(fake);
    arv_fake_camera_read_register(fc, ARV_FAKE_CAMERA_REGISTER_WIDTH, &rw);
    arv_fake_camera_read_register(fc, ARV_FAKE_CAMERA_REGISTER_HEIGHT, &rh);
    const auto w = static_cast<int>(rw), h = static_cast<int>(rh);
    // `size` is what was received so far (0 here); the fake camera allocated Width × Height.
    (void)size;
    if (out == nullptr || w <= 0 || h <= 0) return;
    if (pixel_format != ARV_PIXEL_FORMAT_MONO_8) {
      std::memset(out, 0, static_cast<std::size_t>(w) * static_cast<std::size_t>(h));
      return;
    }
    if (!priority_set) {  // this is the camera's own thread
      priority_set = true;
      // Aravis' fake-camera thread polls without sleeping when the next frame is less than
      // 1 ms away (always, at 1000 fps). The wait below keeps that polling short, so that the
      // thread can run SCHED_FIFO without exhausting the kernel's real-time budget (95 % of
      // each second, after which it would be stopped for 50 ms).
      if (owner->config_.cpu >= 0) {
        cpu_set_t set;
        CPU_ZERO(&set);
        CPU_SET(static_cast<std::size_t>(owner->config_.cpu), &set);
        if (pthread_setaffinity_np(pthread_self(), sizeof(set), &set) != 0) {
          owner->priority_refused_.store(true);
        }
      }
      if (owner->config_.fifo_priority > 0) {
        sched_param sp{};
        sp.sched_priority = owner->config_.fifo_priority;
        if (pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) != 0) {
          owner->priority_refused_.store(true);
        }
      }
    }
    if (const double stall = owner->stall_s_.exchange(0.0); stall > 0.0 && stall < 10.0) {
      timespec ts{static_cast<time_t>(stall), static_cast<long>((stall - std::floor(stall)) * 1e9)};
      nanosleep(&ts, nullptr);  // the injected stall (stall_for)
    }
    // The frame's slot has just begun: wait until `render_margin_s` before the next one, then
    // render at that moment (the truth records it) and send. Frames stay periodic.
    guint32 period_us = 0;
    arv_fake_camera_read_register(fc, ARV_FAKE_CAMERA_REGISTER_ACQUISITION_FRAME_PERIOD_US,
                                  &period_us);
    // The slots are Aravis' grid on the real-time clock (multiples of the period); a fill that
    // starts late (the thread woken late) waits for the next slot's margin only if it is ahead.
    // The real-time clock's now (Aravis' slots are on it) and the host clock's at that moment.
    const std::uint64_t now_us = real_clock.now_us();
    const double host_at_real_now = real_clock.to_host_s(now_us);
    const double to_next_s =
        period_us > 0 ? 1e-6 * static_cast<double>(period_us - now_us % period_us) : 0.0;
    const double wait_s = to_next_s - owner->config_.render_margin_s;
    // The exposure's time: this slot's, on the grid, as a camera's timer gives it (the thread may
    // wake late: it then renders the stage as it was at that time).
    double t = host_at_real_now + wait_s;
    if (!(t > last_exposure_s)) t = host_at_real_now;
    if (wait_s > 0.0 && wait_s < 0.1) {
      timespec ts{};
      clock_gettime(CLOCK_MONOTONIC, &ts);
      const long ns = ts.tv_nsec + static_cast<long>(wait_s * 1e9);
      ts.tv_sec += ns / 1000000000L;
      ts.tv_nsec = ns % 1000000000L;
      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
    }
    const auto c0 = std::chrono::steady_clock::now();
    last_exposure_s = t;
    Vec2 p, v, a;
    owner->stage_->state(t, p, v, a);
    const auto& cam = owner->config_.scene.camera;
    // As the simulated loop does: a blur below 1e-3 px changes no grey level.
    Vec2 v_blur = v;
    if (std::abs(v_blur.x) * cam.exposure_s < 1e-3 * cam.um_per_px_x) v_blur.x = 0.0;
    if (std::abs(v_blur.y) * cam.exposure_s < 1e-3 * cam.um_per_px_y) v_blur.y = 0.0;
    const std::uint64_t id = arv_buffer_get_frame_id(buffer);
    // GigE Vision 1 carries 16-bit block ids: the truth is keyed by those.
    const std::uint64_t key = id & 0xFFFFu;
    if (w == cam.width_px && h == cam.height_px) {
      renderer->render(p, v_blur, id, GrayView(out, w, h));
    } else {
      renderer->render(p, v_blur, id, scratch.view());
      std::memset(out, 0, static_cast<std::size_t>(w) * static_cast<std::size_t>(h));
      const int cw = std::min(w, cam.width_px), ch = std::min(h, cam.height_px);
      for (int y = 0; y < ch; ++y) {
        std::memcpy(out + static_cast<std::ptrdiff_t>(y) * w, scratch.view().row(y),
                    static_cast<std::size_t>(cw));
      }
    }
    Slot& slot = owner->slots_[key % kTruthSlots];
    slot.seq.store(2 * key + 1, std::memory_order_release);
    slot.truth = {t, p, v};
    slot.seq.store(2 * key + 2, std::memory_order_release);
    owner->rendered_.fetch_add(1, std::memory_order_relaxed);
    last_render_s.store(t, std::memory_order_relaxed);
    const double us =
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - c0).count();
    if (us > owner->render_us_max_.load(std::memory_order_relaxed)) {
      owner->render_us_max_.store(us, std::memory_order_relaxed);
    }
  }
};

VirtualCamera::~VirtualCamera() { shut_down(); }

Expected<std::unique_ptr<VirtualCamera>> VirtualCamera::create(const VirtualCameraConfig& cfg) {
  Error errors;
  errors.merge(sim::validate(cfg.scene));
  errors.merge(sim::validate(cfg.stage));
  if (!(cfg.packet_loss >= 0.0 && cfg.packet_loss <= 0.5)) {
    errors.add("virtual camera: packet loss " + std::to_string(cfg.packet_loss) +
               ": must be in [0, 0.5]");
  }
  if (cfg.serial.empty() || cfg.serial.size() > 15) {
    errors.add("virtual camera: serial \"" + cfg.serial + "\": must have 1 to 15 characters");
  }
  GInetAddress* address = g_inet_address_new_from_string(cfg.interface_address.c_str());
  if (address == nullptr) {
    errors.add("virtual camera: interface address \"" + cfg.interface_address +
               "\": must be an IPv4 address of this host (127.0.0.1: loopback only)");
  } else {
    g_object_unref(address);
  }
  if (!errors.empty()) return errors;
  auto renderer = sim::CameraSimulator::create(cfg.scene);
  if (!renderer) return renderer.error();
  std::unique_ptr<VirtualCamera> vc(new VirtualCamera());
  vc->config_ = cfg;
  vc->stage_ = std::make_unique<sim::LiveStage>(cfg.stage);
  vc->stage_->reset(host_now_s());
  vc->impl_ = std::make_unique<Impl>();
  Impl& m = *vc->impl_;
  m.owner = vc.get();
  m.renderer.emplace(std::move(*renderer));
  m.scratch = Image(cfg.scene.camera.width_px, cfg.scene.camera.height_px);
  // NULL: the GenICam description built into libaravis for its fake camera.
  m.fake = arv_gv_fake_camera_new_full(cfg.interface_address.c_str(), cfg.serial.c_str(), nullptr);
  if (m.fake == nullptr || !arv_gv_fake_camera_is_running(m.fake)) {
    return Error("virtual camera: cannot serve on " + cfg.interface_address +
                 ": the GigE Vision ports (UDP 3956) could not be bound (another camera "
                 "serving there?)");
  }
  g_object_set(m.fake, "gvsp-lost-ratio", cfg.packet_loss, nullptr);
  ArvFakeCamera* fc = arv_gv_fake_camera_get_fake_camera(m.fake);
  // The scene's image as the sensor; the client sets the region it wants.
  arv_fake_camera_write_register(fc, ARV_FAKE_CAMERA_REGISTER_WIDTH,
                                 static_cast<guint32>(cfg.scene.camera.width_px));
  arv_fake_camera_write_register(fc, ARV_FAKE_CAMERA_REGISTER_HEIGHT,
                                 static_cast<guint32>(cfg.scene.camera.height_px));
  arv_fake_camera_set_fill_pattern(fc, &Impl::fill, &m);
  m.start_kicker(cfg.interface_address, cfg.fifo_priority);
  return vc;
}

std::string VirtualCamera::device_id() const { return "Aravis-Fake-" + config_.serial; }

bool VirtualCamera::truth(std::uint64_t frame_id, ExposureTruth& out) const noexcept {
  const std::uint64_t key = frame_id & 0xFFFFu;
  const Slot& slot = slots_[key % kTruthSlots];
  const std::uint64_t s0 = slot.seq.load(std::memory_order_acquire);
  if (s0 != 2 * key + 2) return false;
  out = slot.truth;
  std::atomic_thread_fence(std::memory_order_acquire);
  return slot.seq.load(std::memory_order_relaxed) == s0;
}

void VirtualCamera::shut_down() noexcept {
  if (impl_ && impl_->fake != nullptr) {
    impl_->stop_kicker();
    g_object_unref(impl_->fake);  // joins its thread
    impl_->fake = nullptr;
  }
}

}  // namespace kiloservo::camera
