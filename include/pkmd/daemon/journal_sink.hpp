// SPDX-License-Identifier: Apache-2.0
#pragma once
// pkmd's log sinks: the systemd journal (native protocol) under systemd, stderr otherwise.
//
// Under systemd, stderr is a stream to journald that makes one entry of every LINE, all at the
// priority of its "<N>" prefix: a multi-line message (the loop statistics at shutdown) became a
// dozen entries, the later ones at the default priority. The journal sink sends each message as
// ONE entry (sd_journal_sendv) with its PRIORITY and structured fields that `journalctl` can
// match, e.g. `journalctl -u pkmd PKMD_FAULT=tpdo_missing`.
//
// The logger is asynchronous: a log call formats its text on the calling thread and the thread
// pool's worker hands it to the sink later. So fields travel INSIDE the message text, as a
// prefix that journal_fields() builds and every sink of this file parses and removes:
//
//   log_->error("{}FAULT: {}", journal_fields({{"PKMD_FAULT", code}, {"PKMD_DRIVE", "3"}}), msg);
//
// (never thread-locals or other state beside the message: it would belong to a later message by
// the time the worker runs). On a terminal or in a test the prefix is removed and the output is
// what it was before fields existed.
//
// The prefix: RS NAME=VALUE (US NAME=VALUE)* RS, RS = 0x1E and US = 0x1F, at the very start of
// the message. Text a client chose goes into messages escaped (pkmd/common/escaped.hpp: no
// control bytes), so no client can forge a prefix; a malformed one is left in the text.
#include <spdlog/sinks/sink.h>

#include <array>
#include <cstddef>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace pkmd::daemon {

// At most this many fields per message (more are dropped by journal_fields and ignored by the
// parser); a journal field name is at most 64 characters (sd-journal's limit).
inline constexpr std::size_t kMaxJournalFields = 8;
inline constexpr std::size_t kMaxJournalFieldName = 64;

// A valid journal field name for an application: A-Z, 0-9 and '_', not starting with '_' or a
// digit (a leading '_' is reserved for fields journald sets itself), 1..64 characters.
bool valid_journal_field_name(std::string_view name) noexcept;

// The prefix that carries `fields` with a message ("" when none is left). A field with an
// invalid name or an empty value (nothing to match: a fault without a drive) is left out; a
// control byte in a value (a newline, a separator) becomes '?'. More than kMaxJournalFields:
// the rest are left out.
std::string journal_fields(std::initializer_list<std::pair<std::string_view, std::string_view>> fields);

// A message taken apart: the text without the prefix, and views of the fields (into the
// message: valid while it is).
struct JournalMessage {
  std::string_view text;
  std::array<std::pair<std::string_view, std::string_view>, kMaxJournalFields> fields{};
  std::size_t field_count = 0;
};

// No prefix, or a malformed one (no closing RS, a field without '=' or with an invalid name, a
// control byte in a value): the whole payload is the text, with no fields.
JournalMessage parse_journal_message(std::string_view payload) noexcept;

// The syslog priority of an spdlog level (trace, debug 7; info 6; warn 4; err 3; critical 2).
int journal_priority(spdlog::level::level_enum level) noexcept;

// The journal entry of one message: "MESSAGE=text" (newlines kept: one entry), "PRIORITY=N",
// "SYSLOG_IDENTIFIER=ident" and each field as "NAME=value". What JournalSink sends; a function
// of its own so that it can be tested without journald.
std::vector<std::string> journal_entry(spdlog::level::level_enum level, std::string_view payload,
                                       std::string_view ident);

// The logger's sink for pkmd: to the journal when `journal` (stderr is journald's stream:
// stderr_is_journal()), pkmd was built with libsystemd and journald's socket is there, else to
// stderr as before (colours on a terminal; "<N>" priority prefixes when `journal`), fields
// removed.
// `ident`: SYSLOG_IDENTIFIER of the journal entries (the unit's SyslogIdentifier= applies to
// the stream only).
std::shared_ptr<spdlog::sinks::sink> make_log_sink(bool journal, std::string ident = "pkmd");

// A sink that removes the field prefix and passes the message on to `inner`: the output is
// exactly what `inner` makes of the message without fields. (Used for stderr; public for tests.)
std::shared_ptr<spdlog::sinks::sink> make_field_stripping_sink(std::shared_ptr<spdlog::sinks::sink> inner);

}  // namespace pkmd::daemon
