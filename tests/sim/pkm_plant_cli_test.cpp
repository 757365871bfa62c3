// SPDX-License-Identifier: Apache-2.0
// pkm-plant as a process: --help, refusals with their exit codes, SocketCAN missing from
// the kernel (this machine), and the in-process self-test with a fault and its summary.
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <cerrno>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#ifndef AF_CAN
#define AF_CAN 29
#endif

namespace {

struct Proc {
  int code = -1;
  std::string out;
};

Proc run(const std::string& args) {
  Proc r;
  FILE* p = popen((std::string(PKM_PLANT) + " " + args + " 2>&1").c_str(), "r");
  if (!p) return r;
  char buf[4096];
  std::size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int status = pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

bool kernel_has_can() {
  const int fd = ::socket(AF_CAN, SOCK_RAW, 1);
  if (fd >= 0) {
    ::close(fd);
    return true;
  }
  return errno != EAFNOSUPPORT;
}

}  // namespace

TEST(PkmPlantCli, HelpStatesClocksFaultsAndExitCodes) {
  const Proc r = run("--help");
  EXPECT_EQ(r.code, 0) << r.out;
  for (const char* s : {"--bus", "--clock", "--fault", "--duration", "--summary-json", "--self-test", "lockstep",
                        "wall", "drive_fault", "bus_off", "Exit codes", "EAFNOSUPPORT"})
    EXPECT_NE(r.out.find(s), std::string::npos) << s;
}

TEST(PkmPlantCli, NoKernelSocketCanIsAClearError) {
  if (kernel_has_can()) GTEST_SKIP() << "this kernel has SocketCAN";
  const Proc r = run("--bus socketcan:vcan0 --duration 0.1");
  EXPECT_EQ(r.code, 69) << r.out;  // EX_UNAVAILABLE, as pkmd's buses that cannot be brought up
  EXPECT_NE(r.out.find("EAFNOSUPPORT"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("vcan0"), std::string::npos) << r.out;
}

TEST(PkmPlantCli, BadFaultSyntaxIsAUsageError) {
  Proc r = run("--bus socketcan:vcan0 --fault meltdown:1@1");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("unknown kind 'meltdown'"), std::string::npos) << r.out;
  r = run("--bus socketcan:vcan0 --fault drive_fault:3=0x2310");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("KIND[:DRIVE][=VALUE]@SECONDS"), std::string::npos) << r.out;
  r = run("--bus socketcan:vcan0 --fault bus_off@1");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("loopback"), std::string::npos) << r.out;
}

TEST(PkmPlantCli, OtherUsageErrors) {
  Proc r = run("--clock sundial");
  EXPECT_EQ(r.code, 2) << r.out;
  r = run("--bus nonsense:x");
  EXPECT_EQ(r.code, 2) << r.out;
  r = run("--bus loopback --bus loopback --bus loopback --bus loopback");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("overrides can.buses in order"), std::string::npos) << r.out;
  r = run("--config /nonexistent/pkmd.yaml");
  EXPECT_EQ(r.code, 66) << r.out;  // EX_NOINPUT, as pkmd's
}

TEST(PkmPlantCli, LoopbackIsRefusedWithoutSelfTest) {
  const Proc r = run("--duration 0.1");  // the default layout: three loopback buses
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("loopback"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("--self-test"), std::string::npos) << r.out;
}

TEST(PkmPlantCli, SelfTestWithAFaultAndTheSummary) {
  const std::string json_path = ::testing::TempDir() + "pkm_plant_summary.json";
  const Proc r = run("--config " PKMD_SOURCE_DIR
                     "/config/palida.yaml --self-test --duration 1.2 "
                     "--fault drive_fault:2=0x2310@1.0 --fault silence:5@1.1 --fault block@5 --summary-json " +
                     json_path);
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("self-test: master operational, drives enabled"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("applied drive_fault:2=0x2310@1"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("pending block@5"), std::string::npos) << r.out;
  std::ifstream f(json_path);
  ASSERT_TRUE(f) << json_path;
  const auto s = nlohmann::json::parse(f);
  EXPECT_EQ(s["clock"], "lockstep");
  EXPECT_NEAR(s["simulated_time_s"].get<double>(), 1.2, 0.5);
  EXPECT_EQ(s["faults"]["applied_count"], 2);
  EXPECT_EQ(s["faults"]["by_kind"]["drive_fault"], 1);
  ASSERT_EQ(s["drives"].size(), 6U);
  EXPECT_EQ(s["drives"][2]["last_emcy"], "0x2310");
  EXPECT_GE(s["drives"][2]["emcy_sent"].get<int>(), 1);
  EXPECT_GT(s["drives"][5]["tx_dropped"].get<int>(), 0);
  EXPECT_TRUE(s["drives"][5]["faults"]["silent"].get<bool>());
  EXPECT_GT(s["drives"][0]["syncs"].get<int>(), 1000);
}

// --summary-json is written as a new regular file: a symlink planted at its name is refused and
// its target left alone (it was followed: as root, any file could be overwritten).
TEST(PkmPlantCli, ASummaryJsonNamedByASymlinkIsRefusedAndItsTargetUntouched) {
  const std::string dir = ::testing::TempDir();
  const std::string victim = dir + "pkm_plant_victim.txt", link = dir + "pkm_plant_link.json";
  ::unlink(link.c_str());
  {
    std::ofstream v(victim);
    v << "victim\n";
  }
  ASSERT_EQ(::symlink(victim.c_str(), link.c_str()), 0);
  const Proc r =
      run("--config " PKMD_SOURCE_DIR "/config/palida.yaml --self-test --duration 0.2 --summary-json " + link);
  EXPECT_EQ(r.code, 73) << r.out;  // EX_CANTCREAT
  EXPECT_NE(r.out.find("cannot write"), std::string::npos) << r.out;
  std::ifstream v(victim);
  std::string text;
  std::getline(v, text);
  EXPECT_EQ(text, "victim");
  ::unlink(link.c_str());
  ::unlink(victim.c_str());
}
