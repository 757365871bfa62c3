// SPDX-License-Identifier: Apache-2.0
#include "pkmd/rt/rt_setup.hpp"

#include <alloca.h>
#include <fcntl.h>
#include <malloc.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/utsname.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <utility>

namespace pkmd::rt {
namespace {

// "EPERM": the symbolic name, which is what people search for; strerror's text is vaguer.
const char* errno_name(int e) noexcept {
  const char* n = ::strerrorname_np(e);
  return n != nullptr ? n : "unknown errno";
}

RtStatus status_of(int e) noexcept {
  switch (e) {
    case EPERM:
    case EACCES: return RtStatus::not_permitted;
    case ENOENT:
    case ENODEV:
    case ENOSYS:
    case ENOTSUP: return RtStatus::not_available;
    case EINVAL: return RtStatus::invalid_argument;
    default: return RtStatus::failed;
  }
}

[[gnu::format(printf, 3, 4)]] RtResult make(RtStatus status, int error, const char* fmt, ...) noexcept {
  RtResult r;
  r.status = status;
  r.error = error;
  va_list ap;
  va_start(ap, fmt);
  std::vsnprintf(r.message.data(), r.message.size(), fmt, ap);
  va_end(ap);
  return r;
}

std::size_t page_size() noexcept {
  const long p = ::sysconf(_SC_PAGESIZE);
  return p > 0 ? static_cast<std::size_t>(p) : 4096U;
}

// Separate and never inlined: the alloca'd block belongs to this frame and is gone when it
// returns, leaving the pages mapped (and locked) for the loop's later calls.
[[gnu::noinline]] void touch_stack(std::size_t bytes, std::size_t page) noexcept {
  auto* p = static_cast<volatile unsigned char*>(alloca(bytes));
  for (std::size_t i = 0; i < bytes; i += page) p[i] = 0;
  p[bytes - 1] = 0;
}

}  // namespace

const char* to_string(RtStatus s) noexcept {
  switch (s) {
    case RtStatus::ok: return "ok";
    case RtStatus::not_permitted: return "not permitted";
    case RtStatus::not_available: return "not available";
    case RtStatus::invalid_argument: return "invalid argument";
    case RtStatus::failed: return "failed";
  }
  return "?";
}

std::string_view RtResult::text() const noexcept { return {message.data(), ::strnlen(message.data(), message.size())}; }

RtResult RtResult::success(std::string_view m) noexcept {
  return make(RtStatus::ok, 0, "%.*s", static_cast<int>(m.size()), m.data());
}

RtResult RtResult::failure(RtStatus status, int error, std::string_view m) noexcept {
  return make(status, error, "%.*s", static_cast<int>(m.size()), m.data());
}

RtResult lock_memory() noexcept {
  if (::mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
    return make(RtStatus::ok, 0, "mlockall(MCL_CURRENT|MCL_FUTURE): all memory locked");
  }
  const int e = errno;
  if (e == ENOMEM || e == EPERM) {
    // ENOMEM here means RLIMIT_MEMLOCK is below the process size, not that RAM is short.
    return make(RtStatus::not_permitted, e,
                "mlockall(MCL_CURRENT|MCL_FUTURE) refused: %s (needs CAP_IPC_LOCK or LimitMEMLOCK=infinity)",
                errno_name(e));
  }
  return make(status_of(e), e, "mlockall(MCL_CURRENT|MCL_FUTURE) failed: %s (%s)", errno_name(e), std::strerror(e));
}

RtResult prefault_stack(std::size_t bytes) noexcept {
  if (bytes == 0) return make(RtStatus::ok, 0, "stack prefault skipped (0 bytes)");
  constexpr std::size_t kMargin = 64 * 1024;  // left for the frames above this one and signal handlers
  pthread_attr_t attr;
  if (const int e = ::pthread_getattr_np(::pthread_self(), &attr); e == 0) {
    void* low = nullptr;
    std::size_t size = 0;
    const int g = ::pthread_attr_getstack(&attr, &low, &size);
    ::pthread_attr_destroy(&attr);
    if (g == 0 && low != nullptr) {
      volatile unsigned char probe = 0;
      const auto sp = reinterpret_cast<std::uintptr_t>(&probe);
      const auto base = reinterpret_cast<std::uintptr_t>(low);
      const std::size_t left = sp > base ? sp - base : 0;
      if (bytes + kMargin > left) {
        return make(RtStatus::invalid_argument, EINVAL,
                    "stack prefault of %zu KiB refused: only %zu KiB of this thread's stack left "
                    "(start the RT thread with a larger stack)",
                    bytes / 1024, left / 1024);
      }
    }
  }
  touch_stack(bytes, page_size());
  return make(RtStatus::ok, 0, "stack prefaulted: %zu KiB", bytes / 1024);
}

RtResult prefault_heap(std::size_t bytes) noexcept {
  if (::mallopt(M_MMAP_MAX, 0) != 1) {
    return make(RtStatus::failed, 0,
                "mallopt(M_MMAP_MAX, 0) rejected: the allocator is not glibc's (a sanitizer or a replacement malloc?)");
  }
  if (::mallopt(M_TRIM_THRESHOLD, -1) != 1) {
    return make(
        RtStatus::failed, 0,
        "mallopt(M_TRIM_THRESHOLD, -1) rejected: the allocator is not glibc's (a sanitizer or a replacement malloc?)");
  }
  if (bytes == 0) return make(RtStatus::ok, 0, "malloc never maps or trims (M_MMAP_MAX=0, M_TRIM_THRESHOLD=-1)");
  void* p = std::malloc(bytes);
  if (p == nullptr) {
    return make(RtStatus::failed, ENOMEM, "heap prefault of %zu KiB failed: ENOMEM", bytes / 1024);
  }
  auto* c = static_cast<volatile unsigned char*>(p);
  const std::size_t page = page_size();
  for (std::size_t i = 0; i < bytes; i += page) c[i] = 0;
  c[bytes - 1] = 0;
  std::free(p);  // stays in the heap: trimming is off
  return make(RtStatus::ok, 0,
              "heap prefaulted: %zu KiB; malloc never maps or trims (M_MMAP_MAX=0, M_TRIM_THRESHOLD=-1)", bytes / 1024);
}

RtResult set_fifo_priority(pthread_t thread, int priority) noexcept {
  const int lo = ::sched_get_priority_min(SCHED_FIFO);
  const int hi = ::sched_get_priority_max(SCHED_FIFO);
  if (priority < lo || priority > hi) {
    return make(RtStatus::invalid_argument, EINVAL, "SCHED_FIFO priority %d outside %d..%d", priority, lo, hi);
  }
  sched_param p{};
  p.sched_priority = priority;
  const int e = ::pthread_setschedparam(thread, SCHED_FIFO, &p);  // returns the error, sets no errno
  if (e == 0) return make(RtStatus::ok, 0, "SCHED_FIFO priority %d set", priority);
  if (e == EPERM) {
    return make(RtStatus::not_permitted, e,
                "SCHED_FIFO %d refused: EPERM (needs CAP_SYS_NICE or LimitRTPRIO, and RT runtime in a container)",
                priority);
  }
  return make(status_of(e), e, "SCHED_FIFO %d refused: %s (%s)", priority, errno_name(e), std::strerror(e));
}

RtResult set_normal_scheduling(pthread_t thread) noexcept {
  sched_param p{};
  p.sched_priority = 0;
  const int e = ::pthread_setschedparam(thread, SCHED_OTHER, &p);
  if (e == 0) return make(RtStatus::ok, 0, "SCHED_OTHER restored");
  return make(status_of(e), e, "SCHED_OTHER refused: %s (%s)", errno_name(e), std::strerror(e));
}

RtResult set_cpu_affinity(pthread_t thread, int cpu) noexcept {
  if (cpu < 0 || cpu >= CPU_SETSIZE) {
    return make(RtStatus::invalid_argument, EINVAL, "CPU %d outside 0..%d", cpu, CPU_SETSIZE - 1);
  }
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(static_cast<std::size_t>(cpu), &set);
  const int e = ::pthread_setaffinity_np(thread, sizeof set, &set);
  if (e == 0) return make(RtStatus::ok, 0, "pinned to CPU %d", cpu);
  if (e == EINVAL) {
    return make(RtStatus::invalid_argument, e,
                "affinity to CPU %d refused: EINVAL (no such CPU, offline, or outside this process's cpuset; "
                "%ld CPUs configured)",
                cpu, ::sysconf(_SC_NPROCESSORS_CONF));
  }
  return make(status_of(e), e, "affinity to CPU %d refused: %s (%s)", cpu, errno_name(e), std::strerror(e));
}

CpuDmaLatency::CpuDmaLatency(CpuDmaLatency&& other) noexcept : fd_(std::exchange(other.fd_, -1)) {}

CpuDmaLatency& CpuDmaLatency::operator=(CpuDmaLatency&& other) noexcept {
  if (this != &other) {
    release();
    fd_ = std::exchange(other.fd_, -1);
  }
  return *this;
}

RtResult CpuDmaLatency::acquire(std::int32_t latency_us, const char* path) noexcept {
  if (latency_us < 0) {
    return make(RtStatus::invalid_argument, EINVAL, "CPU DMA latency %d us is negative", latency_us);
  }
  const int fd = ::open(path, O_RDWR | O_CLOEXEC);
  if (fd < 0) {
    const int e = errno;
    if (e == EACCES || e == EPERM) {
      return make(RtStatus::not_permitted, e, "%s not writable: %s (needs root or a udev rule)", path, errno_name(e));
    }
    return make(status_of(e), e, "%s cannot be opened: %s (%s)", path, errno_name(e), std::strerror(e));
  }
  // The kernel takes exactly 4 bytes as a binary s32 (anything else is parsed as hex text).
  const ssize_t n = ::write(fd, &latency_us, sizeof latency_us);
  if (n != static_cast<ssize_t>(sizeof latency_us)) {
    const int e = n < 0 ? errno : EIO;
    ::close(fd);
    return make(status_of(e), e, "writing %d us to %s failed: %s", latency_us, path, errno_name(e));
  }
  release();  // a previous request is withdrawn only once the new one holds
  fd_ = fd;
  return make(RtStatus::ok, 0, "%s held at %d us", path, latency_us);
}

void CpuDmaLatency::release() noexcept {
  if (fd_ >= 0) {
    ::close(fd_);
    fd_ = -1;
  }
}

bool preempt_rt_from(std::string_view sys_kernel_realtime, std::string_view uname_version) noexcept {
  const auto first = sys_kernel_realtime.find_first_not_of(" \t\r\n");
  if (first != std::string_view::npos && sys_kernel_realtime[first] == '1') return true;
  return uname_version.find("PREEMPT_RT") != std::string_view::npos;
}

namespace {
std::size_t read_sys_realtime(char* buf, std::size_t size) noexcept {
  const int fd = ::open("/sys/kernel/realtime", O_RDONLY | O_CLOEXEC);
  if (fd < 0) return 0;
  const ssize_t n = ::read(fd, buf, size);
  ::close(fd);
  return n > 0 ? static_cast<std::size_t>(n) : 0;
}
}  // namespace

bool kernel_is_preempt_rt() noexcept {
  char buf[16];
  const std::size_t n = read_sys_realtime(buf, sizeof buf);
  utsname u{};
  const bool have_uname = ::uname(&u) == 0;
  return preempt_rt_from({buf, n}, have_uname ? std::string_view(u.version) : std::string_view());
}

RtResult check_preempt_rt() noexcept {
  char buf[16];
  const std::size_t n = read_sys_realtime(buf, sizeof buf);
  utsname u{};
  const bool have_uname = ::uname(&u) == 0;
  const std::string_view version = have_uname ? std::string_view(u.version) : std::string_view();
  if (preempt_rt_from({buf, n}, version)) {
    return make(RtStatus::ok, 0, "kernel is PREEMPT_RT (%s)", have_uname ? u.release : "?");
  }
  return make(RtStatus::not_available, 0, "kernel %s is not PREEMPT_RT (uname -v: %s): wake-up latency is unbounded",
              have_uname ? u.release : "?", have_uname ? u.version : "?");
}

void RtSetupReport::add(std::string name, const RtResult& result) {
  steps_.push_back(RtSetupStep{std::move(name), result});
}

std::size_t RtSetupReport::failures() const noexcept {
  return static_cast<std::size_t>(
      std::count_if(steps_.begin(), steps_.end(), [](const RtSetupStep& s) { return !s.result.ok(); }));
}

std::string RtSetupReport::summary() const {
  std::string out;
  const char* fail_word = require_rt_ ? "error  " : "warning";
  for (const RtSetupStep& s : steps_) {
    out += s.result.ok() ? "ok      " : fail_word;
    if (!s.result.ok()) out += ' ';
    out += s.name;
    out += ": ";
    out += s.result.text();
    out += '\n';
  }
  const std::size_t failed = failures();
  const std::size_t total = steps_.size();
  char line[200];
  if (failed == 0) {
    std::snprintf(line, sizeof line, "real-time set-up: all %zu steps succeeded\n", total);
  } else if (require_rt_) {
    std::snprintf(line, sizeof line,
                  "real-time set-up: %zu of %zu steps failed and real time is required: refusing to start\n", failed,
                  total);
  } else {
    std::snprintf(line, sizeof line,
                  "real-time set-up: %zu of %zu steps failed: running WITHOUT real-time guarantees "
                  "(with pkmd --require-rt it refuses to start instead)\n",
                  failed, total);
  }
  out += line;
  return out;
}

RtSetupReport setup_this_thread_for_rt(const RtSetupOptions& o, CpuDmaLatency& dma) {
  RtSetupReport report(o.require_rt);
  const pthread_t self = ::pthread_self();
  if (o.cpu >= 0) report.add("CPU affinity", set_cpu_affinity(self, o.cpu));
  if (o.lock_memory) report.add("memory lock", lock_memory());
  if (o.tune_heap) report.add("heap", prefault_heap(o.prefault_heap_bytes));
  if (o.prefault_stack_bytes > 0) report.add("stack", prefault_stack(o.prefault_stack_bytes));
  if (o.cpu_dma_latency) report.add("CPU DMA latency", dma.acquire(0));
  if (o.fifo_priority > 0) report.add("SCHED_FIFO", set_fifo_priority(self, o.fifo_priority));
  if (o.check_preempt_rt) report.add("kernel", check_preempt_rt());
  return report;
}

}  // namespace pkmd::rt
