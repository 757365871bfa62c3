// SPDX-License-Identifier: Apache-2.0
#include "pkmd/canopen/bus_budget.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "pkmd/canopen/eds.hpp"

namespace pkmd::canopen {
namespace {

std::string fixed(double v, int decimals) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

// Integral bit counts print without decimals; FD's fractional ones with two.
std::string bits_text(double bits) {
  return std::fabs(bits - std::round(bits)) < 1e-9 ? fixed(bits, 0) : fixed(bits, 2);
}

}  // namespace

double frame_nominal_bits(const BusConfig& bus, std::uint32_t n) noexcept {
  if (bus.fd && n > kClassicalMaxLen) {
    return fd_frame_nominal_bits(n, bus.bitrate, switches_bit_rate(bus) ? bus.data_bitrate : 0.0);
  }
  return static_cast<double>(classical_frame_bits(n));
}

BudgetReport compute_budget(const BusLayout& layout, double rate_hz) {
  BudgetReport r;
  r.rate_hz = rate_hz;
  for (std::size_t b = 0; b < layout.buses.size(); ++b) {
    const BusConfig& bus = layout.buses[b];
    BusBudget bb;
    bb.name = bus.name;
    bb.load_limit = bus.load_limit;
    // SYNC: classical always (its 0 or 1 byte gains nothing from FD).
    bb.frames_per_cycle = 1;
    bb.bits_per_cycle = static_cast<double>(classical_frame_bits(bus.sync_counter_overflow != 0 ? 1U : 0U));
    std::vector<std::uint32_t> rpdo_ids;
    for (std::size_t j = 0; j < layout.drives.size(); ++j) {
      const DriveConfig& d = layout.drives[j];
      if (d.bus != b) continue;
      if (d.tpdo.used()) {
        ++bb.frames_per_cycle;
        bb.bits_per_cycle += frame_nominal_bits(bus, d.tpdo.length_bytes());
      }
      // The statusword TPDO changes with the torque in CST (bits 11, 12): at worst one per
      // inhibit time, priced as that fraction of a frame per cycle (one per cycle without one).
      if (d.status_tpdo.used()) {
        // An inhibit time the drive does not take (none in its EDS) is no inhibit time.
        const Eds* eds = j < layout.commissioning.size() ? layout.commissioning[j].eds_data.get() : nullptr;
        const EdsEntry* inhibit = eds != nullptr ? eds->find(0x1801, 3) : nullptr;
        const bool inhibited =
            d.status_inhibit_100us != 0 && (eds == nullptr || (inhibit != nullptr && writable(inhibit->access)));
        const double per_cycle = !inhibited ? 1.0 : std::min(1.0, 1.0 / (rate_hz * 1e-4 * d.status_inhibit_100us));
        bb.bits_per_cycle += per_cycle * frame_nominal_bits(bus, d.status_tpdo.length_bytes());
      }
      if (d.rpdo.used()) {
        bool seen = false;
        for (std::uint32_t id : rpdo_ids) seen = seen || id == d.rpdo.cob_id;
        if (!seen) {
          rpdo_ids.push_back(d.rpdo.cob_id);
          ++bb.frames_per_cycle;
          bb.bits_per_cycle += frame_nominal_bits(bus, d.rpdo.length_bytes());
        }
      }
    }
    const double bits_available = bus.bitrate / rate_hz;
    bb.load = bits_available > 0.0 ? bb.bits_per_cycle / bits_available : std::numeric_limits<double>::infinity();
    // A hair of tolerance so that a layout exactly at its limit passes despite rounding.
    bb.within_limit = bb.load <= bus.load_limit + 1e-12;
    r.ok = r.ok && bb.within_limit;
    r.buses.push_back(bb);
  }
  return r;
}

std::string format_budget(const BudgetReport& r) {
  char hz[32];
  std::snprintf(hz, sizeof hz, "%g", r.rate_hz);  // 2000, or 2000.5 as configured
  std::string s = "bus budget at " + std::string(hz) + " Hz (worst case, cyclic frames):\n";
  for (const BusBudget& b : r.buses) {
    s += "  " + b.name + ": " + std::to_string(b.frames_per_cycle) + " frames, " + bits_text(b.bits_per_cycle) +
         " bit times per cycle, load " + fixed(100.0 * b.load, 1) + " % (limit " + fixed(100.0 * b.load_limit, 0) +
         " %) " + (b.within_limit ? "ok" : "OVER LIMIT") + "\n";
  }
  return s;
}

std::string check_budget(const BusLayout& layout, double rate_hz) {
  if (!(rate_hz > 0.0) || !std::isfinite(rate_hz)) return "control rate must be > 0 Hz for the bus budget";
  const BudgetReport r = compute_budget(layout, rate_hz);
  if (r.ok) return {};
  std::string over;
  for (const BusBudget& b : r.buses) {
    if (!b.within_limit) over += (over.empty() ? "" : ", ") + b.name;
  }
  return "bus load above its limit on " + over + "\n" + format_budget(r);
}

}  // namespace pkmd::canopen
