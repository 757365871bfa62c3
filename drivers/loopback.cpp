// SPDX-License-Identifier: Apache-2.0
#include "pkmd/drivers/loopback.hpp"

#include <algorithm>
#include <array>
#include <bit>

namespace pkmd::drivers {

struct LoopbackBus::Port {
  std::atomic<bool> open{false};
  // rings[s]: frames from sender port s; the last one is the fault injector's.
  std::vector<std::unique_ptr<rt::SpscRing<Entry>>> rings;
  std::array<CanFilter, kMaxFilters> filters{};
  std::size_t filter_count = 0;
  std::atomic<std::uint64_t> tx_frames{0}, rx_frames{0}, tx_dropped{0}, rx_dropped{0}, tx_errors{0}, error_frames{0};
  BusStatus status;  // receiving thread only
};

LoopbackBus::LoopbackBus(std::string name, LoopbackOptions options) : name_(std::move(name)), options_(options) {
  if (options_.max_endpoints == 0) options_.max_endpoints = 1;
  ports_ = std::make_unique<Port[]>(options_.max_endpoints);
}

LoopbackBus::~LoopbackBus() = default;

std::unique_ptr<LoopbackEndpoint> LoopbackBus::open() {
  for (std::size_t p = 0; p < options_.max_endpoints; ++p) {
    Port& port = ports_[p];
    if (port.open.load(std::memory_order_acquire)) continue;
    if (port.rings.empty()) {
      const std::size_t capacity = std::bit_ceil(std::max<std::size_t>(options_.queue_capacity, 2));
      for (std::size_t s = 0; s <= options_.max_endpoints; ++s) {
        port.rings.push_back(std::make_unique<rt::SpscRing<Entry>>(capacity));
      }
    } else {  // a reused port starts empty: frames for its previous owner are not its own
      Entry e;
      for (auto& r : port.rings) {
        while (r->try_pop(e)) {}
      }
    }
    port.filter_count = 0;
    port.status = {};
    port.tx_frames = port.rx_frames = port.tx_dropped = port.rx_dropped = port.tx_errors = port.error_frames = 0;
    port.open.store(true, std::memory_order_release);
    return std::unique_ptr<LoopbackEndpoint>(new LoopbackEndpoint(*this, p));
  }
  return nullptr;
}

void LoopbackBus::close(std::size_t port) noexcept { ports_[port].open.store(false, std::memory_order_release); }

std::size_t LoopbackBus::open_endpoints() const noexcept {
  std::size_t n = 0;
  for (std::size_t p = 0; p < options_.max_endpoints; ++p) n += ports_[p].open.load(std::memory_order_acquire) ? 1 : 0;
  return n;
}

void LoopbackBus::deliver(std::size_t from, const Frame& f) noexcept {
  const std::uint64_t seq = seq_.fetch_add(1, std::memory_order_relaxed);
  Entry e{seq, f};
  e.frame.timestamp_ns = drivers::frame_clock_ns();
  for (std::size_t r = 0; r < options_.max_endpoints; ++r) {
    if (r == from) continue;  // never to the sender (no CAN_RAW_RECV_OWN_MSGS)
    Port& port = ports_[r];
    if (!port.open.load(std::memory_order_acquire)) continue;
    if (!f.err() && !filters_accept({port.filters.data(), port.filter_count}, f)) continue;
    if (!port.rings[from]->try_push(e)) port.rx_dropped.fetch_add(1, std::memory_order_relaxed);
  }
}

IoResult LoopbackBus::send_from(std::size_t port, const Frame& f) noexcept {
  Port& p = ports_[port];
  if (f.err() || !drivers::valid_shape(f) || (f.fd() && !options_.fd)) {
    p.tx_errors.fetch_add(1, std::memory_order_relaxed);
    return IoResult::invalid_frame;
  }
  if (bus_off()) {
    p.tx_errors.fetch_add(1, std::memory_order_relaxed);
    return IoResult::bus_off;
  }
  deliver(port, f);
  p.tx_frames.fetch_add(1, std::memory_order_relaxed);
  return IoResult::ok;
}

IoResult LoopbackBus::receive_at(std::size_t port, Frame& f) noexcept {
  Port& p = ports_[port];
  rt::SpscRing<Entry>* best = nullptr;
  const Entry* best_entry = nullptr;
  for (auto& ring : p.rings) {
    const Entry* e = ring->front();
    if (e != nullptr && (best_entry == nullptr || e->seq < best_entry->seq)) {
      best = ring.get();
      best_entry = e;
    }
  }
  if (best == nullptr || best_entry == nullptr) return IoResult::would_block;
  f = best_entry->frame;
  best->pop_front();
  if (f.err()) {
    p.error_frames.fetch_add(1, std::memory_order_relaxed);
    apply_error_event(p.status, decode_error_frame(f));
  } else {
    p.rx_frames.fetch_add(1, std::memory_order_relaxed);
  }
  return IoResult::ok;
}

void LoopbackBus::set_bus_off(bool off) noexcept {
  const bool was = bus_off_.exchange(off, std::memory_order_acq_rel);
  if (was == off) return;
  inject_error_frame(off ? make_bus_off_frame() : make_restarted_frame());
}

void LoopbackBus::inject_error_frame(const Frame& f) noexcept {
  if (!f.err()) return;
  deliver(options_.max_endpoints, f);
}

LoopbackEndpoint::~LoopbackEndpoint() { bus_.close(port_); }

IoResult LoopbackEndpoint::send(const Frame& f) noexcept { return bus_.send_from(port_, f); }

IoResult LoopbackEndpoint::receive(Frame& f) noexcept { return bus_.receive_at(port_, f); }

IoResult LoopbackEndpoint::set_filters(std::span<const CanFilter> filters) noexcept {
  if (filters.size() > kMaxFilters) return IoResult::invalid_frame;
  LoopbackBus::Port& p = bus_.ports_[port_];
  for (std::size_t i = 0; i < filters.size(); ++i) p.filters[i] = filters[i];
  p.filter_count = filters.size();
  return IoResult::ok;
}

TransportCounters LoopbackEndpoint::counters() const noexcept {
  const LoopbackBus::Port& p = bus_.ports_[port_];
  TransportCounters c;
  c.tx_frames = p.tx_frames.load(std::memory_order_relaxed);
  c.rx_frames = p.rx_frames.load(std::memory_order_relaxed);
  c.tx_dropped = p.tx_dropped.load(std::memory_order_relaxed);
  c.rx_dropped = p.rx_dropped.load(std::memory_order_relaxed);
  c.tx_errors = p.tx_errors.load(std::memory_order_relaxed);
  c.error_frames = p.error_frames.load(std::memory_order_relaxed);
  return c;
}

BusStatus LoopbackEndpoint::bus_status() const noexcept { return bus_.ports_[port_].status; }

LoopbackBus& LoopbackRegistry::bus(const std::string& name, const LoopbackOptions& options) {
  auto it = buses_.find(name);
  if (it == buses_.end()) it = buses_.emplace(name, std::make_unique<LoopbackBus>(name, options)).first;
  return *it->second;
}

LoopbackBus* LoopbackRegistry::find(const std::string& name) noexcept {
  auto it = buses_.find(name);
  return it == buses_.end() ? nullptr : it->second.get();
}

}  // namespace pkmd::drivers
