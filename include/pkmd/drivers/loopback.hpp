// SPDX-License-Identifier: Apache-2.0
#pragma once
// The in-process CAN bus: the embedded default, so that the daemon, the emulated drives and
// the plant run on any Linux machine without kernel CAN or privileges. Same semantics as a
// SocketCAN raw socket on a real bus (transport.hpp): every frame sent by one endpoint reaches
// every other open endpoint whose filters accept it, in send order, never the sender.
//
// Queues: every (sender, receiver) pair has its own bounded lock-free SPSC ring, preallocated
// when the receiver opens, so each ring has exactly one producer (the sender's sending thread)
// and one consumer (the receiver's receiving thread) whatever threads the endpoints live on.
// A global sequence number taken at send lets the receiver merge its rings back into send
// order. A full ring drops the frame and counts it at the receiver (rx_dropped), as a socket
// whose receive buffer overflowed would.
//
// Threading rules: open endpoints, set filters and close endpoints before traffic starts (or
// while no thread uses the bus); then each endpoint may have one sending thread and one
// receiving thread. Fault injection (set_bus_off, inject_error_frame) is one more producer:
// call it from one thread at a time. Several buses are several objects; LoopbackRegistry
// finds them by name for "loopback:NAME" specs.
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "pkmd/rt/spsc_ring.hpp"
#include "pkmd/drivers/transport.hpp"

namespace pkmd::drivers {

struct LoopbackOptions {
  std::size_t max_endpoints = 8;     // endpoints open at once
  std::size_t queue_capacity = 128;  // frames per (sender, receiver) pair, rounded up to a power of 2 (>= 2)
  bool fd = false;                   // the bus carries CAN FD frames (else they are refused)
};

class LoopbackEndpoint;

class LoopbackBus {
 public:
  explicit LoopbackBus(std::string name = "default", LoopbackOptions options = {});
  ~LoopbackBus();
  LoopbackBus(const LoopbackBus&) = delete;
  LoopbackBus& operator=(const LoopbackBus&) = delete;

  // A new endpoint (allocates its queues), or nullptr when max_endpoints are open. The
  // endpoint must not outlive the bus.
  std::unique_ptr<LoopbackEndpoint> open();

  // Fault injection: every controller on the bus goes bus-off (a bus-off error frame to every
  // endpoint; sends fail with kBusOff), or recovers (a "restarted" error frame).
  void set_bus_off(bool off) noexcept;
  bool bus_off() const noexcept { return bus_off_.load(std::memory_order_acquire); }
  // Deliver an error frame (bus_error.hpp encoding) to every endpoint.
  void inject_error_frame(const Frame& f) noexcept;

  const std::string& name() const noexcept { return name_; }
  const LoopbackOptions& options() const noexcept { return options_; }
  std::size_t open_endpoints() const noexcept;

 private:
  friend class LoopbackEndpoint;
  struct Entry {
    std::uint64_t seq = 0;
    Frame frame;
  };
  struct Port;

  IoResult send_from(std::size_t port, const Frame& f) noexcept;
  IoResult receive_at(std::size_t port, Frame& f) noexcept;
  void deliver(std::size_t from, const Frame& f) noexcept;
  void close(std::size_t port) noexcept;

  std::string name_;
  LoopbackOptions options_;
  std::unique_ptr<Port[]> ports_;
  std::atomic<std::uint64_t> seq_{0};
  std::atomic<bool> bus_off_{false};
};

class LoopbackEndpoint final : public Transport {
 public:
  ~LoopbackEndpoint() override;

  IoResult send(const Frame& f) noexcept override;
  IoResult receive(Frame& f) noexcept override;
  IoResult set_filters(std::span<const CanFilter> filters) noexcept override;
  TransportCounters counters() const noexcept override;
  // From the receiving thread (it is updated there, as error frames are received).
  BusStatus bus_status() const noexcept override;
  bool fd_enabled() const noexcept override { return bus_.options().fd; }
  const char* kind() const noexcept override { return "loopback"; }

  LoopbackBus& bus() noexcept { return bus_; }
  std::size_t port() const noexcept { return port_; }

 private:
  friend class LoopbackBus;
  LoopbackEndpoint(LoopbackBus& bus, std::size_t port) noexcept : bus_(bus), port_(port) {}
  LoopbackBus& bus_;
  std::size_t port_;
};

// Loopback buses by name, created on first use: "loopback:can0" in two places is one bus.
class LoopbackRegistry {
 public:
  // The bus called name; options apply only when it is created here.
  LoopbackBus& bus(const std::string& name, const LoopbackOptions& options = {});
  LoopbackBus* find(const std::string& name) noexcept;
  std::size_t size() const noexcept { return buses_.size(); }

 private:
  std::map<std::string, std::unique_ptr<LoopbackBus>> buses_;
};

}  // namespace pkmd::drivers
