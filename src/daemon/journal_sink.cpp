// SPDX-License-Identifier: Apache-2.0
#include "pkmd/daemon/journal_sink.hpp"

#include <sys/uio.h>
#include <unistd.h>

#include <cstdio>
#include <mutex>
#include <spdlog/details/log_msg.h>
#include <spdlog/pattern_formatter.h>
#include <spdlog/sinks/base_sink.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/sinks/stdout_sinks.h>

#if PKMD_HAVE_LIBSYSTEMD
// The location fields (CODE_FILE, CODE_LINE) would name this file for every message.
#define SD_JOURNAL_SUPPRESS_LOCATION
#include <systemd/sd-journal.h>
#endif

namespace pkmd::daemon {
namespace {

// journald's socket for the native protocol (where libsystemd's sd_journal_sendv sends).
[[maybe_unused]] constexpr const char* kJournalSocket = "/run/systemd/journal/socket";
constexpr char kRecord = '\x1e';  // opens and closes the field prefix
constexpr char kUnit = '\x1f';    // separates its fields

bool is_control(char c) noexcept {
  const auto u = static_cast<unsigned char>(c);
  return u < 0x20 || u == 0x7f;
}

// spdlog flag %* : the syslog priority of the message's level, as journald reads it from a
// "<N>" line prefix on its stream.
class JournalPriority final : public spdlog::custom_flag_formatter {
 public:
  void format(const spdlog::details::log_msg& msg, const std::tm&, spdlog::memory_buf_t& dest) override {
    const char p = static_cast<char>('0' + journal_priority(msg.level));
    dest.push_back(p);
  }
  std::unique_ptr<custom_flag_formatter> clone() const override { return std::make_unique<JournalPriority>(); }
};

// stderr as journald's stream, without libsystemd (or when the journal refused a message):
// one "<N>text" per message, journald splits it into lines.
std::shared_ptr<spdlog::sinks::sink> stream_sink() {
  auto s = std::make_shared<spdlog::sinks::stderr_sink_mt>();
  auto f = std::make_unique<spdlog::pattern_formatter>();
  f->add_flag<JournalPriority>('*').set_pattern("<%*>%v");
  s->set_formatter(std::move(f));
  return s;
}

// The message as `inner` should see it: the same, its payload without the prefix.
spdlog::details::log_msg stripped(const spdlog::details::log_msg& msg, std::string_view text) {
  spdlog::details::log_msg copy = msg;
  copy.payload = spdlog::string_view_t(text.data(), text.size());
  return copy;
}

class FieldStrippingSink final : public spdlog::sinks::sink {
 public:
  explicit FieldStrippingSink(std::shared_ptr<spdlog::sinks::sink> inner) : inner_(std::move(inner)) {}
  void log(const spdlog::details::log_msg& msg) override {
    const std::string_view payload(msg.payload.data(), msg.payload.size());
    inner_->log(stripped(msg, parse_journal_message(payload).text));
  }
  void flush() override { inner_->flush(); }
  void set_pattern(const std::string& pattern) override { inner_->set_pattern(pattern); }
  void set_formatter(std::unique_ptr<spdlog::formatter> f) override { inner_->set_formatter(std::move(f)); }

 private:
  std::shared_ptr<spdlog::sinks::sink> inner_;
};

#if PKMD_HAVE_LIBSYSTEMD
// One journal entry per message (sd_journal_sendv: a value with newlines is sent in the native
// protocol's binary form, so the message stays one entry). If journald refuses or is gone, the
// message goes to the stream on stderr instead of being lost.
class JournalSink final : public spdlog::sinks::base_sink<std::mutex> {
 public:
  explicit JournalSink(std::string ident) : ident_(std::move(ident)), fallback_(stream_sink()) {}

 protected:
  void sink_it_(const spdlog::details::log_msg& msg) override {
    const std::string_view payload(msg.payload.data(), msg.payload.size());
    const std::vector<std::string> items = journal_entry(msg.level, payload, ident_);
    std::array<iovec, 3 + kMaxJournalFields> iov{};
    std::size_t n = 0;
    for (const std::string& item : items) {
      if (n == iov.size()) break;
      iov[n].iov_base = const_cast<char*>(item.data());
      iov[n].iov_len = item.size();
      ++n;
    }
    if (sd_journal_sendv(iov.data(), static_cast<int>(n)) < 0)
      fallback_->log(stripped(msg, parse_journal_message(payload).text));
  }
  void flush_() override { fallback_->flush(); }

 private:
  std::string ident_;
  std::shared_ptr<spdlog::sinks::sink> fallback_;
};
#endif

}  // namespace

bool valid_journal_field_name(std::string_view name) noexcept {
  if (name.empty() || name.size() > kMaxJournalFieldName) return false;
  if (name.front() == '_' || (name.front() >= '0' && name.front() <= '9')) return false;
  for (char c : name)
    if (!((c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_')) return false;
  return true;
}

std::string journal_fields(std::initializer_list<std::pair<std::string_view, std::string_view>> fields) {
  std::string out;
  std::size_t n = 0;
  for (const auto& [name, value] : fields) {
    if (n == kMaxJournalFields) break;
    if (!valid_journal_field_name(name) || value.empty()) continue;
    out += n == 0 ? kRecord : kUnit;
    out += name;
    out += '=';
    for (char c : value) out += is_control(c) ? '?' : c;
    ++n;
  }
  if (n > 0) out += kRecord;
  return out;
}

JournalMessage parse_journal_message(std::string_view payload) noexcept {
  JournalMessage plain;
  plain.text = payload;
  if (payload.size() < 2 || payload.front() != kRecord) return plain;
  const std::size_t end = payload.find(kRecord, 1);
  if (end == std::string_view::npos) return plain;
  JournalMessage m;
  m.text = payload.substr(end + 1);
  std::string_view rest = payload.substr(1, end - 1);
  // Bounded: one field per pass, each pass consumes at least one byte (a separator).
  while (true) {
    const std::size_t sep = rest.find(kUnit);
    const std::string_view field = rest.substr(0, sep);
    const std::size_t eq = field.find('=');
    if (eq == std::string_view::npos || !valid_journal_field_name(field.substr(0, eq))) return plain;
    const std::string_view value = field.substr(eq + 1);
    for (char c : value)
      if (is_control(c)) return plain;
    if (m.field_count < kMaxJournalFields) m.fields[m.field_count++] = {field.substr(0, eq), value};
    if (sep == std::string_view::npos) break;
    rest.remove_prefix(sep + 1);
  }
  return m;
}

int journal_priority(spdlog::level::level_enum level) noexcept {
  switch (level) {
    case spdlog::level::trace:
    case spdlog::level::debug: return 7;
    case spdlog::level::info: return 6;
    case spdlog::level::warn: return 4;
    case spdlog::level::err: return 3;
    case spdlog::level::critical: return 2;
    default: return 6;
  }
}

std::vector<std::string> journal_entry(spdlog::level::level_enum level, std::string_view payload,
                                       std::string_view ident) {
  const JournalMessage m = parse_journal_message(payload);
  std::vector<std::string> items;
  items.reserve(3 + m.field_count);
  items.push_back("MESSAGE=" + std::string(m.text));
  items.push_back("PRIORITY=" + std::to_string(journal_priority(level)));
  items.push_back("SYSLOG_IDENTIFIER=" + std::string(ident));
  for (std::size_t i = 0; i < m.field_count; ++i)
    items.push_back(std::string(m.fields[i].first) + "=" + std::string(m.fields[i].second));
  return items;
}

std::shared_ptr<spdlog::sinks::sink> make_field_stripping_sink(std::shared_ptr<spdlog::sinks::sink> inner) {
  return std::make_shared<FieldStrippingSink>(std::move(inner));
}

std::shared_ptr<spdlog::sinks::sink> make_log_sink(bool journal, std::string ident) {
#if PKMD_HAVE_LIBSYSTEMD
  // sd_journal_sendv returns success, having sent nothing, when journald's socket does not
  // exist: without it the messages go to the stream (stderr) instead of nowhere.
  if (journal && ::access(kJournalSocket, W_OK) == 0) return std::make_shared<JournalSink>(std::move(ident));
#else
  (void)ident;
#endif
  if (journal) return make_field_stripping_sink(stream_sink());
  return make_field_stripping_sink(std::make_shared<spdlog::sinks::stderr_color_sink_mt>());
}

}  // namespace pkmd::daemon
