// SPDX-License-Identifier: Apache-2.0
// The journal sink's field extraction (include/pkmd/daemon/journal_sink.hpp): the prefix that
// carries fields inside a message, its parser, the journal entry built from a message, the
// stderr path's output without fields, and fields travelling with their message through the
// asynchronous logger. The entry in a real journal is checked in the qemu guest under systemd
// (tests/systemd-vm/guest-check: `journalctl -u pkmd-rig PKMD_FAULT=...`).
#include "pkmd/daemon/journal_sink.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <functional>
#include <mutex>
#include <spdlog/async.h>
#include <spdlog/async_logger.h>
#include <spdlog/sinks/base_sink.h>
#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace pkmd::daemon {
namespace {

using namespace std::string_literals;

std::string field(const JournalMessage& m, std::string_view name) {
  for (std::size_t i = 0; i < m.field_count; ++i)
    if (m.fields[i].first == name) return std::string(m.fields[i].second);
  return "<absent>";
}

TEST(JournalFieldName, AcceptsWhatJournaldAcceptsFromAnApplication) {
  EXPECT_TRUE(valid_journal_field_name("PKMD_FAULT"));
  EXPECT_TRUE(valid_journal_field_name("A"));
  EXPECT_TRUE(valid_journal_field_name("X9_"));
  EXPECT_TRUE(valid_journal_field_name(std::string(64, 'A')));
  EXPECT_FALSE(valid_journal_field_name(""));
  EXPECT_FALSE(valid_journal_field_name(std::string(65, 'A')));
  EXPECT_FALSE(valid_journal_field_name("_PID"));  // journald's own, trusted fields
  EXPECT_FALSE(valid_journal_field_name("9LIVES"));
  EXPECT_FALSE(valid_journal_field_name("pkmd_fault"));
  EXPECT_FALSE(valid_journal_field_name("PKMD-FAULT"));
  EXPECT_FALSE(valid_journal_field_name("PKMD FAULT"));
  EXPECT_FALSE(valid_journal_field_name("PKMD=FAULT"));
}

TEST(JournalFields, RoundTripThroughTheParser) {
  const std::string msg =
      journal_fields({{"PKMD_EVENT", "fault"}, {"PKMD_FAULT", "tpdo_missing"}, {"PKMD_DRIVE", "3"}}) +
      "FAULT: missing TPDOs (drive 3: node 3)";
  const JournalMessage m = parse_journal_message(msg);
  EXPECT_EQ(m.text, "FAULT: missing TPDOs (drive 3: node 3)");
  ASSERT_EQ(m.field_count, 3u);
  EXPECT_EQ(m.fields[0].first, "PKMD_EVENT");
  EXPECT_EQ(field(m, "PKMD_EVENT"), "fault");
  EXPECT_EQ(field(m, "PKMD_FAULT"), "tpdo_missing");
  EXPECT_EQ(field(m, "PKMD_DRIVE"), "3");
}

TEST(JournalFields, NoFieldsNoPrefix) {
  EXPECT_EQ(journal_fields({}), "");
  // Every field left out (bad names, empty values): no prefix either, the text stays as it is.
  EXPECT_EQ(journal_fields({{"lower", "x"}, {"PKMD_DRIVE", ""}}), "");
}

TEST(JournalFields, AValueCannotEndItsFieldOrThePrefix) {
  // A newline, the separators, any control byte: '?' (a value is one line of text).
  const std::string msg = journal_fields({{"PKMD_A",
                                           "x\x1f"
                                           "PKMD_FAKE=1"},
                                          {"PKMD_B", "y\x1ez\n\t\x7f"}}) +
                          "text";
  const JournalMessage m = parse_journal_message(msg);
  ASSERT_EQ(m.field_count, 2u);
  EXPECT_EQ(field(m, "PKMD_A"), "x?PKMD_FAKE=1");
  EXPECT_EQ(field(m, "PKMD_B"), "y?z???");
  EXPECT_EQ(field(m, "PKMD_FAKE"), "<absent>");
  EXPECT_EQ(m.text, "text");
}

TEST(JournalFields, InvalidNamesAndEmptyValuesAreLeftOut) {
  const std::string msg =
      journal_fields({{"_PID", "1"}, {"pkmd", "x"}, {"", "y"}, {"PKMD_DRIVE", ""}, {"PKMD_OK", "yes"}}) + "t";
  const JournalMessage m = parse_journal_message(msg);
  ASSERT_EQ(m.field_count, 1u);
  EXPECT_EQ(field(m, "PKMD_OK"), "yes");
  EXPECT_EQ(m.text, "t");
}

TEST(JournalFields, AtMostEightFields) {
  const std::string msg = journal_fields({{"F1", "1"},
                                          {"F2", "2"},
                                          {"F3", "3"},
                                          {"F4", "4"},
                                          {"F5", "5"},
                                          {"F6", "6"},
                                          {"F7", "7"},
                                          {"F8", "8"},
                                          {"F9", "9"},
                                          {"F10", "10"}}) +
                          "t";
  const JournalMessage m = parse_journal_message(msg);
  EXPECT_EQ(m.field_count, kMaxJournalFields);
  EXPECT_EQ(field(m, "F8"), "8");
  EXPECT_EQ(field(m, "F9"), "<absent>");
  EXPECT_EQ(m.text, "t");
  // A longer prefix than journal_fields makes (another writer): the extra fields are ignored
  // but still removed from the text.
  std::string many = "\x1e";
  for (int i = 0; i < 20; ++i) {
    if (i > 0) many += '\x1f';
    many.append("F").append(std::to_string(i)).append("=").append(std::to_string(i));
  }
  many +=
      "\x1e"
      "text";
  const JournalMessage m2 = parse_journal_message(many);
  EXPECT_EQ(m2.field_count, kMaxJournalFields);
  EXPECT_EQ(m2.text, "text");
}

TEST(JournalParse, PlainMessagesAreText) {
  for (const std::string& s : {""s, "state: holding (enabled)"s, "a\nb\nc"s,
                               "x\x1e"
                               "A=1\x1e"
                               "y"s}) {
    const JournalMessage m = parse_journal_message(s);
    EXPECT_EQ(m.text, s);
    EXPECT_EQ(m.field_count, 0u);
  }
}

TEST(JournalParse, AMalformedPrefixStaysInTheText) {
  for (const std::string& s : {"\x1e"s,      // alone
                               "\x1e\x1e"s,  // no field
                               "\x1e"
                               "A=1"s,  // not closed
                               "\x1e"
                               "A=1\x1f\x1e"
                               "t"s,  // an empty field
                               "\x1e"
                               "NOVALUE\x1e"
                               "t"s,  // no '='
                               "\x1e"
                               "lower=1\x1e"
                               "t"s,  // not a field name
                               "\x1e"
                               "_PID=1\x1e"
                               "t"s,  // a trusted field
                               "\x1e"
                               "A=1\n2\x1e"
                               "t"s,  // a control byte in a value
                               "\x1e"
                               "=1\x1e"
                               "t"s}) {  // no name
    const JournalMessage m = parse_journal_message(s);
    EXPECT_EQ(m.text, s) << "payload of " << s.size() << " bytes";
    EXPECT_EQ(m.field_count, 0u);
  }
}

TEST(JournalParse, AnEmptyValueInAPrefixIsAField) {
  const JournalMessage m = parse_journal_message(
      "\x1e"
      "A=\x1f"
      "B=2\x1e"
      "t");
  ASSERT_EQ(m.field_count, 2u);
  EXPECT_EQ(field(m, "A"), "");
  EXPECT_EQ(field(m, "B"), "2");
  EXPECT_EQ(m.text, "t");
}

TEST(JournalEntry, OneEntryWithItsPriorityIdentifierAndFields) {
  const std::string stats = "loop statistics at shutdown:\n  cycles 1000\n  wake-up latency max 50 us";
  const auto e = journal_entry(spdlog::level::info, stats, "pkmd");
  ASSERT_EQ(e.size(), 3u);
  EXPECT_EQ(e[0], "MESSAGE=" + stats);  // the newlines stay in the one entry
  EXPECT_EQ(e[1], "PRIORITY=6");
  EXPECT_EQ(e[2], "SYSLOG_IDENTIFIER=pkmd");

  const auto f =
      journal_entry(spdlog::level::err,
                    journal_fields({{"PKMD_FAULT", "following_error"}, {"PKMD_DRIVE", "6"}}) + "FAULT: x", "pkmd-rig");
  ASSERT_EQ(f.size(), 5u);
  EXPECT_EQ(f[0], "MESSAGE=FAULT: x");
  EXPECT_EQ(f[1], "PRIORITY=3");
  EXPECT_EQ(f[2], "SYSLOG_IDENTIFIER=pkmd-rig");
  EXPECT_EQ(f[3], "PKMD_FAULT=following_error");
  EXPECT_EQ(f[4], "PKMD_DRIVE=6");
}

TEST(JournalEntry, PrioritiesAsJournaldNamesThem) {
  EXPECT_EQ(journal_priority(spdlog::level::trace), 7);
  EXPECT_EQ(journal_priority(spdlog::level::debug), 7);
  EXPECT_EQ(journal_priority(spdlog::level::info), 6);
  EXPECT_EQ(journal_priority(spdlog::level::warn), 4);
  EXPECT_EQ(journal_priority(spdlog::level::err), 3);
  EXPECT_EQ(journal_priority(spdlog::level::critical), 2);
  EXPECT_EQ(journal_priority(static_cast<spdlog::level::level_enum>(99)), 6);
}

// The stderr path: what the inner sink writes is the same with or without fields.
TEST(FieldStrippingSink, OutputIsAsWithoutFields) {
  std::ostringstream with, without;
  auto inner_with = std::make_shared<spdlog::sinks::ostream_sink_mt>(with);
  auto inner_without = std::make_shared<spdlog::sinks::ostream_sink_mt>(without);
  spdlog::logger a("pkmd", make_field_stripping_sink(inner_with));
  spdlog::logger b("pkmd", inner_without);
  a.set_pattern("[%n] [%l] %v");
  b.set_pattern("[%n] [%l] %v");
  a.error("{}FAULT: {}", journal_fields({{"PKMD_FAULT", "drive_fault"}, {"PKMD_DRIVE", "2"}}), "drive fault (drive 2)");
  b.error("FAULT: {}", "drive fault (drive 2)");
  a.info("plain\nmulti-line");
  b.info("plain\nmulti-line");
  a.flush();
  b.flush();
  EXPECT_EQ(with.str(), without.str());
  EXPECT_EQ(with.str(), "[pkmd] [error] FAULT: drive fault (drive 2)\n[pkmd] [info] plain\nmulti-line\n");
}

// What `write` puts on file descriptor 2 (at most 255 bytes), stderr restored after it.
std::string captured_stderr(const std::function<void()>& write) {
  std::FILE* tmp = std::tmpfile();
  if (tmp == nullptr) {
    ADD_FAILURE() << "tmpfile";
    return {};
  }
  std::fflush(stderr);
  const int saved = ::dup(2);
  if (saved < 0 || ::dup2(::fileno(tmp), 2) != 2) {
    ADD_FAILURE() << "dup2";
    std::fclose(tmp);
    return {};
  }
  write();
  std::fflush(stderr);
  EXPECT_EQ(::dup2(saved, 2), 2);
  ::close(saved);
  std::rewind(tmp);
  char buf[256] = {};
  const std::size_t n = std::fread(buf, 1, sizeof buf - 1, tmp);
  std::fclose(tmp);
  return std::string(buf, n);
}

// make_log_sink(false): stderr, no prefix bytes, the default layout.
TEST(MakeLogSink, NotUnderSystemdWritesStderrWithoutFields) {
  const std::string out = captured_stderr([] {
    spdlog::logger l("pkmd", make_log_sink(false));
    l.set_pattern("%l %v");
    l.warn("{}bus can1: error passive", journal_fields({{"PKMD_EVENT", "bus"}}));
    l.flush();
  });
  // The colour sink writes escape codes only to a terminal; this is a file.
  EXPECT_EQ(out, "warning bus can1: error passive\n");
}

// make_log_sink(true) where journald cannot be reached (no /run/systemd/journal/socket: this
// host, a container): the message is not lost, it goes to the stream on stderr with its "<N>"
// priority prefix, the fields stripped.
TEST(MakeLogSink, UnderSystemdWithoutJournaldFallsBackToTheStream) {
  if (::access("/run/systemd/journal/socket", F_OK) == 0) GTEST_SKIP() << "journald is running here";
  const std::string out = captured_stderr([] {
    spdlog::logger l("pkmd", make_log_sink(true));
    l.error("{}FAULT: {}", journal_fields({{"PKMD_FAULT", "tpdo_missing"}}), "position TPDOs missing");
    l.info("plain");
    l.flush();
  });
  EXPECT_EQ(out, "<3>FAULT: position TPDOs missing\n<6>plain\n");
}

// A sink that takes each message apart as the journal sink does, and keeps what it found.
class CapturingSink final : public spdlog::sinks::base_sink<std::mutex> {
 public:
  std::vector<std::pair<std::string, std::string>> seen;  // text, PKMD_N

 protected:
  void sink_it_(const spdlog::details::log_msg& msg) override {
    const JournalMessage m = parse_journal_message(std::string_view(msg.payload.data(), msg.payload.size()));
    seen.emplace_back(std::string(m.text), field(m, "PKMD_N"));
  }
  void flush_() override {}
};

// The logger is asynchronous: two threads log interleaved, a worker thread sinks them later.
// Every message arrives with its own fields (a field kept beside the message, e.g. in a
// thread-local of the caller, would be some other message's by then).
TEST(AsyncLogger, FieldsTravelWithTheirMessage) {
  auto pool = std::make_shared<spdlog::details::thread_pool>(64, 1);  // a small queue: blocking waits
  auto sink = std::make_shared<CapturingSink>();
  auto log = std::make_shared<spdlog::async_logger>("t", sink, pool, spdlog::async_overflow_policy::block);
  constexpr int kPerThread = 2000;
  auto writer = [&](int id) {
    for (int i = 0; i < kPerThread; ++i) {
      const std::string n = std::to_string(id * kPerThread + i);
      log->info("{}message {}", journal_fields({{"PKMD_N", n}, {"PKMD_T", std::to_string(id)}}), n);
    }
  };
  std::thread t1(writer, 0), t2(writer, 1);
  t1.join();
  t2.join();
  // Destroying the pool (the logger holds it weakly) drains its queue and joins the worker.
  pool.reset();
  log.reset();
  ASSERT_EQ(sink->seen.size(), static_cast<std::size_t>(2 * kPerThread));
  for (const auto& [text, n] : sink->seen) EXPECT_EQ(text, "message " + n);
}

}  // namespace
}  // namespace pkmd::daemon
