// SPDX-License-Identifier: Apache-2.0
#pragma once
// One CAN frame as every floor above the transports sees it: classical or FD, fixed size,
// trivially copyable, so that queues of frames are preallocated arrays and the cyclic path
// never allocates. Deliberately not the kernel's struct can_frame/canfd_frame: the flags
// (rtr/err/eff) live in their own byte instead of the identifier's top bits, so that codecs
// compare identifiers without masking, and the receive timestamp travels with the frame.
// The transports convert to and from the kernel layout at the system-call boundary.
#include <array>
#include <cstddef>
#include <cstdint>
#include <ctime>
#include <initializer_list>

namespace pkmd::drivers {

inline constexpr std::uint8_t kClassicalMaxLen = 8;           // [bytes]
inline constexpr std::uint8_t kFdMaxLen = 64;                 // [bytes]
inline constexpr std::uint32_t kStandardIdMask = 0x7FF;       // 11-bit identifier
inline constexpr std::uint32_t kExtendedIdMask = 0x1FFFFFFF;  // 29-bit identifier

// Bits of Frame::flags.
namespace frame_flags {
inline constexpr std::uint8_t kRtr = 1U << 0;  // remote transmission request (classical only)
inline constexpr std::uint8_t kErr = 1U << 1;  // error frame: id = error class, see drivers/bus_error.hpp
inline constexpr std::uint8_t kFd = 1U << 2;   // CAN FD format (FDF), len up to 64
inline constexpr std::uint8_t kBrs = 1U << 3;  // FD bit-rate switch: data phase at the data bit rate
inline constexpr std::uint8_t kEsi = 1U << 4;  // FD error-state indicator of the sender (received only)
inline constexpr std::uint8_t kEff = 1U << 5;  // 29-bit (extended) identifier
}  // namespace frame_flags

// The clock of Frame::timestamp_ns [ns, CLOCK_REALTIME, as SO_TIMESTAMPNS stamps kernel
// frames]: what a receive time is compared with. vDSO: no system call.
inline std::int64_t frame_clock_ns() noexcept {
  timespec ts{};
  ::clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

struct Frame {
  std::uint32_t id = 0;                        // identifier without flags (11 bits, 29 with kEff); error class if kErr
  std::uint8_t flags = 0;                      // frame_flags bits
  std::uint8_t len = 0;                        // payload length [bytes]: 0..8 classical, a valid FD length if kFd
  std::array<std::uint8_t, kFdMaxLen> data{};  // payload; bytes past len are zero from codecs
  std::int64_t timestamp_ns = 0;               // receive time [ns, CLOCK_REALTIME like SO_TIMESTAMPNS]; 0 = unknown

  constexpr bool rtr() const noexcept { return (flags & frame_flags::kRtr) != 0; }
  constexpr bool err() const noexcept { return (flags & frame_flags::kErr) != 0; }
  constexpr bool fd() const noexcept { return (flags & frame_flags::kFd) != 0; }
  constexpr bool brs() const noexcept { return (flags & frame_flags::kBrs) != 0; }
  constexpr bool eff() const noexcept { return (flags & frame_flags::kEff) != 0; }
  // A plain data frame with an 11-bit identifier: the only kind CANopen (CiA 301) uses here.
  constexpr bool is_standard_data() const noexcept {
    return (flags & (frame_flags::kRtr | frame_flags::kErr | frame_flags::kEff)) == 0;
  }
};

// A classical data frame with an 11-bit id and the given payload (at most 8 bytes, extra ignored).
constexpr Frame make_frame(std::uint32_t id, std::initializer_list<std::uint8_t> bytes) noexcept {
  Frame f;
  f.id = id & kStandardIdMask;
  for (std::uint8_t b : bytes) {
    if (f.len == kClassicalMaxLen) break;
    f.data[f.len++] = b;
  }
  return f;
}

// CAN FD payload lengths (ISO 11898-1:2015, DLC 9..15 -> 12, 16, 20, 24, 32, 48, 64 bytes).
constexpr std::uint8_t fd_dlc_to_len(std::uint8_t dlc) noexcept {
  constexpr std::array<std::uint8_t, 16> kLen{0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64};
  return kLen[dlc & 0x0FU];
}
// Smallest DLC whose length holds len bytes (len > 64 gives 15).
constexpr std::uint8_t fd_len_to_dlc(std::size_t len) noexcept {
  for (std::uint8_t dlc = 0; dlc < 15; ++dlc) {
    if (fd_dlc_to_len(dlc) >= len) return dlc;
  }
  return 15;
}
// The payload length an FD frame must really carry to hold len bytes (padding is sent).
constexpr std::uint8_t fd_padded_len(std::size_t len) noexcept { return fd_dlc_to_len(fd_len_to_dlc(len)); }
constexpr bool valid_fd_len(std::size_t len) noexcept { return len <= kFdMaxLen && fd_padded_len(len) == len; }

// A frame's shape is legal on the wire: classical up to 8 bytes, FD at an FD length, no RTR in FD.
constexpr bool valid_shape(const Frame& f) noexcept {
  const std::uint32_t mask = f.eff() ? kExtendedIdMask : kStandardIdMask;
  if ((f.id & ~mask) != 0 && !f.err()) return false;
  if (f.fd()) return !f.rtr() && valid_fd_len(f.len);
  return f.len <= kClassicalMaxLen && !f.brs();
}

// Why a codec refused a frame. Decoders never throw; the caller counts and moves on.
enum class DecodeResult : std::uint8_t {
  ok,
  wrong_id,      // not this kind of frame (or not for this node)
  wrong_length,  // right identifier, wrong payload length (DLC)
  bad_value,     // right shape, a field out of its range (unknown NMT state, SYNC counter 0, ...)
  not_data,      // RTR, error or 29-bit frame where a CANopen data frame was expected
};

constexpr const char* to_string(DecodeResult r) noexcept {
  switch (r) {
    case DecodeResult::ok: return "ok";
    case DecodeResult::wrong_id: return "wrong identifier";
    case DecodeResult::wrong_length: return "wrong length";
    case DecodeResult::bad_value: return "value out of range";
    case DecodeResult::not_data: return "not a standard data frame";
  }
  return "?";
}

// Little-endian field access (CANopen transmits every numeric object little-endian, CiA 301).
constexpr std::uint32_t get_le(const Frame& f, std::size_t offset, std::size_t bytes) noexcept {
  std::uint32_t v = 0;
  for (std::size_t i = 0; i < bytes && offset + i < kFdMaxLen; ++i) {
    v |= static_cast<std::uint32_t>(f.data[offset + i]) << (8U * i);
  }
  return v;
}
constexpr void put_le(Frame& f, std::size_t offset, std::size_t bytes, std::uint32_t v) noexcept {
  for (std::size_t i = 0; i < bytes && offset + i < kFdMaxLen; ++i) {
    f.data[offset + i] = static_cast<std::uint8_t>(v >> (8U * i));
  }
}

}  // namespace pkmd::drivers
