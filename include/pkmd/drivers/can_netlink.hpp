// SPDX-License-Identifier: Apache-2.0
#pragma once
// A SocketCAN interface as the kernel describes it over rtnetlink (RTM_GETLINK, what
// `ip -details -statistics link show can0` prints): up or down, its link kind ("can" for a
// controller, "vcan"/"vxcan" for a virtual bus), and for a controller its bit timing, data
// bit timing (CAN FD), controller state, error counters and restart-ms
// (IFLA_LINKINFO/IFLA_INFO_DATA, linux/can/netlink.h). pkmd reads it once per socketcan bus at
// start-up and refuses to run on an interface whose bit rate is not the configured one: a
// bus at the wrong rate is a bus every frame of pkmd's disturbs.
//
// Off the RT path (start-up, status requests): allocates, no exceptions. parse_can_link_reply
// is pure (the kernel's reply as bytes, tested from replies built in the test);
// query_can_interface does the system calls: one NETLINK_ROUTE socket per call, a request by
// name, a reply within 1 s into a bounded buffer, every call checked.
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>

namespace pkmd::drivers {

// The controller's state as the kernel reports it (enum can_state): the fault confinement
// states of ISO 11898-1, and stopped (interface down) and sleeping.
enum class CanLinkState : std::uint8_t { error_active, error_warning, error_passive, bus_off, stopped, sleeping };
const char* to_string(CanLinkState s) noexcept;  // "error-active", "bus-off", ... (as ip -details prints)

struct CanInterfaceInfo {
  std::string name;                       // IFLA_IFNAME
  int index = 0;                          // ifi_index
  std::uint16_t link_type = 0;            // ifi_type: ARPHRD_CAN (280) for every CAN interface, real or virtual
  std::string kind;                       // IFLA_INFO_KIND: "can" (a controller), "vcan", "vxcan"; "" none given
  bool up = false;                        // IFF_UP: administratively up (ip link set NAME up)
  std::optional<std::uint8_t> operstate;  // IFLA_OPERSTATE (IF_OPER_*, linux/if.h)
  std::optional<std::uint32_t> mtu;       // IFLA_MTU [bytes]: 16 classical CAN, 72 CAN FD
  std::optional<std::uint32_t> bitrate;   // nominal bit rate [bit/s]; none: no bit timing (virtual, or not set)
  std::optional<std::uint32_t> sample_point_permille;       // [1/1000 of the bit time]: 875 = 87.5 %
  std::optional<std::uint32_t> data_bitrate;                // CAN FD data phase [bit/s]
  std::optional<std::uint32_t> data_sample_point_permille;  // [1/1000 of the data bit time]
  std::optional<std::uint32_t> ctrlmode;                    // CAN_CTRLMODE_* flags in force
  bool fd = false;                    // carries CAN FD: CAN_CTRLMODE_FD (a controller), MTU 72 (a virtual bus)
  std::optional<CanLinkState> state;  // none: not reported, or a state unknown here
  std::optional<std::uint16_t> tx_errors, rx_errors;  // IFLA_CAN_BERR_COUNTER
  std::optional<std::uint32_t> restart_ms;            // automatic restart after bus-off [ms]; 0 = none

  bool is_can() const noexcept;      // link type ARPHRD_CAN
  bool is_virtual() const noexcept;  // kind "vcan" or "vxcan": no bit timing, no controller
};

struct CanNetlinkResult {
  CanInterfaceInfo info;  // valid when ok(); empty otherwise
  std::string error;      // why not: names the interface (query) or the bad byte offset (parse)
  int err = 0;            // errno of the failing call or of the kernel's NLMSG_ERROR; 0 otherwise
  bool ok() const noexcept { return error.empty(); }
};

// The kernel's reply to RTM_GETLINK for one interface: netlink messages (nlmsghdr) carrying one
// RTM_NEWLINK (ifinfomsg + rtattrs), or an NLMSG_ERROR. Every length is checked against the
// buffer and each nested attribute against its container; a reply cut short, an attribute
// running past its container, a fixed-size attribute of the wrong size, or a kernel error
// (-ENODEV: no such interface) is an error value, never a read outside `reply`.
CanNetlinkResult parse_can_link_reply(std::span<const std::uint8_t> reply);

// Asks the kernel for interface `ifname` (RTM_GETLINK with IFLA_IFNAME). A missing interface
// is an error with err = ENODEV naming it; a non-CAN interface ("lo") is a result whose
// is_can() is false.
CanNetlinkResult query_can_interface(std::string_view ifname);

// Relative difference between the configured and the interface's bit rate tolerated as the
// same rate: the kernel stores the rate its clock and prescaler reach, which may differ from
// the requested one by a little. 1 % is below any two standard rates' difference.
inline constexpr double kCanBitrateTolerance = 0.01;

// "" when the interface can carry the configured bus: a CAN interface, up, not bus-off, and
// for a controller ("can") at the configured bit rate [bit/s] and, when `fd`, in FD mode with
// the configured data bit rate (`configured_data_bitrate` 0: any). A virtual bus (vcan: no bit
// timing) has no bit rate to compare and is fine. Otherwise one sentence naming the interface,
// both rates where they differ, and the fix (`ip link set NAME type can bitrate N`, or the
// systemd-networkd .network file of docs/can-interfaces.md).
std::string check_can_bitrate(const CanInterfaceInfo& info, double configured_bitrate, bool fd,
                              double configured_data_bitrate);

// One line for logs, `pkmd --check` and the stats, e.g.
// "can0: up, can, 1000000 bit/s (sample point 87.5 %), error-active, tx errors 0, rx errors 0, restart-ms 100",
// "vcan0: up, vcan (virtual, no bit rate)", "lo: up, not a CAN interface (link type 772)".
std::string describe(const CanInterfaceInfo& info);

}  // namespace pkmd::drivers
