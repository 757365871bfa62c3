// SPDX-License-Identifier: Apache-2.0
#pragma once
// Lockstep: the emulated drives and the master share one timeline, cycle by cycle, so that a
// simulated run is deterministic whatever the host's load. Within the cycle that starts with
// the SYNC at t_k [ns], each side acts at a fixed offset: the drives answer the SYNC (TPDOs),
// the master collects them, the controller finishes (RPDOs out), the drives take the commands
// before the next SYNC. The offsets fit the shortest period the daemon runs (500 us at 2 kHz).
// Written once here for the daemon's loopback buses, pkm-plant --clock lockstep and the tests.
#include <cstdint>

namespace pkmd::sim {

inline constexpr std::int64_t kLockstepDrivesAnswerNs = 20'000;  // drives step: TPDOs of the SYNC
inline constexpr std::int64_t kLockstepCollectNs = 100'000;      // master collects the TPDOs
inline constexpr std::int64_t kLockstepFinishNs = 300'000;       // controller done, RPDOs sent
inline constexpr std::int64_t kLockstepDrivesApplyNs = 400'000;  // drives step: RPDOs, SDOs, NMT

// One lockstep cycle of a rig (step(now_ns)) and a motion core (begin, collect, finish).
template <class Rig, class Core>
void lockstep_cycle(Rig& rig, Core& core, std::int64_t t_k) {
  core.begin(t_k);
  rig.step(t_k + kLockstepDrivesAnswerNs);
  core.collect(t_k + kLockstepCollectNs);
  core.finish(t_k + kLockstepFinishNs);
  rig.step(t_k + kLockstepDrivesApplyNs);
}

}  // namespace pkmd::sim
