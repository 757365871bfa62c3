// SPDX-License-Identifier: Apache-2.0
#pragma once
// Real-time set-up of the process and of the RT thread: small free functions, each called
// once before the cyclic loop, each returning its outcome as a value and never throwing.
// On a developer's laptop without privileges they fail with EPERM and the daemon runs with
// a warning; with `require_rt` the caller refuses to start instead (RtSetupReport).
//
// Who calls what:
//   - lock_memory, prefault_heap, CpuDmaLatency: process-wide, any thread, before the loop.
//   - prefault_stack: ON THE RT THREAD ITSELF (a stack belongs to one thread), after
//     lock_memory so the touched pages stay resident.
//   - set_fifo_priority, set_cpu_affinity: any thread, naming the target pthread.
//   - setup_this_thread_for_rt: on the RT thread, runs all of the above in a sensible order.
// None of these is for the cyclic path: they make syscalls and some allocate.
#include <pthread.h>

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace pkmd::rt {

enum class RtStatus : std::uint8_t {
  ok,
  not_permitted,     // EPERM/EACCES or a resource limit: missing CAP_SYS_NICE, CAP_IPC_LOCK, ...
  not_available,     // the facility is absent: no /dev/cpu_dma_latency, not a PREEMPT_RT kernel
  invalid_argument,  // the request itself is wrong: priority out of range, no such CPU, ...
  failed             // anything else (the errno says what)
};

const char* to_string(RtStatus s) noexcept;

// Outcome of one set-up step. A fixed buffer for the message, so that building a result
// cannot allocate or throw (the functions returning it are noexcept).
struct RtResult {
  RtStatus status = RtStatus::ok;
  int error = 0;                    // errno (or pthread_* return value) of the failing call; 0 on success
  std::array<char, 224> message{};  // NUL-terminated, human-readable: what was done or why it failed

  bool ok() const noexcept { return status == RtStatus::ok; }
  std::string_view text() const noexcept;

  static RtResult success(std::string_view message) noexcept;
  static RtResult failure(RtStatus status, int error, std::string_view message) noexcept;
};

// mlockall(MCL_CURRENT | MCL_FUTURE): no page of the process (code, data, heap, stacks, and
// everything mapped later) is ever paged out, so the RT thread never takes a major fault.
// Needs CAP_IPC_LOCK or a large enough RLIMIT_MEMLOCK (LimitMEMLOCK=infinity).
RtResult lock_memory() noexcept;

// Touch `bytes` of the calling thread's stack, page by page, so that the RT loop's deepest
// call chain finds its stack pages already mapped (and, after lock_memory, locked). Refuses
// (invalid_argument) when the thread's stack has less than `bytes` + a 64 KiB margin left.
RtResult prefault_stack(std::size_t bytes) noexcept;

// Make the heap keep what it has: mallopt(M_MMAP_MAX, 0) (every allocation from the brk heap,
// never a fresh mmap that would fault on first touch) and mallopt(M_TRIM_THRESHOLD, -1) (freed
// memory is never returned to the kernel); then, if bytes > 0, malloc, touch and free that much
// so it is resident for later start-up allocations. glibc's main arena only: threads other than
// main may use their own arenas (the RT thread must not allocate at all anyway).
RtResult prefault_heap(std::size_t bytes) noexcept;

// SCHED_FIFO at `priority` (1..99) for `thread`. Needs CAP_SYS_NICE or RLIMIT_RTPRIO
// (LimitRTPRIO) >= priority; a container may also refuse for want of RT runtime.
RtResult set_fifo_priority(pthread_t thread, int priority) noexcept;

// Back to SCHED_OTHER (nice unchanged): for tests, and to leave RT when the loop stops.
RtResult set_normal_scheduling(pthread_t thread) noexcept;

// Pin `thread` to the single CPU `cpu` (0-based; normally one isolated with isolcpus/nohz_full).
RtResult set_cpu_affinity(pthread_t thread, int cpu) noexcept;

// Holds a CPU DMA latency request (PM QoS): while /dev/cpu_dma_latency stays open with the
// value written, the CPUs do not enter idle states whose exit latency exceeds it; closing the
// file withdraws the request. Move-only RAII; the destructor releases.
class CpuDmaLatency {
 public:
  CpuDmaLatency() noexcept = default;
  ~CpuDmaLatency() { release(); }
  CpuDmaLatency(CpuDmaLatency&& other) noexcept;
  CpuDmaLatency& operator=(CpuDmaLatency&& other) noexcept;
  CpuDmaLatency(const CpuDmaLatency&) = delete;
  CpuDmaLatency& operator=(const CpuDmaLatency&) = delete;

  // Open the device and write `latency_us` (0: stay in C0) as a binary int32. Calling it again
  // replaces the request. `path` is only for tests.
  RtResult acquire(std::int32_t latency_us = 0, const char* path = "/dev/cpu_dma_latency") noexcept;
  void release() noexcept;
  bool active() const noexcept { return fd_ >= 0; }

 private:
  int fd_ = -1;
};

// Pure part of kernel_is_preempt_rt, for tests: `sys_kernel_realtime` is the content of
// /sys/kernel/realtime ("" when absent), `uname_version` is uname -v.
bool preempt_rt_from(std::string_view sys_kernel_realtime, std::string_view uname_version) noexcept;

// /sys/kernel/realtime reads 1, or uname -v names PREEMPT_RT.
bool kernel_is_preempt_rt() noexcept;

// The same as a step result: not_available with the kernel's version string on a non-RT kernel.
RtResult check_preempt_rt() noexcept;

// ---------------------------------------------------------------------------------------------
// Aggregation and policy.

struct RtSetupStep {
  std::string name;  // what was attempted, e.g. "SCHED_FIFO"
  RtResult result;
};

// Every step's outcome plus the policy: with require_rt any failed step is an error and the
// caller must refuse to start; without it failures are warnings and the loop runs without
// real-time guarantees.
class RtSetupReport {
 public:
  explicit RtSetupReport(bool require_rt = false) : require_rt_(require_rt) {}

  void add(std::string name, const RtResult& result);

  bool require_rt() const noexcept { return require_rt_; }
  const std::vector<RtSetupStep>& steps() const noexcept { return steps_; }
  std::size_t failures() const noexcept;
  bool all_ok() const noexcept { return failures() == 0; }
  // The caller's decision: true when require_rt and something failed.
  bool refuse_start() const noexcept { return require_rt_ && !all_ok(); }

  // One line per step ("ok", "warning" or "error", then the message) and a closing verdict.
  std::string summary() const;

 private:
  bool require_rt_;
  std::vector<RtSetupStep> steps_;
};

struct RtSetupOptions {
  bool require_rt = false;                        // failures refuse start instead of warning
  int cpu = -1;                                   // CPU to pin the thread to [index]; -1: leave affinity alone
  bool lock_memory = true;                        // mlockall(MCL_CURRENT | MCL_FUTURE)
  std::size_t prefault_heap_bytes = 0;            // [bytes] heap to touch once; 0: only the mallopt settings
  bool tune_heap = true;                          // apply the mallopt settings at all
  std::size_t prefault_stack_bytes = 256 * 1024;  // [bytes] of the calling thread's stack; 0: skip
  bool cpu_dma_latency = true;                    // hold /dev/cpu_dma_latency at 0 us
  int fifo_priority = 80;                         // SCHED_FIFO priority [1..99]; 0: leave the policy alone
  bool check_preempt_rt = true;                   // a non-PREEMPT_RT kernel counts as a failed step
};

// Run the selected steps for the calling thread (call it on the RT thread) in the order:
// affinity, memory lock, heap, stack, DMA latency, priority last (so that set-up itself does
// not run at RT priority), kernel check. `dma` keeps the latency request for the caller's
// lifetime. Allocates (the report); never throws anything but std::bad_alloc.
RtSetupReport setup_this_thread_for_rt(const RtSetupOptions& options, CpuDmaLatency& dma);

}  // namespace pkmd::rt
