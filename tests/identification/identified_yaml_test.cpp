// SPDX-License-Identifier: Apache-2.0
// identified.yaml: written to a new file only, re-read by yaml-cpp with every key of the config's
// bodies and the friction lists, the values at full precision, each with its comment; read back
// by the config loader (load_system_config with the overlay).
#include "pkmd/identification/identified_yaml.hpp"

#include <gtest/gtest.h>

#include "pkmd/system/system_config.hpp"
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <fstream>
#include <map>
#include <sstream>

#include "pkmd/sim/plant_config.hpp"
#include "temp_dir.hpp"

namespace pkmd::ident {
namespace {

const Estimate& estimate_once() {
  static const Estimate e = [] {
    const Machine nominal = default_machine();
    const sim::PlantConfig plant;
    const sim::DriveTruth d = sim::truth_drives(nominal, plant);
    DriveFriction fr;
    fr.coulomb = d.coulomb;
    fr.viscous = d.viscous;
    const ParameterLayout layout;
    const Eigen::VectorXd p = pack(layout, sim::truth_machine(nominal, plant), fr);
    SyntheticOptions so;
    so.duration = 25;
    so.current_noise = 0.002;
    const Recording rec = synthetic_recording(make_model(nominal), layout, p, so);
    EstimationSetup s;
    s.model = make_model(nominal);
    s.friction.coulomb.setConstant(15);
    s.friction.viscous.setConstant(40);
    return estimate(rec, s);
  }();
  return e;
}

TEST(IdentifiedYaml, ReadsBackWithEveryKeyAtFullPrecision) {
  const Estimate& e = estimate_once();
  const IdentifiedOverlay o = make_overlay(e, "runs/excite \"1\".csv", "config/palida.yaml", "2024-01-01T00:00:00Z");
  const std::string text = overlay_yaml(o);
  const YAML::Node doc = YAML::Load(text);
  EXPECT_EQ(doc["identified"]["from_recording"].as<std::string>(), "runs/excite \"1\".csv");
  EXPECT_EQ(doc["identified"]["config"].as<std::string>(), "config/palida.yaml");
  EXPECT_EQ(doc["identified"]["condition_number"].as<double>(), e.condition_number);
  EXPECT_EQ(doc["identified"]["samples"].as<int>(), e.samples);
  EXPECT_EQ(doc["identified"]["filter_cutoff_hz"].as<double>(), 30.0);
  EXPECT_EQ(doc["identified"]["date"].as<std::string>(), "2024-01-01T00:00:00Z");
  std::map<std::string, double> v;
  for (const auto& en : o.entries) v[en.name] = en.value;
  const YAML::Node b = doc["machine"]["bodies"];
  EXPECT_EQ(b["platform"]["mass"].as<double>(), v["platform.mass"]);
  for (int i = 0; i < 3; ++i) {
    const std::string k = "[" + std::to_string(i) + "]";
    EXPECT_EQ(b["platform"]["com"][i].as<double>(), v["platform.com" + k]);
    EXPECT_EQ(b["platform"]["inertia"][i].as<double>(), v["platform.inertia" + k]);
    EXPECT_EQ(b["platform"]["inertia_products"][i].as<double>(), v["platform.inertia_products" + k]);
    EXPECT_EQ(b["ring"]["inertia"][i].as<double>(), v["ring.inertia" + k]);
    EXPECT_EQ(b["stator"]["inertia"][i].as<double>(), v["stator.inertia" + k]);
    EXPECT_EQ(b["slider"]["inertia"][i].as<double>(), v["slider.inertia" + k]);
  }
  EXPECT_EQ(b["ring"]["mass"].as<double>(), v["ring.mass"]);
  EXPECT_EQ(b["stator"]["mass"].as<double>(), v["stator.mass"]);
  EXPECT_EQ(b["stator"]["com_from_base_joint"].as<double>(), v["stator.com_from_base_joint"]);
  EXPECT_EQ(b["slider"]["mass"].as<double>(), v["slider.mass"]);
  EXPECT_EQ(b["slider"]["com_from_platform_joint"].as<double>(), v["slider.com_from_platform_joint"]);
  const YAML::Node f = doc["controller"]["friction_estimate"];
  ASSERT_EQ(f["coulomb"].size(), 6u);
  ASSERT_EQ(f["viscous"].size(), 6u);
  for (int j = 0; j < 6; ++j) {
    EXPECT_EQ(f["coulomb"][j].as<double>(), v["drive[" + std::to_string(j) + "].coulomb"]);
    EXPECT_EQ(f["viscous"][j].as<double>(), v["drive[" + std::to_string(j) + "].viscous"]);
  }
  // Every value line carries a comment of one of the documented kinds.
  std::istringstream in(text);
  std::string line;
  int values = 0;
  while (std::getline(in, line)) {
    if (line.empty() || line.find_first_not_of(' ') == std::string::npos || line[line.find_first_not_of(' ')] == '#')
      continue;
    const bool value = line.find(": ") != std::string::npos || line.find("- ") != std::string::npos;
    const bool is_key_only = line.back() == ':' || line.find(":  #") != std::string::npos;
    if (!value || is_key_only || line.find("identified:") == 0) continue;
    if (line.find("machine:") == 0 || line.find("controller:") == 0) continue;
    if (line.find("  from_recording") == 0 || line.find("  config:") == 0 || line.find("  date:") == 0) continue;
    if (line.find("  condition_number") == 0 || line.find("  samples") == 0 || line.find("  filter_cutoff") == 0)
      continue;
    ++values;
    EXPECT_TRUE(line.find("# identified from runs/excite \"1\".csv, std ") != std::string::npos ||
                line.find("# held at the config's value: not identifiable (") != std::string::npos ||
                line.find("# held near the config's value") != std::string::npos)
        << line;
  }
  EXPECT_EQ(values, 1 + 3 + 3 + 3 + 1 + 3 + 2 + 3 + 2 + 3 + 12);
  // The payload makes the platform heavier than the config's 12 kg; it is identified.
  EXPECT_GT(v["platform.mass"], 13.5);
  EXPECT_NE(text.find("held at the config's value: not identifiable (ring.m moves no drive force)"), std::string::npos)
      << text;
}

TEST(IdentifiedYaml, WritesNewFilesOnlyAndReadsBack) {
  const test::TempDir dir("identified-yaml-test");
  const Estimate& e = estimate_once();
  const std::string text = overlay_yaml(make_overlay(e, "rec.csv", "config/palida.yaml"));
  const std::string path = dir.file("identified.yaml");
  write_new_file(path, text);
  EXPECT_THROW(write_new_file(path, text), Refusal);  // exists
  const std::string link = dir.file("link.yaml");
  ASSERT_EQ(::symlink(dir.file("elsewhere.yaml").c_str(), link.c_str()), 0);
  EXPECT_THROW(write_new_file(link, text), Refusal);  // a dangling link is not followed
  std::ifstream f(dir.file("elsewhere.yaml"));
  EXPECT_FALSE(f.good());

  // Read back by the config loader itself, as pkmd --overlay reads it: every value to the bit.
  const SystemConfig cfg = load_system_config(PKMD_SOURCE_DIR "/config/palida.yaml", path);
  const Machine& m = cfg.base.machine;
  const Eigen::VectorXd g = physical_values(e.layout, e.p);
  EXPECT_EQ(m.platform.mass, g(0));
  EXPECT_EQ(m.platform.com.x(), g(1));
  EXPECT_EQ(m.platform.products.x(), g(7));
  for (int j = 0; j < 6; ++j) EXPECT_EQ(cfg.controller.gains.friction_coulomb[j], e.p(e.layout.coulomb(j)));
  // The plant stays the config's machine.
  EXPECT_EQ(cfg.plant_nominal.platform.mass, default_machine().platform.mass);
}

}  // namespace
}  // namespace pkmd::ident
