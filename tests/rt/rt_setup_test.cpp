// SPDX-License-Identifier: Apache-2.0
// RT set-up functions return sensible statuses. CI runs these as root, where SCHED_FIFO,
// mlockall and /dev/cpu_dma_latency succeed; a developer runs them unprivileged, where they
// fail with EPERM: both are accepted, and the message must say what happened. Nothing here
// leaves this process changed: RT priority is only ever set on a short-lived thread that
// restores SCHED_OTHER and exits, and mlockall / mallopt run in forked children.
#include "pkmd/rt/rt_setup.hpp"

#include <gtest/gtest.h>

#include "../support/sanitizer.hpp"

#include <fcntl.h>
#include <pthread.h>
#include <sched.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <thread>

namespace {

using namespace pkmd::rt;

bool contains(std::string_view s, std::string_view part) { return s.find(part) != std::string_view::npos; }

// Run `f` in a forked child and return what it wrote to the pipe.
template <class F>
std::string in_child(F f) {
  int fds[2];
  if (pipe(fds) != 0) return "pipe failed";
  const pid_t pid = fork();
  if (pid == 0) {
    close(fds[0]);
    const std::string out = f();
    const char* p = out.data();
    std::size_t left = out.size();
    while (left > 0) {
      const ssize_t n = write(fds[1], p, left);
      if (n <= 0) break;
      p += n;
      left -= static_cast<std::size_t>(n);
    }
    _exit(0);
  }
  close(fds[1]);
  std::string out;
  char buf[512];
  for (;;) {
    const ssize_t n = read(fds[0], buf, sizeof buf);
    if (n > 0) {
      out.append(buf, static_cast<std::size_t>(n));
    } else if (n < 0 && errno == EINTR) {
      continue;
    } else {
      break;
    }
  }
  close(fds[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  return out;
}

std::string encode(const RtResult& r) {
  return std::string(1, static_cast<char>(r.status)) + std::to_string(r.error) + "|" + std::string(r.text());
}

TEST(RtResult, SuccessFailureAndTruncation) {
  const RtResult ok = RtResult::success("done");
  EXPECT_TRUE(ok.ok());
  EXPECT_EQ(ok.error, 0);
  EXPECT_EQ(ok.text(), "done");
  const RtResult bad = RtResult::failure(RtStatus::not_permitted, EPERM, "no");
  EXPECT_FALSE(bad.ok());
  EXPECT_EQ(bad.error, EPERM);
  const std::string longer(1000, 'x');
  const RtResult cut = RtResult::failure(RtStatus::failed, 0, longer);
  EXPECT_EQ(cut.text().size(), cut.message.size() - 1);  // truncated, still terminated
  EXPECT_STREQ(to_string(RtStatus::not_permitted), "not permitted");
}

TEST(FifoPriority, OnAShortLivedThreadSucceedsOrSaysEperm) {
  RtResult r;
  int policy_during = -1;
  int prio_during = -1;
  RtResult restored;
  std::thread t([&] {
    // Priority 1, the lowest SCHED_FIFO level, and no work done at it: even on success this
    // thread cannot starve the machine, and it goes back to SCHED_OTHER before exiting.
    r = set_fifo_priority(pthread_self(), 1);
    sched_param p{};
    pthread_getschedparam(pthread_self(), &policy_during, &p);
    prio_during = p.sched_priority;
    restored = set_normal_scheduling(pthread_self());
  });
  t.join();
  if (r.ok()) {
    EXPECT_EQ(policy_during, SCHED_FIFO);
    EXPECT_EQ(prio_during, 1);
    EXPECT_TRUE(restored.ok()) << restored.text();
    EXPECT_TRUE(contains(r.text(), "SCHED_FIFO priority 1 set")) << r.text();
  } else {
    EXPECT_EQ(r.status, RtStatus::not_permitted) << r.text();
    EXPECT_EQ(r.error, EPERM);
    EXPECT_TRUE(contains(r.text(), "SCHED_FIFO 1 refused: EPERM")) << r.text();
    EXPECT_TRUE(contains(r.text(), "CAP_SYS_NICE")) << r.text();
    EXPECT_TRUE(contains(r.text(), "LimitRTPRIO")) << r.text();
  }
  // The test thread itself was never touched.
  int policy = -1;
  sched_param p{};
  pthread_getschedparam(pthread_self(), &policy, &p);
  EXPECT_EQ(policy, SCHED_OTHER);
}

TEST(FifoPriority, OutOfRangeIsRejectedBeforeAnySyscall) {
  for (int prio : {0, -3, 100, 1000}) {
    const RtResult r = set_fifo_priority(pthread_self(), prio);
    EXPECT_EQ(r.status, RtStatus::invalid_argument);
    EXPECT_TRUE(contains(r.text(), "outside 1..99")) << r.text();
  }
}

int first_allowed_cpu() {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof set, &set) != 0) return 0;
  for (int c = 0; c < CPU_SETSIZE; ++c) {
    if (CPU_ISSET(c, &set)) return c;
  }
  return 0;
}

TEST(CpuAffinity, PinningAShortLivedThreadToAnAllowedCpu) {
  const int cpu = first_allowed_cpu();
  RtResult r;
  bool only_that_cpu = false;
  std::thread t([&] {
    r = set_cpu_affinity(pthread_self(), cpu);
    cpu_set_t set;
    CPU_ZERO(&set);
    if (pthread_getaffinity_np(pthread_self(), sizeof set, &set) == 0) {
      only_that_cpu = CPU_COUNT(&set) == 1 && CPU_ISSET(cpu, &set);
    }
  });
  t.join();
  ASSERT_TRUE(r.ok()) << r.text();  // needs no privilege
  EXPECT_TRUE(only_that_cpu);
  EXPECT_EQ(r.text(), "pinned to CPU " + std::to_string(cpu));
}

TEST(CpuAffinity, BadCpusAreExplained) {
  const RtResult neg = set_cpu_affinity(pthread_self(), -1);
  EXPECT_EQ(neg.status, RtStatus::invalid_argument);
  EXPECT_TRUE(contains(neg.text(), "outside 0..")) << neg.text();
  const RtResult big = set_cpu_affinity(pthread_self(), CPU_SETSIZE);
  EXPECT_EQ(big.status, RtStatus::invalid_argument);
  // Within the mask's range but not on this machine (no test host has 1024 CPUs... if it
  // does, the call succeeds and pins this thread, which the last line undoes).
  cpu_set_t before;
  sched_getaffinity(0, sizeof before, &before);
  const RtResult absent = set_cpu_affinity(pthread_self(), CPU_SETSIZE - 1);
  if (!absent.ok()) {
    EXPECT_EQ(absent.status, RtStatus::invalid_argument);
    EXPECT_EQ(absent.error, EINVAL);
    EXPECT_TRUE(contains(absent.text(), "CPU 1023 refused: EINVAL")) << absent.text();
  }
  sched_setaffinity(0, sizeof before, &before);
}

TEST(CpuDmaLatencyTest, HeldWhileOpenOrExplained) {
  CpuDmaLatency dma;
  EXPECT_FALSE(dma.active());
  const RtResult r = dma.acquire(0);
  if (r.ok()) {
    EXPECT_TRUE(dma.active());
    EXPECT_TRUE(contains(r.text(), "/dev/cpu_dma_latency held at 0 us")) << r.text();
    // Reading the device gives the current system-wide target: 0 while we hold it.
    const int fd = open("/dev/cpu_dma_latency", O_RDONLY | O_CLOEXEC);
    if (fd >= 0) {
      std::int32_t v = -1;
      if (read(fd, &v, sizeof v) == static_cast<ssize_t>(sizeof v)) {
        EXPECT_EQ(v, 0);
      }
      close(fd);
    }
    CpuDmaLatency moved(std::move(dma));
    EXPECT_TRUE(moved.active());
    EXPECT_FALSE(dma.active());  // NOLINT(bugprone-use-after-move): moved-from state is specified
    moved.release();
    EXPECT_FALSE(moved.active());
  } else {
    EXPECT_FALSE(dma.active());
    EXPECT_TRUE(r.status == RtStatus::not_permitted || r.status == RtStatus::not_available) << r.text();
    EXPECT_TRUE(contains(r.text(), "/dev/cpu_dma_latency")) << r.text();
  }
}

TEST(CpuDmaLatencyTest, WritesABinaryInt32AndReportsAMissingDevice) {
  char path[] = "/tmp/pkmd_dma_XXXXXX";
  const int tmp = mkstemp(path);
  ASSERT_GE(tmp, 0);
  close(tmp);
  {
    CpuDmaLatency dma;
    const RtResult r = dma.acquire(5, path);
    ASSERT_TRUE(r.ok()) << r.text();
    EXPECT_TRUE(dma.active());
  }  // closed here
  const int fd = open(path, O_RDONLY);
  std::int32_t v = 0;
  EXPECT_EQ(read(fd, &v, sizeof v), static_cast<ssize_t>(sizeof v));
  char extra = 0;
  EXPECT_EQ(read(fd, &extra, 1), 0);  // exactly four bytes
  close(fd);
  unlink(path);
  EXPECT_EQ(v, 5);

  CpuDmaLatency missing;
  const RtResult m = missing.acquire(0, "/nonexistent/cpu_dma_latency");
  EXPECT_EQ(m.status, RtStatus::not_available);
  EXPECT_EQ(m.error, ENOENT);
  EXPECT_TRUE(contains(m.text(), "ENOENT")) << m.text();
  EXPECT_FALSE(missing.active());
  EXPECT_EQ(missing.acquire(-1).status, RtStatus::invalid_argument);
}

TEST(PreemptRt, DetectionFromSysfsOrUname) {
  EXPECT_TRUE(preempt_rt_from("1\n", ""));
  EXPECT_TRUE(preempt_rt_from("1", "#1 SMP PREEMPT_DYNAMIC"));
  EXPECT_FALSE(preempt_rt_from("0\n", "#1 SMP PREEMPT_DYNAMIC"));
  EXPECT_TRUE(preempt_rt_from("", "#1 SMP PREEMPT_RT Debian 6.1.76-1"));
  EXPECT_FALSE(preempt_rt_from("", "#1 SMP PREEMPT Debian"));
  EXPECT_FALSE(preempt_rt_from("", ""));
}

TEST(PreemptRt, ThisKernelIsReportedConsistently) {
  const RtResult r = check_preempt_rt();
  EXPECT_EQ(r.ok(), kernel_is_preempt_rt());
  EXPECT_TRUE(contains(r.text(), "PREEMPT_RT")) << r.text();
  if (!r.ok()) {
    EXPECT_EQ(r.status, RtStatus::not_available);
    EXPECT_TRUE(contains(r.text(), "uname -v")) << r.text();
  }
}

TEST(PrefaultStack, TouchesWhatFitsAndRefusesWhatDoesNot) {
  if (pkmd::test::kAddressSanitizer)
    GTEST_SKIP() << "ASan runs frames on fake stacks: the stack left is not measurable";
  EXPECT_TRUE(prefault_stack(0).ok());
  const RtResult r = prefault_stack(128 * 1024);
  EXPECT_TRUE(r.ok()) << r.text();
  EXPECT_EQ(r.text(), "stack prefaulted: 128 KiB");
  const RtResult huge = prefault_stack(std::size_t{1} << 40);
  EXPECT_EQ(huge.status, RtStatus::invalid_argument);
  EXPECT_TRUE(contains(huge.text(), "refused")) << huge.text();
}

TEST(PrefaultStack, RespectsASmallThreadStack) {
  if (pkmd::test::kAddressSanitizer)
    GTEST_SKIP() << "ASan runs frames on fake stacks: the stack left is not measurable";
  struct Out {
    RtResult small;
    RtResult too_big;
  } out;
  pthread_attr_t attr;
  pthread_attr_init(&attr);
  pthread_attr_setstacksize(&attr, 256 * 1024);
  pthread_t th;
  ASSERT_EQ(pthread_create(
                &th, &attr,
                [](void* p) -> void* {
                  auto* o = static_cast<Out*>(p);
                  o->small = prefault_stack(64 * 1024);
                  o->too_big = prefault_stack(512 * 1024);
                  return nullptr;
                },
                &out),
            0);
  pthread_join(th, nullptr);
  pthread_attr_destroy(&attr);
  EXPECT_TRUE(out.small.ok()) << out.small.text();
  EXPECT_EQ(out.too_big.status, RtStatus::invalid_argument);
  EXPECT_TRUE(contains(out.too_big.text(), "larger stack")) << out.too_big.text();
}

TEST(LockMemory, InAForkedChildSucceedsOrSaysWhy) {
  // mlockall(MCL_FUTURE) in this process would lock every later allocation of the whole test
  // run: do it in a child that exits at once.
  const std::string out = in_child([] { return encode(lock_memory()); });
  ASSERT_FALSE(out.empty());
  const auto status = static_cast<RtStatus>(out[0]);
  const std::string text = out.substr(out.find('|') + 1);
  if (status == RtStatus::ok) {
    EXPECT_EQ(text, "mlockall(MCL_CURRENT|MCL_FUTURE): all memory locked");
  } else {
    EXPECT_EQ(status, RtStatus::not_permitted) << text;
    EXPECT_TRUE(contains(text, "refused")) << text;
    EXPECT_TRUE(contains(text, "CAP_IPC_LOCK")) << text;
  }
}

TEST(PrefaultHeap, InAForkedChild) {
  if (pkmd::test::kAddressSanitizer) GTEST_SKIP() << "ASan's allocator ignores mallopt";
  // mallopt changes the allocator for the rest of the process: a child again.
  const std::string out = in_child([] { return encode(prefault_heap(4 * 1024 * 1024)); });
  ASSERT_FALSE(out.empty());
#if defined(__SANITIZE_ADDRESS__)
  // ASan owns malloc and refuses glibc's mallopt: the step must say so, not pretend.
  EXPECT_EQ(static_cast<RtStatus>(out[0]), RtStatus::failed) << out;
  EXPECT_TRUE(contains(out, "allocator is not glibc's")) << out;
#else
  EXPECT_EQ(static_cast<RtStatus>(out[0]), RtStatus::ok) << out;
  EXPECT_TRUE(contains(out, "heap prefaulted: 4096 KiB")) << out;
#endif
}

TEST(RtSetupReport, PolicyWarnsOrRefuses) {
  const RtResult good = RtResult::success("memory locked");
  const RtResult bad = RtResult::failure(RtStatus::not_permitted, EPERM,
                                         "SCHED_FIFO 80 refused: EPERM (needs CAP_SYS_NICE or LimitRTPRIO)");
  RtSetupReport lenient(false);
  lenient.add("memory lock", good);
  lenient.add("SCHED_FIFO", bad);
  EXPECT_EQ(lenient.failures(), 1U);
  EXPECT_FALSE(lenient.all_ok());
  EXPECT_FALSE(lenient.refuse_start());
  const std::string ls = lenient.summary();
  EXPECT_TRUE(contains(ls, "ok      memory lock: memory locked\n")) << ls;
  EXPECT_TRUE(contains(ls, "warning SCHED_FIFO: SCHED_FIFO 80 refused: EPERM (needs CAP_SYS_NICE or LimitRTPRIO)"))
      << ls;
  EXPECT_TRUE(contains(ls, "1 of 2 steps failed: running WITHOUT real-time guarantees")) << ls;

  RtSetupReport strict(true);
  strict.add("memory lock", good);
  strict.add("SCHED_FIFO", bad);
  EXPECT_TRUE(strict.refuse_start());
  const std::string ss = strict.summary();
  EXPECT_TRUE(contains(ss, "error   SCHED_FIFO: SCHED_FIFO 80 refused")) << ss;
  EXPECT_TRUE(contains(ss, "refusing to start")) << ss;

  RtSetupReport clean(true);
  clean.add("memory lock", good);
  EXPECT_FALSE(clean.refuse_start());
  EXPECT_TRUE(contains(clean.summary(), "all 1 steps succeeded")) << clean.summary();
}

TEST(RtSetupReport, WholeSetupInAForkedChild) {
  // Everything on the child's only thread, which then exits: as root it really runs at
  // SCHED_FIFO 80 with memory locked, for the microseconds it takes to write the report.
  for (bool require : {false, true}) {
    const int cpu = first_allowed_cpu();
    const std::string out = in_child([require, cpu] {
      RtSetupOptions o;
      o.require_rt = require;
      o.cpu = cpu;
      o.prefault_heap_bytes = 1024 * 1024;
      o.prefault_stack_bytes = 128 * 1024;
      CpuDmaLatency dma;
      const RtSetupReport rep = setup_this_thread_for_rt(o, dma);
      set_normal_scheduling(pthread_self());
      return std::string(rep.refuse_start() ? "R" : "-") + std::to_string(rep.failures()) + "|" + rep.summary();
    });
    ASSERT_GE(out.size(), 3U);
    const bool refused = out[0] == 'R';
    const int failures = std::atoi(out.c_str() + 1);
    const std::string summary = out.substr(out.find('|') + 1);
    for (const char* step :
         {"CPU affinity:", "memory lock:", "heap:", "stack:", "CPU DMA latency:", "SCHED_FIFO:", "kernel:"}) {
      EXPECT_TRUE(contains(summary, step)) << step << "\n" << summary;
    }
    EXPECT_EQ(refused, require && failures > 0) << summary;
    EXPECT_TRUE(contains(summary, "real-time set-up:")) << summary;
    // This machine's kernel decides whether the kernel step can succeed.
    if (!kernel_is_preempt_rt()) {
      EXPECT_GE(failures, 1) << summary;
    }
  }
}

}  // namespace
