// SPDX-License-Identifier: Apache-2.0
#pragma once
// An ideal drive bus for tests of what runs on core::DriveBus (the motion core, the daemon's
// RT cycle) without any field bus's code: every read delivers every position (unless dropped),
// the drives reach the requested state `delay` writes after the request, nothing is lost.
// The positions are the test's to set. Header-only.
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>

#include "pkmd/core/drive_bus.hpp"
#include "pkmd/common/types.hpp"

namespace pkmd::test {

class FakeBus final : public core::DriveBus {
 public:
  static constexpr std::size_t kDrives = 6;
  std::array<core::DriveInput, kDrives> in{};
  std::array<double, kDrives> current{};  // [A] as last written
  std::array<bool, kDrives> drop{};       // no position from drive j until cleared
  std::array<int, kDrives> resets{};      // reset_fault calls per drive
  std::array<core::LinkHealth, 2> links{};
  core::BusPhase bus_phase = core::BusPhase::operational;
  int enable_requests = 0, disable_requests = 0, writes = 0, waits = 0;
  int delay = 3;  // [writes] from a request to the drives in the requested state

  void set_positions(const StrutVec& q, double resolution) {
    for (std::size_t j = 0; j < kDrives; ++j)
      in[j].position = static_cast<std::int32_t>(std::lround(q(static_cast<Eigen::Index>(j)) / resolution));
  }

  void begin_cycle(std::int64_t) noexcept override {
    for (auto& d : in) d.fresh = false;
  }
  bool read(std::int64_t) noexcept override {
    bool all = true;
    for (std::size_t j = 0; j < kDrives; ++j) {
      in[j].fresh = !drop[j];
      all = all && in[j].fresh;
    }
    return all;
  }
  core::DriveInput input(std::size_t j) const noexcept override { return in[j]; }
  void set_current(std::size_t j, double amps) noexcept override { current[j] = amps; }
  // Nothing to sleep on: counted, and "cannot wait" (the caller reads again at once).
  int wait_for_inputs(std::int64_t) noexcept override {
    ++waits;
    return -1;
  }
  void write(std::int64_t) noexcept override {
    ++writes;
    for (auto& d : in) d.missed_in_a_row = d.fresh ? 0 : d.missed_in_a_row + 1;
    if (pending_ > 0 && --pending_ == 0) {
      for (auto& d : in)
        if (!d.faulted) d.state = target_;
    }
  }
  void request_enable(std::int64_t) noexcept override { request(core::DriveState::enabled, enable_requests); }
  void request_disable(std::int64_t) noexcept override { request(core::DriveState::disabled, disable_requests); }
  void reset_fault(std::size_t j, std::int64_t) noexcept override {
    ++resets[j];
    in[j].faulted = in[j].fault_reported = false;
    in[j].fault_code = 0;
    in[j].state = core::DriveState::disabled;
  }
  bool all_reached() const noexcept override {
    for (const auto& d : in)
      if (d.state != target_) return false;
    return true;
  }
  core::BusPhase phase() const noexcept override { return bus_phase; }
  std::size_t drive_count() const noexcept override { return kDrives; }
  std::size_t link_count() const noexcept override { return links.size(); }
  core::LinkHealth link(std::size_t b) const noexcept override { return links[b]; }

 private:
  void request(core::DriveState s, int& count) {
    ++count;
    target_ = s;
    pending_ = delay;
  }
  core::DriveState target_ = core::DriveState::disabled;
  int pending_ = 0;
};

}  // namespace pkmd::test
