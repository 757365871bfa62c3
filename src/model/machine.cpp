// SPDX-License-Identifier: Apache-2.0
#include "pkmd/model/machine.hpp"

namespace pkmd {

Machine default_machine() {
  Machine m;
  m.base_joints = {Vec3(0.5909, -0.1042, 0.0), Vec3(0.5909, 0.1042, 0.0),   Vec3(-0.2052, 0.5638, 0.0),
                   Vec3(-0.3857, 0.4596, 0.0), Vec3(-0.3857, -0.4596, 0.0), Vec3(-0.2052, -0.5638, 0.0)};
  m.platform_joints = {Vec3(0.1414, -0.1414, 0.0), Vec3(0.1414, 0.1414, 0.0),   Vec3(0.0518, 0.1932, 0.0),
                       Vec3(-0.1932, 0.0518, 0.0), Vec3(-0.1932, -0.0518, 0.0), Vec3(0.0518, -0.1932, 0.0)};
  m.first_axes = {Vec3(0.082476662, -0.996592996, 0.0), Vec3(-0.082476662, -0.996592996, 0.0),
                  Vec3(0.821744923, 0.569855492, 0.0),  Vec3(0.904310476, 0.426875347, 0.0),
                  Vec3(-0.904310476, 0.426875347, 0.0), Vec3(-0.821744923, 0.569855492, 0.0)};
  for (auto& n : m.first_axes) n.normalize();
  m.home_pose << 0.0, 0.0, 0.8, 0.0, 0.0, 0.0;
  return m;  // bodies, drives and limits: the struct defaults are the default machine's
}

}  // namespace pkmd
