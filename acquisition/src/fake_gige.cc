// acquisition/fake_gige.cc - in-process fake GigE cameras and network namespaces (fake_gige.hpp).
#include "stiffscope/acquisition/fake_gige.hpp"

#include <arv.h>
#include <fcntl.h>
#include <sched.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <spawn.h>
#include <stdexcept>
#include <vector>

extern char** environ;

namespace stiffscope::acquisition {

namespace {

std::string ns_path(const std::string& name) { return "/var/run/netns/" + name; }

int run_ip(const std::vector<std::string>& args) {
  std::vector<std::string> a = {"ip"};
  a.insert(a.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& s : a) argv.push_back(s.data());
  argv.push_back(nullptr);
  pid_t pid = -1;
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
  const int rc = posix_spawnp(&pid, "ip", &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) return -1;
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace

bool network_namespace_exists(const std::string& name) { return std::filesystem::exists(ns_path(name)); }

void create_network_namespace(const std::string& name) {
  if (network_namespace_exists(name)) delete_network_namespace(name);
  if (run_ip({"netns", "add", name}) != 0)
    throw std::runtime_error("network namespace '" + name + "' cannot be created ('ip netns add " + name +
                             "' failed; it needs root and the ip tool)");
  if (run_ip({"-n", name, "link", "set", "lo", "up"}) != 0) {
    delete_network_namespace(name);
    throw std::runtime_error("network namespace '" + name + "': its loopback cannot be brought up");
  }
}

void delete_network_namespace(const std::string& name) {
  if (network_namespace_exists(name)) run_ip({"netns", "del", name});
}

void in_network_namespace(const std::string& name, const std::function<void()>& f) {
  if (name.empty()) {
    f();
    return;
  }
  const int self = ::open("/proc/thread-self/ns/net", O_RDONLY | O_CLOEXEC);
  if (self < 0) throw std::runtime_error(std::string("this thread's network namespace cannot be opened: ") + std::strerror(errno));
  const int target = ::open(ns_path(name).c_str(), O_RDONLY | O_CLOEXEC);
  if (target < 0 || ::setns(target, CLONE_NEWNET) != 0) {
    const int err = errno;
    if (target >= 0) ::close(target);
    ::close(self);
    throw std::runtime_error("network namespace '" + name + "' cannot be entered (" + std::strerror(err) +
                             "; it is made by 'ip netns add " + name + "' as root)");
  }
  ::close(target);
  struct Back {
    int fd;
    ~Back() {
      if (::setns(fd, CLONE_NEWNET) != 0) std::abort();  // a thread left in another namespace would be a silent bug
      ::close(fd);
    }
  } back{self};
  f();
}

struct FakeGigECamera::Impl {
  FakeGigEOptions options;
  FakeFill fill;
  ArvGvFakeCamera* camera = nullptr;
  std::atomic<uint64_t> frames{0};

  static void fill_pattern(ArvBuffer* buffer, void* data, guint32 exposure_us, guint32 gain, ArvPixelFormat format) {
    auto* self = static_cast<Impl*>(data);
    size_t size = 0;
    auto* p = static_cast<uint8_t*>(const_cast<void*>(arv_buffer_get_data(buffer, &size)));
    const int w = arv_buffer_get_image_width(buffer), h = arv_buffer_get_image_height(buffer);
    FakeFrameRequest r;
    r.format = format == ARV_PIXEL_FORMAT_MONO_16 ? PixelFormat::Mono16 : PixelFormat::Mono8;
    r.exposure_s = exposure_us * 1e-6;
    r.gain_raw = gain;
    r.frame_index = self->frames++;
    cv::Mat view(h, w, r.format == PixelFormat::Mono16 ? CV_16U : CV_8U, p);
    if (format != ARV_PIXEL_FORMAT_MONO_8 && format != ARV_PIXEL_FORMAT_MONO_16) {
      view.setTo(0);  // a format we do not draw (Bayer, RGB): a black frame
      return;
    }
    self->fill(view, r);  // the fake camera sends its whole payload (arv_buffer_get_data reports size 0 in here)
  }
};

FakeGigECamera::FakeGigECamera(const FakeGigEOptions& options, FakeFill fill) : impl_(std::make_unique<Impl>()) {
  impl_->options = options;
  impl_->fill = std::move(fill);
  in_network_namespace(options.netns, [&] {
    impl_->camera = ARV_GV_FAKE_CAMERA(g_object_new(ARV_TYPE_GV_FAKE_CAMERA, "interface-name", "127.0.0.1", "serial-number",
                                                    options.serial.c_str(), "gvsp-lost-ratio", options.lost_packet_ratio, nullptr));
  });
  if (!impl_->camera || !arv_gv_fake_camera_is_running(impl_->camera)) {
    if (impl_->camera) g_object_unref(impl_->camera);
    throw std::runtime_error("the fake GigE camera '" + options.serial + "' cannot listen on 127.0.0.1" +
                             (options.netns.empty() ? "" : " in network namespace '" + options.netns + "'") +
                             " (is another camera there already?)");
  }
  ArvFakeCamera* fake = arv_gv_fake_camera_get_fake_camera(impl_->camera);
  arv_fake_camera_set_trigger_frequency(fake, options.trigger_frequency_hz);
  if (impl_->fill) arv_fake_camera_set_fill_pattern(fake, &Impl::fill_pattern, impl_.get());
}

FakeGigECamera::~FakeGigECamera() {
  if (impl_->camera) g_object_unref(impl_->camera);  // stops its thread
}

const FakeGigEOptions& FakeGigECamera::options() const { return impl_->options; }
uint64_t FakeGigECamera::frames_drawn() const { return impl_->frames.load(); }

}  // namespace stiffscope::acquisition
