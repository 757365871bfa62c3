// SPDX-License-Identifier: Apache-2.0
// The control-socket protocol: every command parses to its typed request, every kind of bad
// input gets its error code (and never a crash or an exception), replies round-trip.
#include "pkmd/daemon/protocol.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

using namespace pkmd;
using namespace pkmd::daemon;
using nlohmann::json;

namespace {

Request ok(std::string_view line) {
  const ParseResult r = parse_request(line);
  EXPECT_TRUE(r.ok()) << line << " -> " << (r.ok() ? "" : r.error().message);
  if (!r.ok()) return {};
  return r.value();
}

RequestError err(std::string_view line) {
  const ParseResult r = parse_request(line);
  EXPECT_FALSE(r.ok()) << line;
  if (r.ok()) return {};
  EXPECT_FALSE(r.error().message.empty()) << line;
  return r.error();
}

ErrorCode code(std::string_view line) { return err(line).code; }

}  // namespace

TEST(Protocol, ArgumentLessCommands) {
  EXPECT_TRUE(std::holds_alternative<cmd::Status>(ok(R"({"cmd":"status"})").command));
  EXPECT_TRUE(std::holds_alternative<cmd::Enable>(ok(R"({"cmd":"enable"})").command));
  EXPECT_TRUE(std::holds_alternative<cmd::Disable>(ok(R"({"cmd":"disable"})").command));
  EXPECT_TRUE(std::holds_alternative<cmd::Home>(ok(R"({"cmd":"home"})").command));
  EXPECT_TRUE(std::holds_alternative<cmd::Stop>(ok(R"({"cmd":"stop"})").command));
  EXPECT_TRUE(std::holds_alternative<cmd::Stats>(ok(R"({"cmd":"stats"})").command));
  EXPECT_TRUE(std::holds_alternative<cmd::Reload>(ok(R"({"cmd":"reload"})").command));
  EXPECT_TRUE(std::holds_alternative<cmd::Drives>(ok(R"({"cmd":"drives"})").command));
  EXPECT_EQ(code(R"({"cmd":"drives","drive":1})"), ErrorCode::bad_request);  // it takes no arguments
  // Surrounding whitespace and a CR (a telnet/socat CRLF line) are JSON whitespace.
  EXPECT_TRUE(std::holds_alternative<cmd::Status>(ok(" \t{ \"cmd\" : \"status\" }\r").command));
}

TEST(Protocol, IdIsEchoedWhateverItsKind) {
  EXPECT_EQ(ok(R"({"cmd":"status","id":7})").id, json(7));
  EXPECT_EQ(ok(R"({"cmd":"status","id":-3})").id, json(-3));
  EXPECT_EQ(ok(R"({"cmd":"status","id":"abc"})").id, json("abc"));
  EXPECT_TRUE(ok(R"({"cmd":"status","id":null})").id.is_null());
  EXPECT_TRUE(ok(R"({"cmd":"status"})").id.is_null());
  // The id is kept for the echo even when the rest of the request is bad.
  EXPECT_EQ(err(R"({"cmd":"nope","id":42})").id, json(42));
  EXPECT_EQ(err(R"({"cmd":"move","id":"x","pose":[1]})").id, json("x"));
  EXPECT_EQ(err(R"({"id":5})").id, json(5));
}

TEST(Protocol, BadIds) {
  EXPECT_EQ(code(R"({"cmd":"status","id":1.5})"), ErrorCode::bad_request);
  EXPECT_EQ(code(R"({"cmd":"status","id":[1]})"), ErrorCode::bad_request);
  EXPECT_EQ(code(R"({"cmd":"status","id":{"a":1}})"), ErrorCode::bad_request);
  EXPECT_EQ(code(R"({"cmd":"status","id":true})"), ErrorCode::bad_request);
  const std::string long_id = R"({"cmd":"status","id":")" + std::string(kMaxIdBytes + 1, 'a') + "\"}";
  EXPECT_EQ(code(long_id), ErrorCode::bad_request);
  EXPECT_TRUE(err(long_id).id.is_null());
  const std::string max_id = R"({"cmd":"status","id":")" + std::string(kMaxIdBytes, 'a') + "\"}";
  EXPECT_EQ(ok(max_id).id, json(std::string(kMaxIdBytes, 'a')));
}

TEST(Protocol, Move) {
  const Request r = ok(R"({"cmd":"move","pose":[0.01,-0.02,0.8,0.1,-0.05,3.14159],"speed_scale":0.5})");
  const auto m = std::get<cmd::Move>(r.command);
  EXPECT_EQ(m.pose, (std::array<double, 6>{0.01, -0.02, 0.8, 0.1, -0.05, 3.14159}));
  EXPECT_EQ(m.speed_scale, 0.5);
  // Integers are numbers; speed_scale defaults to 1; 1 itself is allowed.
  const auto m2 = std::get<cmd::Move>(ok(R"({"cmd":"move","pose":[0,0,1,0,0,0]})").command);
  EXPECT_EQ(m2.pose[2], 1.0);
  EXPECT_EQ(m2.speed_scale, 1.0);
  EXPECT_EQ(std::get<cmd::Move>(ok(R"({"cmd":"move","pose":[0,0,1,0,0,0],"speed_scale":1})").command).speed_scale, 1.0);
  EXPECT_EQ(std::get<cmd::Move>(ok(R"({"cmd":"move","pose":[10,-10,0,-3.14159,0,0]})").command).pose[0], 10.0);
}

TEST(Protocol, MoveBadArguments) {
  const char* bad[] = {
      R"({"cmd":"move"})",                                          // missing pose
      R"({"cmd":"move","pose":null})",                              // wrong type
      R"({"cmd":"move","pose":"0,0,0,0,0,0"})",                     // wrong type
      R"({"cmd":"move","pose":{"x":0}})",                           // wrong type
      R"({"cmd":"move","pose":[]})",                                // wrong length
      R"({"cmd":"move","pose":[0,0,0,0,0]})",                       // wrong length
      R"({"cmd":"move","pose":[0,0,0,0,0,0,0]})",                   // wrong length
      R"({"cmd":"move","pose":[0,0,"1",0,0,0]})",                   // element type
      R"({"cmd":"move","pose":[0,0,true,0,0,0]})",                  // bool is not a number
      R"({"cmd":"move","pose":[0,0,null,0,0,0]})",                  // null (what NaN dumps as)
      R"({"cmd":"move","pose":[0,0,[1],0,0,0]})",                   // nested array
      R"({"cmd":"move","pose":[0,0,800,0,0,0]})",                   // millimetres, not metres
      R"({"cmd":"move","pose":[0,0,-10.5,0,0,0]})",                 // out of range
      R"({"cmd":"move","pose":[0,0,1,4,0,0]})",                     // angle beyond pi
      R"({"cmd":"move","pose":[0,0,1,0,0,-3.2]})",                  // angle beyond -pi
      R"({"cmd":"move","pose":[0,0,1,0,0,0],"speed_scale":0})",     // (0, 1]
      R"({"cmd":"move","pose":[0,0,1,0,0,0],"speed_scale":-0.5})",  //
      R"({"cmd":"move","pose":[0,0,1,0,0,0],"speed_scale":1.0001})",
      R"({"cmd":"move","pose":[0,0,1,0,0,0],"speed_scale":"fast"})",
      R"({"cmd":"move","pose":[0,0,1,0,0,0],"speed_scale":null})",
      R"({"cmd":"move","pose":[0,0,1,0,0,0],"speed_scale":1e-400})",  // underflows to 0
      R"({"cmd":"move","pose":[0,0,1,0,0,0],"speed":0.5})",           // unknown key
  };
  for (const char* line : bad) EXPECT_EQ(code(line), ErrorCode::bad_request) << line;
}

TEST(Protocol, NonFiniteAndHugeNumbers) {
  // JSON has no NaN/inf literals; they are malformed JSON, still bad_request.
  EXPECT_EQ(code(R"({"cmd":"move","pose":[NaN,0,1,0,0,0]})"), ErrorCode::bad_request);
  EXPECT_EQ(code(R"({"cmd":"move","pose":[Infinity,0,1,0,0,0]})"), ErrorCode::bad_request);
  EXPECT_EQ(code(R"({"cmd":"move","pose":[-inf,0,1,0,0,0]})"), ErrorCode::bad_request);
  // Overflowing a double: nlohmann refuses it (out_of_range 406), reported as bad_request.
  EXPECT_EQ(code(R"({"cmd":"move","pose":[1e400,0,1,0,0,0]})"), ErrorCode::bad_request);
  EXPECT_EQ(code(R"({"cmd":"move","pose":[-1e309,0,1,0,0,0]})"), ErrorCode::bad_request);
  // Integers beyond 64 bits become doubles: finite but out of range.
  EXPECT_EQ(code(R"({"cmd":"move","pose":[123456789012345678901234567890,0,1,0,0,0]})"), ErrorCode::bad_request);
  EXPECT_EQ(code(R"({"cmd":"move","pose":[18446744073709551615,0,1,0,0,0]})"), ErrorCode::bad_request);
  EXPECT_EQ(code(R"({"cmd":"status","id":18446744073709551616})"), ErrorCode::bad_request);  // a double id
  EXPECT_EQ(ok(R"({"cmd":"status","id":18446744073709551615})").id, json(18446744073709551615ull));
  // A long mantissa is fine.
  EXPECT_NEAR(
      std::get<cmd::Move>(ok(R"({"cmd":"move","pose":[0.100000000000000000000000000001,0,1,0,0,0]})").command).pose[0],
      0.1, 1e-15);
}

TEST(Protocol, Run) {
  const auto b = std::get<cmd::Run>(ok(R"({"cmd":"run","trajectory":"benchmark"})").command);
  EXPECT_EQ(b.source, cmd::Run::Source::benchmark);
  EXPECT_TRUE(b.file.empty());
  const auto f = std::get<cmd::Run>(ok(R"({"cmd":"run","file":"/tmp/t.csv"})").command);
  EXPECT_EQ(f.source, cmd::Run::Source::file);
  EXPECT_EQ(f.file, "/tmp/t.csv");
  const char* bad[] = {
      R"({"cmd":"run"})",
      R"({"cmd":"run","trajectory":"benchmark","file":"/tmp/t.csv"})",  // both
      R"({"cmd":"run","trajectory":"circle"})",
      R"({"cmd":"run","trajectory":1})",
      R"({"cmd":"run","file":"t.csv"})",  // relative
      R"({"cmd":"run","file":""})",
      R"({"cmd":"run","file":7})",
      R"({"cmd":"run","file":"/tmp/a\u0000b"})",  // NUL inside the path
      R"({"cmd":"run","file":"/tmp/t.csv","speed_scale":0.5})",
  };
  for (const char* line : bad) EXPECT_EQ(code(line), ErrorCode::bad_request) << line;
  const std::string long_path = R"({"cmd":"run","file":"/)" + std::string(kMaxPathBytes, 'a') + "\"}";
  EXPECT_EQ(code(long_path), ErrorCode::bad_request);
}

TEST(Protocol, Mode) {
  EXPECT_EQ(std::get<cmd::Mode>(ok(R"({"cmd":"mode","mode":"pid"})").command).mode, ControlMode::pid);
  EXPECT_EQ(std::get<cmd::Mode>(ok(R"({"cmd":"mode","mode":"feedforward"})").command).mode, ControlMode::feedforward);
  EXPECT_EQ(std::get<cmd::Mode>(ok(R"({"cmd":"mode","mode":"decoupled"})").command).mode, ControlMode::decoupled);
  EXPECT_EQ(code(R"({"cmd":"mode"})"), ErrorCode::bad_request);
  EXPECT_EQ(code(R"({"cmd":"mode","mode":"PID"})"), ErrorCode::bad_request);
  EXPECT_EQ(code(R"({"cmd":"mode","mode":2})"), ErrorCode::bad_request);
  EXPECT_EQ(code(R"({"cmd":"mode","mode":"pid","gain":1})"), ErrorCode::bad_request);
}

TEST(Protocol, Record) {
  const auto s = std::get<cmd::Record>(ok(R"({"cmd":"record","action":"start","file":"/var/tmp/r.csv"})").command);
  EXPECT_EQ(s.action, cmd::Record::Action::start);
  EXPECT_EQ(s.file, "/var/tmp/r.csv");
  const auto t = std::get<cmd::Record>(ok(R"({"cmd":"record","action":"stop"})").command);
  EXPECT_EQ(t.action, cmd::Record::Action::stop);
  const char* bad[] = {
      R"({"cmd":"record"})",
      R"({"cmd":"record","action":"start"})",
      R"({"cmd":"record","action":"start","file":"r.csv"})",
      R"({"cmd":"record","action":"stop","file":"/tmp/r.csv"})",
      R"({"cmd":"record","action":"pause"})",
      R"({"cmd":"record","action":true})",
  };
  for (const char* line : bad) EXPECT_EQ(code(line), ErrorCode::bad_request) << line;
}

TEST(Protocol, ExtraKeysAreErrorsEvenOnArgumentLessCommands) {
  EXPECT_EQ(code(R"({"cmd":"status","verbose":true})"), ErrorCode::bad_request);
  EXPECT_EQ(code(R"({"cmd":"stop","pose":[0,0,1,0,0,0]})"), ErrorCode::bad_request);
  EXPECT_EQ(code(R"({"cmd":"enable","":1})"), ErrorCode::bad_request);
}

TEST(Protocol, DuplicateKeysAreErrors) {
  EXPECT_EQ(code(R"({"cmd":"move","cmd":"stop"})"), ErrorCode::bad_request);
  EXPECT_EQ(code(R"({"cmd":"move","pose":[0,0,1,0,0,0],"pose":[0,0,0.9,0,0,0]})"), ErrorCode::bad_request);
  EXPECT_EQ(code(R"({"cmd":"status","id":1,"id":2})"), ErrorCode::bad_request);
}

TEST(Protocol, CommandErrors) {
  EXPECT_EQ(code(R"({"cmd":"launch"})"), ErrorCode::unknown_command);
  EXPECT_EQ(code(R"({"cmd":"STATUS"})"), ErrorCode::unknown_command);
  EXPECT_EQ(code(R"({"cmd":""})"), ErrorCode::unknown_command);
  EXPECT_EQ(code(R"({"cmd":"status\u0000"})"), ErrorCode::unknown_command);
  EXPECT_EQ(code(R"({})"), ErrorCode::bad_request);  // missing cmd
  EXPECT_EQ(code(R"({"command":"status"})"), ErrorCode::bad_request);
  EXPECT_EQ(code(R"({"cmd":1})"), ErrorCode::bad_request);
  EXPECT_EQ(code(R"({"cmd":null})"), ErrorCode::bad_request);
  EXPECT_EQ(code(R"({"cmd":["status"]})"), ErrorCode::bad_request);
  // A long unknown name is quoted truncated.
  EXPECT_LT(err(R"({"cmd":")" + std::string(10000, 'x') + "\"}").message.size(), 200u);
}

TEST(Protocol, MalformedJson) {
  const char* bad[] = {
      "",
      "   ",
      "\r",
      "{",
      "}",
      "{\"cmd\":\"status\"",
      "{\"cmd\":\"status\"}}",  // trailing garbage
      "{\"cmd\":\"status\"} {\"cmd\":\"status\"}",
      "{'cmd':'status'}",
      "{cmd:status}",
      "{\"cmd\":\"status\",}",
      "status",
      "[\"status\"]",  // not an object
      "\"status\"",
      "42",
      "null",
      "true",
      "{\"cmd\":\"status\"} // comment",
      "{\"cmd\":\"stat\\us\"}",    // bad escape
      "{\"cmd\":\"status\x01\"}",  // raw control character in a string
  };
  for (const char* line : bad) EXPECT_EQ(code(line), ErrorCode::bad_request) << "'" << line << "'";
}

TEST(Protocol, EmbeddedNulAndNonUtf8) {
  using namespace std::string_literals;
  EXPECT_EQ(code("{\"cmd\":\"status\"}\0"s), ErrorCode::bad_request);
  EXPECT_EQ(code("\0{\"cmd\":\"status\"}"s), ErrorCode::bad_request);
  EXPECT_EQ(code("{\"cmd\":\"st\0atus\"}"s), ErrorCode::bad_request);
  EXPECT_EQ(code("{\"cmd\":\"\xff\xfe\"}"), ErrorCode::bad_request);                    // invalid UTF-8
  EXPECT_EQ(code("{\"cmd\":\"\xc3\x28\"}"), ErrorCode::bad_request);                    // bad continuation
  EXPECT_EQ(code("{\"cmd\":\"\xed\xa0\x80\"}"), ErrorCode::bad_request);                // a UTF-16 surrogate
  EXPECT_EQ(code("{\"cmd\":\"status\",\"id\":\"\xc0\xaf\"}"), ErrorCode::bad_request);  // overlong
  EXPECT_EQ(code("\xef\xbb\xbf{\"cmd\":\"status\"}x"), ErrorCode::bad_request);
  // Valid UTF-8 in an id is fine and echoed.
  EXPECT_EQ(ok("{\"cmd\":\"status\",\"id\":\"h\xc3\xa9xapod\"}").id, json("h\xc3\xa9xapod"));
  // The error message quoting binary input still serialises.
  const RequestError e = err("{\"cmd\":\"\xff\xfe");
  EXPECT_NO_THROW((void)serialize_line(error_reply(e)));
}

TEST(Protocol, DeepNestingIsRefusedBeforeParsing) {
  const std::string deep_array = "{\"cmd\":\"status\",\"x\":" + std::string(100000, '[');
  EXPECT_EQ(code(deep_array.substr(0, kMaxLineBytes)), ErrorCode::bad_request);
  std::string balanced = std::string(kMaxDepth + 1, '[') + std::string(kMaxDepth + 1, ']');
  EXPECT_EQ(code(balanced), ErrorCode::bad_request);
  std::string objects;
  for (int i = 0; i < 1000; ++i) objects += "{\"a\":";
  objects += "1" + std::string(1000, '}');
  EXPECT_EQ(code(objects), ErrorCode::bad_request);
  // Brackets inside strings are not nesting.
  EXPECT_EQ(ok("{\"cmd\":\"status\",\"id\":\"[[[[[[[[[[[[[[[[{{{{{{{{{{{{\"}").id,
            json("[[[[[[[[[[[[[[[[{{{{{{{{{{{{"));
  // Within the limit, the structure is parsed and rejected on its merits.
  EXPECT_EQ(err("{\"cmd\":\"move\",\"pose\":[[[[1]]]]}").code, ErrorCode::bad_request);
}

TEST(Protocol, LineLimit) {
  std::string line = R"({"cmd":"status","id":")";
  line += std::string(kMaxLineBytes + 1 - line.size() - 2, ' ');
  line += "\"}";
  ASSERT_EQ(line.size(), kMaxLineBytes + 1);
  EXPECT_EQ(code(line), ErrorCode::line_too_long);
  // Exactly at the limit: parsed (and refused here for its long id, not its length).
  EXPECT_EQ(code(line.substr(1)), ErrorCode::bad_request);
  std::string padded = R"({"cmd":"status"})" + std::string(kMaxLineBytes - 16, ' ');
  ASSERT_EQ(padded.size(), kMaxLineBytes);
  EXPECT_TRUE(parse_request(padded).ok());
}

TEST(Protocol, ManyKeysDoNotMakeItSlow) {
  // ~9000 distinct keys in one object: the duplicate check is a set, not a scan per key.
  std::string line = "{\"cmd\":\"status\"";
  for (int i = 0; line.size() < kMaxLineBytes - 20; ++i) line += ",\"k" + std::to_string(i) + "\":0";
  line += "}";
  EXPECT_EQ(code(line), ErrorCode::bad_request);  // unknown key k0
}

TEST(Protocol, RandomBytesNeverThrowOrCrash) {
  // A cheap stand-in for the fuzzer, deterministic: random bytes, and random mutations of
  // valid requests (which reach deeper into the validation).
  std::mt19937 rng(12345);
  const std::string seeds[] = {
      R"({"cmd":"move","id":1,"pose":[0.01,-0.02,0.8,0.1,-0.05,0.2],"speed_scale":0.5})",
      R"({"cmd":"run","file":"/tmp/t.csv"})",
      R"({"cmd":"record","action":"start","file":"/tmp/r.csv"})",
      R"({"cmd":"mode","mode":"decoupled","id":"x"})",
  };
  std::size_t oks = 0;
  for (int n = 0; n < 20000; ++n) {
    std::string s;
    if (n % 2 == 0) {
      const std::size_t len = rng() % 64;
      for (std::size_t i = 0; i < len; ++i) s += static_cast<char>(rng() & 0xff);
    } else {
      s = seeds[rng() % 4];
      const int edits = 1 + static_cast<int>(rng() % 4);
      for (int e = 0; e < edits; ++e) {
        const std::size_t pos = rng() % s.size();
        switch (rng() % 3) {
          case 0: s[pos] = static_cast<char>(rng() & 0xff); break;
          case 1: s.erase(pos, 1); break;
          default: {
            // Through an iterator: GCC 12's -Wrestrict misfires on insert(pos, 1, c).
            const char c = "[]{}\",:0e-.\\"[rng() % 12];
            s.insert(s.begin() + static_cast<std::ptrdiff_t>(pos), c);
            break;
          }
        }
        if (s.empty()) s.push_back('{');
      }
    }
    const ParseResult r = parse_request(s);
    if (r.ok()) {
      ++oks;
      // Whatever parsed re-encodes to a request that parses to the same thing.
      const ParseResult again = parse_request(to_json(r.value()).dump());
      ASSERT_TRUE(again.ok()) << s;
      EXPECT_EQ(again.value(), r.value()) << s;
    } else {
      EXPECT_FALSE(r.error().message.empty());
      EXPECT_NO_THROW((void)serialize_line(error_reply(r.error())));
    }
  }
  EXPECT_GT(oks, 0u);
}

TEST(Protocol, RequestRoundTrip) {
  const Request requests[] = {
      {cmd::Status{}, nullptr},
      {cmd::Stop{}, 3},
      {cmd::Move{{0.01, 0.02, 0.9, 0.1, 0.2, -0.3}, 0.25}, "m"},
      {cmd::Move{{0, 0, 1, 0, 0, 0}, 1.0}, nullptr},
      {cmd::Run{cmd::Run::Source::benchmark, ""}, 1},
      {cmd::Run{cmd::Run::Source::file, "/a/b.csv"}, 2},
      {cmd::Mode{ControlMode::feedforward}, nullptr},
      {cmd::Record{cmd::Record::Action::start, "/r.csv"}, nullptr},
      {cmd::Record{cmd::Record::Action::stop, ""}, nullptr},
      {cmd::Drives{}, 7},
      {cmd::Subscribe{250.0}, 8},
      {cmd::Unsubscribe{}, nullptr},
      {cmd::Geometry{}, "g"},
  };
  for (const Request& r : requests) {
    const std::string line = to_json(r).dump();
    const ParseResult p = parse_request(line);
    ASSERT_TRUE(p.ok()) << line << ": " << p.error().message;
    EXPECT_EQ(p.value(), r) << line;
  }
}

TEST(Protocol, SubscribeRateIsBoundedAndOptional) {
  const ParseResult plain = parse_request(R"({"cmd":"subscribe"})");
  ASSERT_TRUE(plain.ok());
  EXPECT_EQ(std::get<cmd::Subscribe>(plain.value().command).rate_hz, 100.0);  // the documented default
  for (const char* bad : {R"({"cmd":"subscribe","rate_hz":0})", R"({"cmd":"subscribe","rate_hz":-5})",
                          R"({"cmd":"subscribe","rate_hz":1e300})", R"({"cmd":"subscribe","rate_hz":"100"})",
                          R"({"cmd":"subscribe","rate_hz":null})", R"({"cmd":"subscribe","rate":100})",
                          R"({"cmd":"unsubscribe","rate_hz":1})", R"({"cmd":"geometry","x":1})"}) {
    const ParseResult p = parse_request(bad);
    ASSERT_FALSE(p.ok()) << bad;
    EXPECT_EQ(p.error().code, ErrorCode::bad_request) << bad;
  }
  const ParseResult top = parse_request(R"({"cmd":"subscribe","rate_hz":100000})");
  ASSERT_TRUE(top.ok());  // the daemon, not the parser, knows the cycle rate
}

TEST(Protocol, ErrorCodeNames) {
  const ErrorCode all[] = {ErrorCode::bad_request,       ErrorCode::unknown_command,   ErrorCode::line_too_long,
                           ErrorCode::not_enabled,       ErrorCode::faulted,           ErrorCode::busy,
                           ErrorCode::not_at_standstill, ErrorCode::refused,           ErrorCode::config_error,
                           ErrorCode::io_error,          ErrorCode::permission_denied, ErrorCode::internal};
  for (ErrorCode c : all) EXPECT_EQ(error_code_from_string(to_string(c)), c) << to_string(c);
  EXPECT_STREQ(to_string(ErrorCode::not_at_standstill), "not_at_standstill");
  EXPECT_FALSE(error_code_from_string("nope").has_value());
}

TEST(Protocol, Replies) {
  const json okr = ok_reply({{"state", "enabled"}, {"ok", false}, {"id", 9}}, 5);
  EXPECT_EQ(okr["ok"], true);
  EXPECT_EQ(okr["id"], 5);  // data cannot override ok/id
  EXPECT_EQ(okr["state"], "enabled");
  EXPECT_TRUE(ok_reply()["id"].is_null());
  EXPECT_EQ(ok_reply(json::array({1, 2}))["data"], json::array({1, 2}));

  const json e = error_reply(ErrorCode::not_enabled, "drives are disabled", "a");
  EXPECT_EQ(e["ok"], false);
  EXPECT_EQ(e["id"], "a");
  EXPECT_EQ(e["error"]["code"], "not_enabled");
  EXPECT_EQ(e["error"]["message"], "drives are disabled");

  const std::string line = serialize_line(e);
  ASSERT_EQ(line.back(), '\n');
  EXPECT_EQ(line.find('\n'), line.size() - 1);  // one line, even with newlines in messages
  EXPECT_EQ(serialize_line(error_reply(ErrorCode::internal, "a\nb")).find('\n'),
            serialize_line(error_reply(ErrorCode::internal, "a\nb")).size() - 1);
  // Invalid UTF-8 from the daemon's side (e.g. a file name) is replaced, not thrown.
  EXPECT_NO_THROW((void)serialize_line(error_reply(ErrorCode::io_error, "cannot open /tmp/\xff.csv")));

  const Reply r = read_reply(json::parse(line));
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.code, ErrorCode::not_enabled);
  EXPECT_EQ(r.message, "drives are disabled");
  EXPECT_EQ(r.id, "a");
  const Reply odd = read_reply(json{{"ok", false}, {"error", {{"code", "from_the_future"}, {"message", "m"}}}});
  EXPECT_EQ(odd.code, ErrorCode::internal);
  EXPECT_EQ(odd.code_name, "from_the_future");
  EXPECT_FALSE(read_reply(json::array()).ok);
  EXPECT_FALSE(read_reply(json{{"ok", "yes"}}).ok);
  EXPECT_TRUE(read_reply(ok_reply({{"message", "gains reloaded"}})).ok);
  EXPECT_EQ(read_reply(ok_reply({{"message", "gains reloaded"}})).message, "gains reloaded");
}

TEST(Protocol, StatusRoundTripAndTolerance) {
  StatusReport s;
  s.state = "moving";
  s.mode = ControlMode::decoupled;
  s.standstill = false;
  s.fault = FaultInfo{"following_error", "drive 3: 5.2 mm > 5 mm", "immediate"};
  s.motion = MotionProgress{7, "benchmark", 1.28, 2.03, 0.63};
  s.last_motion = MotionOutcome{6, "home", "completed", 1.5, 1.5, 12.5};
  s.pose = std::array<double, 6>{0.1, 0.2, 0.9, 0.01, 0.02, 0.03};
  s.max_error_um = 41.0;
  s.cycles = 123456;
  const json j = ok_reply(to_json(s), 1);
  const StatusReport back = status_from_json(j);
  EXPECT_EQ(back.state, "moving");
  EXPECT_EQ(back.mode, ControlMode::decoupled);
  EXPECT_FALSE(back.standstill);
  ASSERT_TRUE(back.fault && back.motion && back.last_motion);
  EXPECT_EQ(back.fault->code, "following_error");
  EXPECT_EQ(back.motion->id, 7u);
  EXPECT_EQ(back.motion->name, "benchmark");
  EXPECT_DOUBLE_EQ(back.motion->progress, 0.63);
  EXPECT_EQ(back.last_motion->outcome, "completed");
  EXPECT_DOUBLE_EQ(back.last_motion->max_error_um, 12.5);
  EXPECT_EQ(back.pose, s.pose);
  EXPECT_EQ(back.cycles, 123456u);
  EXPECT_TRUE(j["fault"].is_object());

  StatusReport idle;
  const json ij = to_json(idle);
  EXPECT_TRUE(ij["fault"].is_null());
  EXPECT_TRUE(ij["motion"].is_null());
  EXPECT_TRUE(ij["last_motion"].is_null());
  EXPECT_TRUE(ij["pose"].is_null()) << "no pose before one was measured";
  EXPECT_FALSE(status_from_json(ij).pose);

  // Ill-typed or missing fields keep their defaults; nothing throws.
  const StatusReport junk = status_from_json(json{{"state", 3}, {"motion", "x"}, {"pose", {1, 2}}, {"cycles", -1}});
  EXPECT_EQ(junk.state, "disabled");
  EXPECT_FALSE(junk.motion);
  EXPECT_FALSE(junk.pose);
  EXPECT_EQ(junk.cycles, 0u);
  EXPECT_NO_THROW((void)status_from_json(json::array()));
  // A mode this client does not know, or none, is no mode: never read as pid (the default).
  EXPECT_FALSE(junk.mode) << "no mode field";
  EXPECT_FALSE(status_from_json(json{{"mode", "turbo"}}).mode);
  EXPECT_FALSE(status_from_json(json{{"mode", 2}}).mode);
  EXPECT_EQ(status_from_json(json{{"mode", "feedforward"}}).mode, ControlMode::feedforward);

  const auto acc = motion_accepted_from_json(ok_reply(to_json(MotionAccepted{9, "move", 0.8})));
  ASSERT_TRUE(acc);
  EXPECT_EQ(acc->id, 9u);
  EXPECT_EQ(acc->name, "move");
  EXPECT_FALSE(motion_accepted_from_json(ok_reply()));
}
