// SPDX-License-Identifier: Apache-2.0
// Hostile frames on the field bus. The input is a little program:
//
//   byte 0      set-up: bit 0 master receive filters on, bit 1 drive filters on, bit 2 start
//               up and enable the drives first (so the fuzzer's frames meet the operational
//               master), bit 3 CAN FD buses
//   then ops    one byte each (low 3 bits the op, the rest its argument), frames as
//               [id lo][id hi 3 bits | flags << 3][len][len data bytes]
//     0  one lockstep cycle (SYNC, drives step, master poll, end of cycle)
//     1  a frame onto bus (arg % 3) from a third endpoint (the master and the drives receive
//        it through the loopback bus, as from a babbling or broken node)
//     2  an error frame injected on bus (arg % 3) (any class bits and data)
//     3  a frame straight into drive (arg % 6)'s on_frame (any shape, even one no bus carries)
//     4  master set_target(arg % 5)
//     5  master fault_reset(arg % 6)
//     6  bus (arg % 3) bus-off on/off
//     7  time jumps by a 16-bit count of 10 us (a late RT thread), then a cycle
//
// Every frame also goes through each decoder directly, with round-trip checks. After every
// op: the master's counters are consistent with its transports' and with each other, every
// frame it sent was one the bus accepts, and no drive outputs more than its limit or outputs
// while not enabled.
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "fuzz_bytes.hpp"
#include "pkmd/canopen/cia402.hpp"
#include "pkmd/canopen/cob_id.hpp"
#include "pkmd/canopen/emcy.hpp"
#include "pkmd/canopen/heartbeat.hpp"
#include "pkmd/canopen/master.hpp"
#include "pkmd/canopen/nmt.hpp"
#include "pkmd/canopen/pdo.hpp"
#include "pkmd/canopen/sdo.hpp"
#include "pkmd/canopen/sync.hpp"
#include "pkmd/drivers/bus_error.hpp"
#include "pkmd/sim/emulated_drive.hpp"
#include "pkmd/sim/lockstep.hpp"
#include "pkmd/sim/plant_rig.hpp"
#include "pkmd/drivers/loopback.hpp"

namespace {

using namespace pkmd;
using namespace pkmd::canopen;
using pkmd::fuzz::Bytes;

Frame read_frame(Bytes& in) {
  Frame f;
  const std::uint8_t lo = in.u8();
  const std::uint8_t hi = in.u8();
  f.id = static_cast<std::uint32_t>(lo) | (static_cast<std::uint32_t>(hi & 0x07U) << 8U);
  f.flags = static_cast<std::uint8_t>((hi >> 3U) & 0x1FU);  // rtr err fd brs esi (eff: below)
  if ((f.flags & frame_flags::kEsi) != 0 && (lo & 0x80U) != 0) {
    f.flags = static_cast<std::uint8_t>(f.flags | frame_flags::kEff);
    f.id |= static_cast<std::uint32_t>(in.u16()) << 11U;
  }
  f.len = static_cast<std::uint8_t>(in.u8() % (kFdMaxLen + 1));  // Frame::data holds 64
  for (std::uint8_t i = 0; i < f.len; ++i) f.data[i] = in.u8();
  return f;
}

bool same_payload(const Frame& a, const Frame& b) {
  if (a.id != b.id || a.len != b.len || a.fd() != b.fd()) return false;
  for (std::size_t i = 0; i < a.len; ++i) {
    if (a.data[i] != b.data[i]) return false;
  }
  return true;
}

bool same(const SdoRequest& a, const SdoRequest& b) {
  return a.service == b.service && a.index == b.index && a.subindex == b.subindex && a.size == b.size &&
         a.value == b.value;
}
bool same(const SdoResponse& a, const SdoResponse& b) {
  return a.kind == b.kind && a.index == b.index && a.subindex == b.subindex && a.size == b.size && a.value == b.value &&
         a.abort_code == b.abort_code;
}

// Each codec on its own: never reads outside the frame, and what it accepts re-encodes.
void check_decoders(const Frame& f, const BusLayout& layout) {
  {
    NmtMessage m;
    if (decode_nmt(f, m) == DecodeResult::ok) {
      PKMD_FUZZ_CHECK(valid_nmt_command(static_cast<std::uint8_t>(m.command)) && m.node <= kMaxNodeId);
      PKMD_FUZZ_CHECK(same_payload(encode_nmt(m.command, m.node), f));
    }
  }
  {
    SyncMessage m;
    if (decode_sync(f, m) == DecodeResult::ok) {
      PKMD_FUZZ_CHECK(!m.has_counter || (m.counter >= 1 && m.counter <= kSyncCounterMax));
      PKMD_FUZZ_CHECK(same_payload(encode_sync(m.has_counter ? m.counter : 0), f));
    }
  }
  {
    std::uint8_t node = 0;
    Emcy e;
    if (decode_emcy(f, node, e) == DecodeResult::ok) {
      PKMD_FUZZ_CHECK(valid_node_id(node));
      PKMD_FUZZ_CHECK(same_payload(encode_emcy(node, e), f));
    }
  }
  {
    std::uint8_t node = 0;
    NmtState s = NmtState::boot_up;
    if (decode_heartbeat(f, node, s) == DecodeResult::ok) {
      PKMD_FUZZ_CHECK(valid_node_id(node) && valid_nmt_state(static_cast<std::uint8_t>(s)));
      PKMD_FUZZ_CHECK(same_payload(encode_heartbeat(node, s), f));
    }
  }
  {
    std::uint8_t node = 0;
    SdoRequest r;
    bool aborted = false;
    const DecodeResult d = decode_sdo_request(f, node, r, &aborted);
    PKMD_FUZZ_CHECK(!aborted || d == DecodeResult::bad_value);
    if (d == DecodeResult::ok) {
      PKMD_FUZZ_CHECK(valid_node_id(node));
      PKMD_FUZZ_CHECK(r.service == SdoService::upload || (r.size >= 1 && r.size <= 4));
      std::uint8_t node2 = 0;
      SdoRequest r2;
      PKMD_FUZZ_CHECK(decode_sdo_request(encode_sdo_request(node, r), node2, r2) == DecodeResult::ok);
      PKMD_FUZZ_CHECK(node2 == node && same(r, r2));
    }
  }
  {
    std::uint8_t node = 0;
    SdoResponse r;
    if (decode_sdo_response(f, node, r) == DecodeResult::ok) {
      PKMD_FUZZ_CHECK(valid_node_id(node) && r.size <= 4);
      (void)sdo_abort_name(r.abort_code);
      std::uint8_t node2 = 0;
      SdoResponse r2;
      PKMD_FUZZ_CHECK(decode_sdo_response(encode_sdo_response(node, r), node2, r2) == DecodeResult::ok);
      PKMD_FUZZ_CHECK(node2 == node && same(r, r2));
      // The client accepts or counts it, in any state.
      SdoClient c(node, 1000);
      Frame out;
      (void)c.on_frame(f);
      PKMD_FUZZ_CHECK(c.upload(r.index, r.subindex, 0, out));
      PKMD_FUZZ_CHECK(c.on_frame(f));
      // A segmented initiate is followed: pending, with the first segment request to send.
      PKMD_FUZZ_CHECK(c.status() != SdoStatus::pending ||
                      (r.kind == SdoResponseKind::segmented && c.take_frame(out) && out.data[0] == 0x60));
      PKMD_FUZZ_CHECK(c.status() != SdoStatus::done || c.size() >= 1);
    }
  }
  // The configured PDOs, generic unpack and the master's slot reads.
  for (const DriveConfig& d : layout.drives) {
    for (const PdoMapping* m : {&d.tpdo, &d.status_tpdo, &d.rpdo, &d.control_rpdo}) {
      std::array<std::uint32_t, kMaxPdoEntries> values{};
      if (pdo_unpack(*m, f, values) != DecodeResult::ok) continue;
      Frame g;
      PKMD_FUZZ_CHECK(pdo_pack(*m, values, g));
      std::array<std::uint32_t, kMaxPdoEntries> again{};
      PKMD_FUZZ_CHECK(pdo_unpack(*m, g, again) == DecodeResult::ok && again == values);
    }
  }
  // CiA 402 words taken from the payload.
  const auto w = static_cast<std::uint16_t>(get_le(f, 0, 2));
  const auto prev = static_cast<std::uint16_t>(get_le(f, 2, 2));
  const Cia402State s = decode_statusword(w);
  if (s != Cia402State::unknown) PKMD_FUZZ_CHECK(decode_statusword(encode_statusword(s, w)) == s);
  const Cia402Command c = decode_controlword(w, prev);
  (void)to_string(device_transition(s, c));
  // Bus errors: any frame folds into a status without breaking its state.
  drivers::BusStatus st;
  const drivers::BusErrorEvent e = drivers::decode_error_frame(f);
  drivers::apply_error_event(st, e);
  PKMD_FUZZ_CHECK(f.err() || (!e.bus_off && !e.state_known));
  PKMD_FUZZ_CHECK(st.error_frames == 1 && st.bus_off + st.error_passive + st.error_warning <= 1);
}

struct Hardware final : sim::DriveHardware {
  std::int32_t position = 0;
  double amps = 0.0;
  bool enabled = false;
  std::int32_t position_counts() override { return position += 7; }
  void apply_current(double a, bool e) override {
    amps = a;
    enabled = e;
  }
};

// The master and six emulated drives on three loopback buses, stepped in lockstep (as the
// CANopen tests' rig), plus one more endpoint per bus for the fuzzer's frames.
struct Rig {
  static constexpr std::int64_t kPeriod = 500'000;  // [ns]
  BusLayout layout = default_bus_layout();
  std::vector<std::unique_ptr<drivers::LoopbackBus>> buses;
  std::vector<std::unique_ptr<drivers::LoopbackEndpoint>> master_ports, drive_ports, intruders;
  std::array<Hardware, 6> hw{};
  std::vector<std::unique_ptr<sim::EmulatedDrive>> drives;
  std::unique_ptr<Master> master;
  std::int64_t now = 1'000'000'000;
  std::uint64_t cycles = 0;

  Rig(bool master_filters, bool drive_filters_on, bool fd) {
    drivers::LoopbackOptions o;
    o.fd = fd;
    std::vector<drivers::Transport*> transports;
    for (std::size_t b = 0; b < layout.buses.size(); ++b) {
      layout.buses[b].fd = fd;
      buses.push_back(std::make_unique<drivers::LoopbackBus>(layout.buses[b].name, o));
      master_ports.push_back(buses[b]->open());
      if (master_filters) master_ports.back()->set_filters(master_receive_filters(layout, b));
      transports.push_back(master_ports.back().get());
      intruders.push_back(buses[b]->open());
    }
    for (std::size_t j = 0; j < layout.drives.size(); ++j) {
      drive_ports.push_back(buses[layout.drives[j].bus]->open());
      if (drive_filters_on) drive_ports.back()->set_filters(sim::drive_receive_filters(layout.drives[j]));
      sim::EmulatedDriveConfig c;
      c.can = layout.drives[j];
      c.sync_period_ns = kPeriod;
      drives.push_back(std::make_unique<sim::EmulatedDrive>(c, hw[j], *drive_ports.back()));
    }
    master = std::make_unique<Master>(layout, transports);
    for (auto& d : drives) d->power_on(now);
  }

  void cycle() {
    master->begin_cycle(now);
    for (auto& d : drives) d->step(now);
    master->poll(now + sim::kLockstepCollectNs);
    master->end_cycle(now + sim::kLockstepFinishNs);
    Frame f;
    for (auto& p : intruders) {  // what the master and drives sent: only shapes the bus takes
      while (p->receive(f) == drivers::IoResult::ok) PKMD_FUZZ_CHECK(f.err() || valid_shape(f));
    }
    now += kPeriod;
    ++cycles;
  }

  void check() const {
    PKMD_FUZZ_CHECK(master->cycles() == cycles);
    for (std::size_t b = 0; b < master->bus_count(); ++b) {
      const BusHealth h = master->bus_health(b);
      // Every frame the master took off its transport was counted once, by kind.
      PKMD_FUZZ_CHECK(h.error_frames == h.transport.error_frames);
      PKMD_FUZZ_CHECK(h.unknown_frames + h.malformed_frames <= h.transport.rx_frames);
      // The master never builds a frame the bus refuses.
      PKMD_FUZZ_CHECK(h.last_send_error != drivers::IoResult::invalid_frame);
      std::uint64_t malformed = 0;
      for (std::size_t j = 0; j < master->drive_count(); ++j) {
        if (master->drive(j).bus == b) malformed += master->drive(j).malformed;
      }
      PKMD_FUZZ_CHECK(malformed == h.malformed_frames);
    }
    for (std::size_t j = 0; j < master->drive_count(); ++j) {
      const DriveStatus& s = master->drive(j);
      PKMD_FUZZ_CHECK(s.tpdo_missed_in_a_row <= s.tpdo_missed && s.tpdo_missed <= cycles);
      PKMD_FUZZ_CHECK(s.tpdo_late <= master->bus_health(s.bus).transport.rx_frames);
      PKMD_FUZZ_CHECK(static_cast<unsigned>(s.state) <= static_cast<unsigned>(Cia402State::fault));
      PKMD_FUZZ_CHECK(valid_nmt_state(static_cast<std::uint8_t>(s.nmt)));
      PKMD_FUZZ_CHECK(s.emcy_latched == (s.emcy_code != 0));
      const sim::EmulatedDrive& d = *drives[j];
      const double limit = d.config().current_limit;
      PKMD_FUZZ_CHECK(std::isfinite(d.commanded_current()) && std::fabs(d.commanded_current()) <= limit);
      PKMD_FUZZ_CHECK(std::isfinite(hw[j].amps) && std::fabs(hw[j].amps) <= limit);
      // Torque only from an enabled drive (quick stop holds the stage on at zero torque).
      if (hw[j].enabled && hw[j].amps != 0.0) PKMD_FUZZ_CHECK(d.state() == Cia402State::operation_enabled);
      if (d.output_enabled()) PKMD_FUZZ_CHECK(d.state() == Cia402State::operation_enabled);
      PKMD_FUZZ_CHECK(valid_nmt_state(static_cast<std::uint8_t>(d.nmt_state())));
      PKMD_FUZZ_CHECK(d.counters().sdo_aborts <= d.counters().sdo_requests);
    }
  }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Bytes in(data, size);
  const std::uint8_t setup = in.u8();
  Rig rig((setup & 1U) != 0, (setup & 2U) != 0, (setup & 8U) != 0);
  if ((setup & 4U) != 0) {
    rig.master->start(rig.now);
    for (int k = 0; k < 200 && rig.master->phase() == MasterPhase::starting; ++k) rig.cycle();
    rig.master->set_target(Cia402Target::operation_enabled, rig.now);
    for (int k = 0; k < 50 && !rig.master->all_reached(); ++k) rig.cycle();
    rig.check();
  }
  std::array<bool, 3> bus_off{};
  // Bounded work per input (libFuzzer's timeout is for hangs, not for long programs).
  for (int ops = 0; ops < 4096 && !in.empty() && rig.cycles < 3000; ++ops) {
    const std::uint8_t op = in.u8();
    const unsigned arg = op >> 3U;
    switch (op & 7U) {
      case 0: rig.cycle(); break;
      case 1: {
        const Frame f = read_frame(in);
        check_decoders(f, rig.layout);
        (void)rig.intruders[arg % 3]->send(f);
        break;
      }
      case 2: {
        Frame f = read_frame(in);
        f.flags = static_cast<std::uint8_t>(f.flags | frame_flags::kErr);
        check_decoders(f, rig.layout);
        rig.buses[arg % 3]->inject_error_frame(f);
        break;
      }
      case 3: {
        const Frame f = read_frame(in);
        check_decoders(f, rig.layout);
        rig.drives[arg % 6]->on_frame(f, rig.now);
        break;
      }
      case 4: rig.master->set_target(static_cast<Cia402Target>(arg % 5), rig.now); break;
      case 5: rig.master->fault_reset(arg % 6, rig.now); break;
      case 6:
        bus_off[arg % 3] = !bus_off[arg % 3];
        rig.buses[arg % 3]->set_bus_off(bus_off[arg % 3]);
        break;
      case 7:
        rig.now += static_cast<std::int64_t>(in.u16()) * 10'000;
        rig.cycle();
        break;
      default: break;
    }
    rig.check();
  }
  return 0;
}
