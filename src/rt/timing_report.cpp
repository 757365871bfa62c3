// SPDX-License-Identifier: Apache-2.0
#include "pkmd/rt/timing_report.hpp"

#include <nlohmann/json.hpp>

#include <cstdarg>
#include <cstdio>

namespace pkmd::rt {
namespace {

double us(std::int64_t ns) { return static_cast<double>(ns) / 1000.0; }

DurationReport duration(const DurationStats& d) {
  DurationReport r;
  r.count = d.count;
  r.min_us = us(d.min_ns);
  r.mean_us = d.mean_ns() / 1000.0;
  r.max_us = us(d.max_ns);
  return r;
}

[[gnu::format(printf, 2, 3)]] void append(std::string& out, const char* fmt, ...) {
  char line[256];
  va_list ap;
  va_start(ap, fmt);
  std::vsnprintf(line, sizeof line, fmt, ap);
  va_end(ap);
  out += line;
}

void append_duration(std::string& out, const char* name, const DurationReport& d) {
  if (d.count == 0) {
    append(out, "%-17s no samples\n", name);
    return;
  }
  append(out, "%-17s min %9.1f us   mean %9.1f us   max %9.1f us\n", name, d.min_us, d.mean_us, d.max_us);
}

}  // namespace

TimingReport make_timing_report(const TimingSnapshot& s) {
  TimingReport r;
  r.period_us = us(s.period_ns);
  r.cycles = s.cycles;
  r.wake_latency = duration(s.wake_latency);
  r.compute_time = duration(s.compute_time);
  const LatencyHistogram& h = s.wake_latency_histogram;
  const std::int64_t max = s.wake_latency.max_ns;
  r.latency_p50_us = us(h.quantile_upper_bound_ns(0.5, max));
  r.latency_p99_us = us(h.quantile_upper_bound_ns(0.99, max));
  r.latency_p999_us = us(h.quantile_upper_bound_ns(0.999, max));
  r.histogram_bin_us = us(LatencyHistogram::kBinWidthNs);
  r.histogram_range_us = us(LatencyHistogram::kRangeNs);
  for (std::size_t i = 0; i < LatencyHistogram::kBins; ++i) {
    if (h.bins[i] == 0) continue;
    const auto lo = static_cast<std::int64_t>(i) * LatencyHistogram::kBinWidthNs;
    r.latency_histogram.push_back({us(lo), us(lo + LatencyHistogram::kBinWidthNs), h.bins[i]});
  }
  r.latency_overflow = h.overflow;
  r.receive_deadline_misses = s.receive_deadline_misses;
  r.overruns = s.overruns;
  r.missed_cycles = s.missed_cycles;
  return r;
}

std::string format_timing_text(const TimingReport& r, bool histogram) {
  std::string out;
  const double hz = r.period_us > 0.0 ? 1e6 / r.period_us : 0.0;
  append(out, "cycles           %llu at %.1f Hz (period %.1f us)\n", static_cast<unsigned long long>(r.cycles), hz,
         r.period_us);
  append_duration(out, "wake-up latency", r.wake_latency);
  if (r.wake_latency.count > 0) {
    append(out, "%-17s p50 <= %.0f us   p99 <= %.0f us   p99.9 <= %.0f us   >= %.0f us: %llu\n", "", r.latency_p50_us,
           r.latency_p99_us, r.latency_p999_us, r.histogram_range_us,
           static_cast<unsigned long long>(r.latency_overflow));
  }
  append_duration(out, "compute time", r.compute_time);
  append(out, "receive deadline %llu missed\n", static_cast<unsigned long long>(r.receive_deadline_misses));
  append(out, "overruns         %llu (%llu cycles skipped)\n", static_cast<unsigned long long>(r.overruns),
         static_cast<unsigned long long>(r.missed_cycles));
  if (histogram) {
    append(out, "latency histogram (%.0f us bins):\n", r.histogram_bin_us);
    for (const HistogramBinReport& b : r.latency_histogram) {
      append(out, "  %6.0f - %6.0f us  %llu\n", b.lower_us, b.upper_us, static_cast<unsigned long long>(b.count));
    }
    if (r.latency_overflow > 0) {
      append(out, "  >= %.0f us      %llu\n", r.histogram_range_us,
             static_cast<unsigned long long>(r.latency_overflow));
    }
  }
  return out;
}

void to_json(nlohmann::json& j, const DurationReport& r) {
  j = nlohmann::json{{"count", r.count}, {"min_us", r.min_us}, {"mean_us", r.mean_us}, {"max_us", r.max_us}};
}
void from_json(const nlohmann::json& j, DurationReport& r) {
  j.at("count").get_to(r.count);
  j.at("min_us").get_to(r.min_us);
  j.at("mean_us").get_to(r.mean_us);
  j.at("max_us").get_to(r.max_us);
}
void to_json(nlohmann::json& j, const HistogramBinReport& r) {
  j = nlohmann::json{{"lower_us", r.lower_us}, {"upper_us", r.upper_us}, {"count", r.count}};
}
void from_json(const nlohmann::json& j, HistogramBinReport& r) {
  j.at("lower_us").get_to(r.lower_us);
  j.at("upper_us").get_to(r.upper_us);
  j.at("count").get_to(r.count);
}
void to_json(nlohmann::json& j, const TimingReport& r) {
  j = nlohmann::json{{"period_us", r.period_us},
                     {"cycles", r.cycles},
                     {"wake_latency", r.wake_latency},
                     {"compute_time", r.compute_time},
                     {"latency_p50_us", r.latency_p50_us},
                     {"latency_p99_us", r.latency_p99_us},
                     {"latency_p999_us", r.latency_p999_us},
                     {"histogram_bin_us", r.histogram_bin_us},
                     {"histogram_range_us", r.histogram_range_us},
                     {"latency_histogram", r.latency_histogram},
                     {"latency_overflow", r.latency_overflow},
                     {"receive_deadline_misses", r.receive_deadline_misses},
                     {"overruns", r.overruns},
                     {"missed_cycles", r.missed_cycles}};
}
void from_json(const nlohmann::json& j, TimingReport& r) {
  j.at("period_us").get_to(r.period_us);
  j.at("cycles").get_to(r.cycles);
  j.at("wake_latency").get_to(r.wake_latency);
  j.at("compute_time").get_to(r.compute_time);
  j.at("latency_p50_us").get_to(r.latency_p50_us);
  j.at("latency_p99_us").get_to(r.latency_p99_us);
  j.at("latency_p999_us").get_to(r.latency_p999_us);
  j.at("histogram_bin_us").get_to(r.histogram_bin_us);
  j.at("histogram_range_us").get_to(r.histogram_range_us);
  j.at("latency_histogram").get_to(r.latency_histogram);
  j.at("latency_overflow").get_to(r.latency_overflow);
  j.at("receive_deadline_misses").get_to(r.receive_deadline_misses);
  j.at("overruns").get_to(r.overruns);
  j.at("missed_cycles").get_to(r.missed_cycles);
}

}  // namespace pkmd::rt
