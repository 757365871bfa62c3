// SPDX-License-Identifier: Apache-2.0
#include "pkmd/canopen/sdo_server.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cstddef>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "pkmd/canopen/sdo.hpp"

namespace pkmd::canopen {
namespace {

constexpr std::uint8_t kNode = 5;
constexpr std::uint32_t kReq = 0x605;
constexpr std::uint32_t kResp = 0x585;

// A small object dictionary of its own (the oracle: bytes written are bytes read back).
class FakeDictionary final : public SdoObjectAccess {
 public:
  struct Object {
    std::uint16_t index = 0;
    std::uint8_t sub = 0;
    std::vector<std::uint8_t> bytes;
    bool writable = false;
    std::size_t fixed_len = 0;  // 0: any length
  };
  std::vector<Object> objects;
  int reads = 0;
  int writes = 0;

  FakeDictionary() {
    add_string(0x1008, 0, "pkmd emulated drive");  // 19 bytes
    add_string(0x100A, 0, "1.4.2-rc1");            // 9 bytes
    objects.push_back({0x2000, 0, {}, true, 0});   // a domain, any length
    objects.push_back({0x2000, 1, {}, true, 0});
    objects.push_back({0x6060, 0, {0}, true, 1});
    objects.push_back({0x2001, 0, std::vector<std::uint8_t>(300, 0xAB), false, 0});  // longer than the buffer
    objects.push_back({0x2002, 0, {}, false, 0});                                    // empty
    objects.push_back({0x2003, 0, std::vector<std::uint8_t>(kSdoMaxData, 0x5A), false, 0});
  }
  void add_string(std::uint16_t index, std::uint8_t sub, const std::string& s) {
    objects.push_back({index, sub, std::vector<std::uint8_t>(s.begin(), s.end()), false, 0});
  }
  Object* find(std::uint16_t index, std::uint8_t sub, std::uint32_t& code) {
    bool index_seen = false;
    for (Object& o : objects) {
      if (o.index != index) continue;
      index_seen = true;
      if (o.sub == sub) return &o;
    }
    code = index_seen ? sdo_abort::kNoSubindex : sdo_abort::kNoObject;
    return nullptr;
  }
  std::uint32_t sdo_read(std::uint16_t index, std::uint8_t sub, std::span<std::uint8_t> out,
                         std::size_t& len) noexcept override {
    ++reads;
    std::uint32_t code = 0;
    Object* o = find(index, sub, code);
    if (o == nullptr) return code;
    len = o->bytes.size();
    for (std::size_t i = 0; i < len && i < out.size(); ++i) out[i] = o->bytes[i];
    return 0;
  }
  std::uint32_t sdo_write(std::uint16_t index, std::uint8_t sub, std::span<const std::uint8_t> data) noexcept override {
    std::uint32_t code = 0;
    Object* o = find(index, sub, code);
    if (o == nullptr) return code;
    if (!o->writable) return sdo_abort::kReadOnly;
    if (o->fixed_len != 0 && data.size() != o->fixed_len) return sdo_abort::kTypeLength;
    o->bytes.assign(data.begin(), data.end());
    ++writes;
    return 0;
  }
  std::vector<std::uint8_t> bytes(std::uint16_t index, std::uint8_t sub) {
    std::uint32_t code = 0;
    Object* o = find(index, sub, code);
    return o != nullptr ? o->bytes : std::vector<std::uint8_t>{};
  }
};

Frame raw(std::uint32_t id, std::array<std::uint8_t, 8> b) {
  Frame f = make_frame(id, {});
  f.len = 8;
  for (std::size_t i = 0; i < 8; ++i) f.data[i] = b[i];
  return f;
}
Frame req(std::array<std::uint8_t, 8> b) { return raw(kReq, b); }
std::array<std::uint8_t, 8> bytes_of(const Frame& f) {
  std::array<std::uint8_t, 8> b{};
  for (std::size_t i = 0; i < 8; ++i) b[i] = f.data[i];
  return b;
}
using B = std::array<std::uint8_t, 8>;

std::vector<std::uint8_t> pattern(std::size_t n, unsigned seed) {
  std::vector<std::uint8_t> v(n);
  for (std::size_t i = 0; i < n; ++i) v[i] = static_cast<std::uint8_t>(seed * 13 + i * 29 + 3);
  return v;
}

struct Rig {
  FakeDictionary od;
  SdoServer server{kNode, 1000};
  std::int64_t now = 0;
  // One request in; the response out (ASSERT there is one).
  Frame ask(const Frame& f) {
    Frame r;
    EXPECT_TRUE(server.on_request(f, od, now, r));
    EXPECT_EQ(r.id, kResp);
    EXPECT_EQ(r.len, 8);
    return r;
  }
  B ask_bytes(const B& b) { return bytes_of(ask(req(b))); }
};

B abort_bytes(std::uint16_t index, std::uint8_t sub, std::uint32_t code) {
  return {0x80,
          static_cast<std::uint8_t>(index),
          static_cast<std::uint8_t>(index >> 8),
          sub,
          static_cast<std::uint8_t>(code),
          static_cast<std::uint8_t>(code >> 8),
          static_cast<std::uint8_t>(code >> 16),
          static_cast<std::uint8_t>(code >> 24)};
}

TEST(SdoServer, ExpeditedUploadAndDownload) {
  Rig r;
  EXPECT_EQ(r.ask_bytes({0x2F, 0x60, 0x60, 0x00, 0x0A}), (B{0x60, 0x60, 0x60, 0x00}));
  EXPECT_EQ(r.od.bytes(0x6060, 0), std::vector<std::uint8_t>{0x0A});
  EXPECT_EQ(r.ask_bytes({0x40, 0x60, 0x60, 0x00}), (B{0x4F, 0x60, 0x60, 0x00, 0x0A}));
  EXPECT_EQ(r.ask_bytes({0x2B, 0x60, 0x60, 0x00, 1, 2}), abort_bytes(0x6060, 0, sdo_abort::kTypeLength));
  // e = 1, s = 0: four bytes, size not indicated.
  EXPECT_EQ(r.ask_bytes({0x22, 0x00, 0x20, 0x01, 1, 2, 3, 4}), (B{0x60, 0x00, 0x20, 0x01}));
  EXPECT_EQ(r.od.bytes(0x2000, 1), (std::vector<std::uint8_t>{1, 2, 3, 4}));
  EXPECT_EQ(r.server.counters().uploads, 1U);
  EXPECT_EQ(r.server.counters().downloads, 2U);
  EXPECT_EQ(r.server.requests(), 4U);
  EXPECT_EQ(r.server.aborts_sent(), 1U);
  EXPECT_FALSE(r.server.busy());
}

TEST(SdoServer, SegmentedUploadOfTheDeviceName) {
  Rig r;
  // 0x41: initiate upload response, e = 0, s = 1, size 19.
  EXPECT_EQ(r.ask_bytes({0x40, 0x08, 0x10, 0x00}), (B{0x41, 0x08, 0x10, 0x00, 19, 0, 0, 0}));
  EXPECT_TRUE(r.server.busy());
  EXPECT_EQ(r.ask_bytes({0x60}), (B{0x00, 'p', 'k', 'm', 'd', ' ', 'e', 'm'}));
  EXPECT_EQ(r.ask_bytes({0x70}), (B{0x10, 'u', 'l', 'a', 't', 'e', 'd', ' '}));
  // The last: 5 bytes, n = 2, c = 1, t = 0.
  EXPECT_EQ(r.ask_bytes({0x60}), (B{0x05, 'd', 'r', 'i', 'v', 'e', 0, 0}));
  EXPECT_FALSE(r.server.busy());
  EXPECT_EQ(r.server.counters().uploads, 1U);
  EXPECT_EQ(r.od.reads, 1);  // one snapshot at the initiate
  // Another segment request now: no transfer open.
  EXPECT_EQ(r.ask_bytes({0x70}), abort_bytes(0, 0, sdo_abort::kCommandSpecifier));
}

TEST(SdoServer, SegmentedDownloadIsWrittenOnceComplete) {
  Rig r;
  EXPECT_EQ(r.ask_bytes({0x21, 0x00, 0x20, 0x00, 10, 0, 0, 0}), (B{0x60, 0x00, 0x20, 0x00}));
  EXPECT_EQ(r.ask_bytes({0x00, 1, 2, 3, 4, 5, 6, 7}), (B{0x20}));
  EXPECT_EQ(r.od.writes, 0);                            // buffered
  EXPECT_EQ(r.ask_bytes({0x19, 8, 9, 10}), (B{0x30}));  // t = 1, n = 4, c = 1
  EXPECT_EQ(r.od.writes, 1);
  EXPECT_EQ(r.od.bytes(0x2000, 0), (std::vector<std::uint8_t>{1, 2, 3, 4, 5, 6, 7, 8, 9, 10}));
  EXPECT_EQ(r.server.counters().downloads, 1U);
  // Size not indicated (s = 0): whatever arrives until c = 1.
  EXPECT_EQ(r.ask_bytes({0x20, 0x00, 0x20, 0x00}), (B{0x60, 0x00, 0x20, 0x00}));
  EXPECT_EQ(r.ask_bytes({0x0D, 42}), (B{0x20}));  // n = 6, c = 1
  EXPECT_EQ(r.od.bytes(0x2000, 0), std::vector<std::uint8_t>{42});
  // An empty object: one segment, n = 7.
  EXPECT_EQ(r.ask_bytes({0x21, 0x00, 0x20, 0x00, 0, 0, 0, 0}), (B{0x60, 0x00, 0x20, 0x00}));
  EXPECT_EQ(r.ask_bytes({0x0F}), (B{0x20}));
  EXPECT_TRUE(r.od.bytes(0x2000, 0).empty());
}

TEST(SdoServer, SegmentedDownloadOfTheWrongSizeIsAborted) {
  Rig r;
  // Announced 10, 14 sent.
  r.ask_bytes({0x21, 0x00, 0x20, 0x00, 10});
  r.ask_bytes({0x00, 1, 2, 3, 4, 5, 6, 7});
  EXPECT_EQ(r.ask_bytes({0x11, 1, 2, 3, 4, 5, 6, 7}), abort_bytes(0x2000, 0, 0x06070010));
  EXPECT_FALSE(r.server.busy());
  // Announced 10, 9 sent.
  r.ask_bytes({0x21, 0x00, 0x20, 0x00, 10});
  r.ask_bytes({0x00, 1, 2, 3, 4, 5, 6, 7});
  EXPECT_EQ(r.ask_bytes({0x1B, 1, 2}), abort_bytes(0x2000, 0, 0x06070010));
  EXPECT_EQ(r.od.writes, 0);
  // Longer than the buffer.
  EXPECT_EQ(r.ask_bytes({0x21, 0x00, 0x20, 0x00, 0x01, 0x01}), abort_bytes(0x2000, 0, 0x05040005));  // 257
  // The dictionary's length check, after the whole transfer.
  r.ask_bytes({0x21, 0x60, 0x60, 0x00, 5});
  EXPECT_EQ(r.ask_bytes({0x05, 1, 2, 3, 4, 5}), abort_bytes(0x6060, 0, sdo_abort::kTypeLength));
}

TEST(SdoServer, ToggleErrorsAreAborted) {
  Rig r;
  r.ask_bytes({0x21, 0x00, 0x20, 0x00, 20});
  EXPECT_EQ(r.ask_bytes({0x10, 1, 2, 3, 4, 5, 6, 7}), abort_bytes(0x2000, 0, 0x05030000));  // t = 1 first
  EXPECT_FALSE(r.server.busy());
  r.ask_bytes({0x21, 0x00, 0x20, 0x00, 20});
  r.ask_bytes({0x00, 1, 2, 3, 4, 5, 6, 7});
  EXPECT_EQ(r.ask_bytes({0x00, 1, 2, 3, 4, 5, 6, 7}), abort_bytes(0x2000, 0, 0x05030000));  // t repeated
  // Upload side.
  r.ask_bytes({0x40, 0x08, 0x10, 0x00});
  EXPECT_EQ(r.ask_bytes({0x70}), abort_bytes(0x1008, 0, 0x05030000));
  EXPECT_EQ(r.ask_bytes({0x60}), abort_bytes(0, 0, sdo_abort::kCommandSpecifier));  // dropped
  EXPECT_EQ(r.od.writes, 0);
}

TEST(SdoServer, UnknownSpecifierAndBlockRequestsAreAborted) {
  Rig r;
  // Block upload (ccs 5) and block download (ccs 6): not supported, command specifier abort
  // naming the object of the request.
  EXPECT_EQ(r.ask_bytes({0xA4, 0x08, 0x10, 0x00, 0x7F, 0x15}), abort_bytes(0x1008, 0, 0x05040001));
  EXPECT_EQ(r.ask_bytes({0xC6, 0x00, 0x20, 0x00, 40}), abort_bytes(0x2000, 0, 0x05040001));
  EXPECT_EQ(r.ask_bytes({0xE0, 0x00, 0x20, 0x00}), abort_bytes(0x2000, 0, 0x05040001));  // ccs 7
  // A segment of the wrong kind for the open transfer ends it.
  r.ask_bytes({0x40, 0x08, 0x10, 0x00});
  EXPECT_EQ(r.ask_bytes({0x00, 1, 2, 3, 4, 5, 6, 7}), abort_bytes(0x1008, 0, 0x05040001));
  EXPECT_FALSE(r.server.busy());
  // A block request in mid-transfer drops the transfer too.
  r.ask_bytes({0x21, 0x00, 0x20, 0x00, 20});
  EXPECT_EQ(r.ask_bytes({0xC2, 0x00, 0x20, 0x00, 20}), abort_bytes(0x2000, 0, 0x05040001));
  EXPECT_FALSE(r.server.busy());
  EXPECT_EQ(r.server.aborts_sent(), 5U);
}

TEST(SdoServer, ClientAbortDropsTheTransfer) {
  Rig r;
  r.ask_bytes({0x40, 0x08, 0x10, 0x00});
  r.ask_bytes({0x60});
  Frame resp;
  resp.id = 0x123;
  EXPECT_FALSE(r.server.on_request(req(abort_bytes(0x1008, 0, sdo_abort::kGeneral)), r.od, 0, resp));
  EXPECT_EQ(resp.id, 0x123U);  // no answer to an abort
  EXPECT_FALSE(r.server.busy());
  EXPECT_EQ(r.server.counters().client_aborts, 1U);
  EXPECT_EQ(r.ask_bytes({0x70}), abort_bytes(0, 0, sdo_abort::kCommandSpecifier));
  // Mid download: nothing is written.
  r.ask_bytes({0x21, 0x00, 0x20, 0x00, 20});
  r.ask_bytes({0x00, 1, 2, 3, 4, 5, 6, 7});
  EXPECT_FALSE(r.server.on_request(req(abort_bytes(0x2000, 0, sdo_abort::kGeneral)), r.od, 0, resp));
  EXPECT_EQ(r.od.writes, 0);
}

TEST(SdoServer, NewInitiateStartsAfresh) {
  Rig r;
  r.ask_bytes({0x21, 0x00, 0x20, 0x00, 20});
  r.ask_bytes({0x00, 1, 2, 3, 4, 5, 6, 7});
  // An upload initiate in the middle: answered, the download is gone.
  EXPECT_EQ(r.ask_bytes({0x40, 0x0A, 0x10, 0x00}), (B{0x41, 0x0A, 0x10, 0x00, 9}));
  EXPECT_EQ(r.ask_bytes({0x10, 8, 9, 10, 11, 12, 13, 14}), abort_bytes(0x100A, 0, 0x05040001));
  // A download initiate in the middle of a download: starts at toggle 0 again.
  r.ask_bytes({0x21, 0x00, 0x20, 0x00, 20});
  r.ask_bytes({0x00, 1, 2, 3, 4, 5, 6, 7});
  r.ask_bytes({0x21, 0x00, 0x20, 0x00, 8});
  EXPECT_EQ(r.ask_bytes({0x00, 1, 2, 3, 4, 5, 6, 7}), (B{0x20}));
  EXPECT_EQ(r.ask_bytes({0x1D, 8}), (B{0x30}));
  EXPECT_EQ(r.od.bytes(0x2000, 0), (std::vector<std::uint8_t>{1, 2, 3, 4, 5, 6, 7, 8}));
  EXPECT_EQ(r.od.writes, 1);
}

TEST(SdoServer, MalformedFramesGetNoAnswer) {
  Rig r;
  r.ask_bytes({0x40, 0x08, 0x10, 0x00});  // a transfer open
  Frame resp;
  Frame f = req({0x60});
  for (int len : {0, 1, 7}) {
    f.len = static_cast<std::uint8_t>(len);
    EXPECT_FALSE(r.server.on_request(f, r.od, 0, resp));
  }
  f.len = 8;
  f.flags = frame_flags::kFd;
  EXPECT_FALSE(r.server.on_request(f, r.od, 0, resp));
  f.len = 12;
  EXPECT_FALSE(r.server.on_request(f, r.od, 0, resp));
  EXPECT_EQ(r.server.malformed(), 5U);
  // Not SDO requests of this node at all: not looked at, not counted.
  Frame other = raw(0x606, {0x40, 0x08, 0x10});
  EXPECT_FALSE(r.server.on_request(other, r.od, 0, resp));
  other = raw(kResp, {0x40, 0x08, 0x10});
  EXPECT_FALSE(r.server.on_request(other, r.od, 0, resp));
  other = req({0x40});
  other.flags = frame_flags::kRtr;
  EXPECT_FALSE(r.server.on_request(other, r.od, 0, resp));
  EXPECT_EQ(r.server.malformed(), 5U);
  EXPECT_EQ(r.server.requests(), 1U);
  // The open transfer is still there.
  EXPECT_TRUE(r.server.busy());
  EXPECT_EQ(r.ask_bytes({0x60})[0], 0x00);
}

TEST(SdoServer, UploadUpToTheBufferAndNoMore) {
  Rig r;
  EXPECT_EQ(r.ask_bytes({0x40, 0x01, 0x20, 0x00}), abort_bytes(0x2001, 0, 0x05040005));  // 300 bytes
  EXPECT_FALSE(r.server.busy());
  EXPECT_EQ(r.ask_bytes({0x40, 0x03, 0x20, 0x00}), (B{0x41, 0x03, 0x20, 0x00, 0x00, 0x01}));  // 256 bytes
  std::size_t got = 0;
  bool t = false;
  for (int guard = 0; guard < 50 && r.server.busy(); ++guard) {
    const B b = r.ask_bytes({static_cast<std::uint8_t>(t ? 0x70 : 0x60)});
    EXPECT_EQ(b[0] & 0x10, t ? 0x10 : 0);
    got += 7 - ((b[0] >> 1) & 7);
    t = !t;
  }
  EXPECT_EQ(got, kSdoMaxData);
  // An empty object: segmented, size 0, one segment with n = 7 and c = 1.
  EXPECT_EQ(r.ask_bytes({0x40, 0x02, 0x20, 0x00}), (B{0x41, 0x02, 0x20, 0x00, 0}));
  EXPECT_EQ(r.ask_bytes({0x60}), (B{0x0F}));
  EXPECT_FALSE(r.server.busy());
}

TEST(SdoServer, DictionaryAbortsAreForwarded) {
  Rig r;
  EXPECT_EQ(r.ask_bytes({0x40, 0x22, 0x22, 0x00}), abort_bytes(0x2222, 0, sdo_abort::kNoObject));
  EXPECT_EQ(r.ask_bytes({0x40, 0x08, 0x10, 0x05}), abort_bytes(0x1008, 5, sdo_abort::kNoSubindex));
  EXPECT_EQ(r.ask_bytes({0x2F, 0x08, 0x10, 0x00, 1}), abort_bytes(0x1008, 0, sdo_abort::kReadOnly));
  // Segmented to a read-only object: acknowledged until complete, then the dictionary says no.
  EXPECT_EQ(r.ask_bytes({0x21, 0x08, 0x10, 0x00, 8}), (B{0x60, 0x08, 0x10, 0x00}));
  r.ask_bytes({0x00, 1, 2, 3, 4, 5, 6, 7});
  EXPECT_EQ(r.ask_bytes({0x1D, 8}), abort_bytes(0x1008, 0, sdo_abort::kReadOnly));
  EXPECT_EQ(r.od.bytes(0x1008, 0).size(), 19U);
}

TEST(SdoServer, TimeoutDropsAnUnfinishedTransfer) {
  Rig r;
  Frame f;
  EXPECT_FALSE(r.server.poll(1'000'000, f));  // nothing open
  r.now = 100;
  r.ask_bytes({0x40, 0x08, 0x10, 0x00});
  r.now = 900;
  r.ask_bytes({0x60});  // each request restarts it
  EXPECT_FALSE(r.server.poll(1900, f));
  ASSERT_TRUE(r.server.poll(1901, f));
  EXPECT_EQ(f.id, kResp);
  EXPECT_EQ(bytes_of(f), abort_bytes(0x1008, 0, 0x05040000));
  EXPECT_FALSE(r.server.busy());
  EXPECT_FALSE(r.server.poll(5000, f));  // once
  EXPECT_EQ(r.server.counters().timeouts, 1U);
  EXPECT_EQ(r.server.aborts_sent(), 1U);
}

// ---- Client against server, frames only ----

// Runs the transfer the client started (first = its initiate) to its end; returns the number
// of request/response exchanges. Bounded.
int pump(SdoClient& c, SdoServer& s, SdoObjectAccess& od, Frame first, std::int64_t now = 0) {
  Frame request = first;
  int exchanges = 0;
  while (exchanges < 100) {
    Frame response;
    const bool answered = s.on_request(request, od, now, response);
    ++exchanges;
    if (!answered) break;  // an abort from the client
    EXPECT_TRUE(c.on_frame(response, now));
    if (!c.take_frame(request)) break;
  }
  return exchanges;
}

int expected_exchanges(std::size_t n) {
  return n >= 1 && n <= 4 ? 1 : 1 + (n == 0 ? 1 : static_cast<int>((n + 6) / 7));
}

TEST(SdoClientServer, RoundTripOfEveryLength) {
  std::vector<std::size_t> lengths;
  for (std::size_t n = 0; n <= 100; ++n) lengths.push_back(n);  // 4, 5, 7, 8, 14 among them
  lengths.push_back(kSdoMaxData - 1);
  lengths.push_back(kSdoMaxData);
  FakeDictionary od;
  SdoServer server(kNode);
  for (std::size_t n : lengths) {
    SCOPED_TRACE(n);
    const std::vector<std::uint8_t> obj = pattern(n, static_cast<unsigned>(n));
    SdoClient c(kNode, 1000);
    Frame f;
    ASSERT_TRUE(c.download_bytes(0x2000, 0, obj, 0, f));
    EXPECT_EQ(pump(c, server, od, f), expected_exchanges(n));
    ASSERT_EQ(c.status(), SdoStatus::done) << sdo_abort_name(c.abort_code());
    EXPECT_EQ(od.bytes(0x2000, 0), obj);  // what the dictionary got
    ASSERT_TRUE(c.upload(0x2000, 0, 0, f));
    EXPECT_EQ(pump(c, server, od, f), expected_exchanges(n));
    ASSERT_EQ(c.status(), SdoStatus::done) << sdo_abort_name(c.abort_code());
    EXPECT_EQ(std::vector<std::uint8_t>(c.data().begin(), c.data().end()), obj);  // what was read back
    EXPECT_EQ(c.segmented(), !(n >= 1 && n <= 4));
    EXPECT_FALSE(server.busy());
  }
  EXPECT_EQ(server.aborts_sent(), 0U);
}

TEST(SdoClientServer, StringsAndExpeditedValues) {
  FakeDictionary od;
  SdoServer server(kNode);
  SdoClient c(kNode, 1000);
  Frame f;
  ASSERT_TRUE(c.upload(0x1008, 0, 0, f));
  pump(c, server, od, f);
  ASSERT_EQ(c.status(), SdoStatus::done);
  EXPECT_EQ(std::string(c.data().begin(), c.data().end()), "pkmd emulated drive");
  ASSERT_TRUE(c.upload(0x100A, 0, 0, f));
  pump(c, server, od, f);
  EXPECT_EQ(std::string(c.data().begin(), c.data().end()), "1.4.2-rc1");
  // The expedited API through the same server.
  ASSERT_TRUE(c.download(0x6060, 0, 0xFA, 1, 0, f));
  pump(c, server, od, f);
  ASSERT_EQ(c.status(), SdoStatus::done);
  ASSERT_TRUE(c.upload(0x6060, 0, 0, f));
  pump(c, server, od, f);
  EXPECT_EQ(c.value(), 0xFAU);
  EXPECT_EQ(c.size(), 1);
  // Aborts come through with their code.
  ASSERT_TRUE(c.upload(0x2001, 0, 0, f));
  pump(c, server, od, f);
  EXPECT_EQ(c.status(), SdoStatus::aborted);
  EXPECT_EQ(c.abort_code(), sdo_abort::kOutOfMemory);
  ASSERT_TRUE(c.download_bytes(0x1008, 0, pattern(12, 1), 0, f));
  pump(c, server, od, f);
  EXPECT_EQ(c.status(), SdoStatus::aborted);
  EXPECT_EQ(c.abort_code(), sdo_abort::kReadOnly);
}

TEST(SdoClientServer, ClientAbortInTheMiddle) {
  FakeDictionary od;
  SdoServer server(kNode);
  SdoClient c(kNode, 1000);
  Frame f, response;
  ASSERT_TRUE(c.download_bytes(0x2000, 0, pattern(50, 2), 0, f));
  ASSERT_TRUE(server.on_request(f, od, 0, response));
  c.on_frame(response, 0);
  ASSERT_TRUE(c.take_frame(f));
  ASSERT_TRUE(server.on_request(f, od, 0, response));  // one segment in
  EXPECT_TRUE(server.busy());
  ASSERT_TRUE(c.cancel(sdo_abort::kGeneral, f));
  EXPECT_FALSE(server.on_request(f, od, 0, response));
  EXPECT_FALSE(server.busy());
  EXPECT_EQ(od.writes, 0);
  c.on_frame(response, 0);  // the server's late ack: stray
  EXPECT_EQ(c.unexpected(), 1U);
  // Both sides are free for the next transfer.
  ASSERT_TRUE(c.download_bytes(0x2000, 0, pattern(9, 3), 0, f));
  pump(c, server, od, f);
  EXPECT_EQ(c.status(), SdoStatus::done);
  EXPECT_EQ(od.bytes(0x2000, 0), pattern(9, 3));
}

TEST(SdoClientServer, ProtocolErrorsOfTheClientReachTheServer) {
  // The server's segment is tampered with (wrong toggle); the client's abort drops the
  // server's transfer.
  FakeDictionary od;
  SdoServer server(kNode);
  SdoClient c(kNode, 1000);
  Frame f, response;
  ASSERT_TRUE(c.upload(0x1008, 0, 0, f));
  ASSERT_TRUE(server.on_request(f, od, 0, response));
  c.on_frame(response, 0);
  ASSERT_TRUE(c.take_frame(f));
  ASSERT_TRUE(server.on_request(f, od, 0, response));
  response.data[0] ^= 0x10;
  c.on_frame(response, 0);
  EXPECT_EQ(c.status(), SdoStatus::protocol);
  EXPECT_EQ(c.abort_code(), sdo_abort::kToggleBit);
  ASSERT_TRUE(c.take_frame(f));
  EXPECT_TRUE(server.busy());
  EXPECT_FALSE(server.on_request(f, od, 0, response));
  EXPECT_FALSE(server.busy());
}

TEST(SdoClientServer, PerSegmentTimeoutAgainstASlowServer) {
  // Every exchange takes 800 of the 1000 allowed: a 100-byte transfer (16 exchanges, 12800)
  // completes; one that stalls for 1001 times out.
  FakeDictionary od;
  SdoServer server(kNode, 5000);
  SdoClient c(kNode, 1000);
  Frame f, response;
  ASSERT_TRUE(c.download_bytes(0x2000, 0, pattern(100, 5), 0, f));
  std::int64_t now = 0;
  for (int guard = 0; guard < 30 && c.busy(); ++guard) {
    ASSERT_TRUE(server.on_request(f, od, now, response));
    now += 800;
    ASSERT_FALSE(c.poll(now, f));
    c.on_frame(response, now);
    if (!c.take_frame(f)) break;
  }
  EXPECT_EQ(c.status(), SdoStatus::done);
  EXPECT_EQ(now, 16 * 800);
  ASSERT_TRUE(c.upload(0x2000, 0, now, f));
  ASSERT_TRUE(server.on_request(f, od, now, response));
  c.on_frame(response, now);
  ASSERT_TRUE(c.take_frame(f));  // the server never gets it
  EXPECT_FALSE(c.poll(now + 1000, f));
  ASSERT_TRUE(c.poll(now + 1001, f));
  EXPECT_EQ(c.status(), SdoStatus::timeout);
  EXPECT_FALSE(server.on_request(f, od, now + 1001, response));  // the client's abort
  EXPECT_FALSE(server.busy());
}

// Seeded sweep: random frames (mostly well-formed requests with real specifiers, the
// dictionary's objects and random toggles/sizes) into the server. It answers every
// well-formed request except a client abort with exactly one response (data, ack or abort),
// never answers anything else, counts what it saw, and a proper transfer run between the
// noise always works (a new initiate starts afresh).
TEST(SdoServer, RandomFramesAreAnsweredOrCounted) {
  std::mt19937 rng(0x5D05E7u);
  auto rnd = [&rng](std::uint32_t n) { return static_cast<std::uint32_t>(rng() % n); };
  FakeDictionary od;
  SdoServer server(kNode, 1000);
  const std::uint16_t indices[] = {0x1008, 0x100A, 0x2000, 0x6060, 0x2001, 0x2002, 0x2003, 0x1234};
  std::uint32_t requests = 0, malformed = 0;
  std::int64_t now = 0;
  for (int i = 0; i < 20000; ++i) {
    Frame f;
    const unsigned pick = rnd(20);
    f.id = pick < 18 ? kReq : (pick == 18 ? kResp : (rnd(0x800)));
    f.len = rnd(8) == 0 ? static_cast<std::uint8_t>(rnd(9)) : 8;
    if (rnd(32) == 0) f.flags = static_cast<std::uint8_t>(1U << (rnd(6)));
    for (std::size_t k = 0; k < 8; ++k) f.data[k] = static_cast<std::uint8_t>(rng());
    if (rnd(4) != 0) {
      f.data[0] = static_cast<std::uint8_t>(((rnd(8)) << 5) | (f.data[0] & 0x1F));
      put_le(f, 1, 2, indices[rnd(8)]);
      f.data[3] = static_cast<std::uint8_t>(rnd(3) == 0 ? 1 : 0);
      if ((f.data[0] & 0xE1) == 0x21) put_le(f, 4, 4, rnd(300));  // a segmented initiate's size
    }
    now += static_cast<std::int64_t>(rnd(400));
    if (rnd(16) == 0) {  // now and then a pause past the server's timeout
      now += 1500;
      Frame abort;
      const bool was_open = server.busy();
      EXPECT_EQ(server.poll(now, abort), was_open);
      if (was_open) {
        EXPECT_EQ(abort.id, kResp);
        EXPECT_EQ(get_le(abort, 4, 4), sdo_abort::kTimeout);
      }
      EXPECT_FALSE(server.busy());
    }
    const bool ours = f.id == kReq && f.is_standard_data();
    const bool well_formed = ours && !f.fd() && f.len == 8;
    Frame response;
    response.id = 0;
    const bool answered = server.on_request(f, od, now, response);
    if (well_formed) {
      ++requests;
      EXPECT_EQ(answered, (f.data[0] & 0xE0) != 0x80) << i;
    } else {
      EXPECT_FALSE(answered) << i;
      malformed += ours ? 1U : 0U;
    }
    if (answered) {
      EXPECT_EQ(response.id, kResp);
      EXPECT_EQ(response.len, 8);
      EXPECT_FALSE(response.fd());
      const unsigned cs = response.data[0] >> 5;
      EXPECT_LE(cs, 4U) << i;  // segment, segment ack, initiate upload/download response, abort
      if (cs == 4) {
        EXPECT_STRNE(sdo_abort_name(get_le(response, 4, 4)), "unknown abort code");
      }
    }
    Frame abort;
    if (rnd(50) == 0) (void)server.poll(now, abort);
    if (i % 500 == 499) {  // a proper transfer through whatever state the noise left
      SdoClient c(kNode, 1000);
      const std::vector<std::uint8_t> obj = pattern(rnd(120), static_cast<unsigned>(i));
      Frame g;
      ASSERT_TRUE(c.download_bytes(0x2000, 1, obj, now, g));
      pump(c, server, od, g, now);
      ASSERT_EQ(c.status(), SdoStatus::done) << i;
      ASSERT_TRUE(c.upload(0x2000, 1, now, g));
      pump(c, server, od, g, now);
      ASSERT_EQ(c.status(), SdoStatus::done) << i;
      EXPECT_EQ(std::vector<std::uint8_t>(c.data().begin(), c.data().end()), obj);
      requests = server.requests();  // the clean transfer's requests count too
    }
  }
  EXPECT_EQ(server.requests(), requests);
  EXPECT_EQ(server.malformed(), malformed);
  EXPECT_GT(server.counters().uploads + server.counters().downloads, 100U);
  EXPECT_GT(server.aborts_sent(), 1000U);
  EXPECT_GT(server.counters().client_aborts, 100U);
  EXPECT_GT(server.counters().timeouts, 10U);
}

}  // namespace
}  // namespace pkmd::canopen
