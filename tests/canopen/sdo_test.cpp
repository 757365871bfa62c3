// SPDX-License-Identifier: Apache-2.0
#include "pkmd/canopen/sdo.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cstddef>
#include <random>
#include <span>
#include <string>
#include <vector>

namespace pkmd::canopen {
namespace {

TEST(Sdo, ExpeditedDownloadRequestBytes) {
  // CiA 301: 0x2F / 0x2B / 0x27 / 0x23 for 1..4 bytes with size indicated.
  const std::uint8_t cmd[5] = {0, 0x2F, 0x2B, 0x27, 0x23};
  for (std::uint8_t size = 1; size <= 4; ++size) {
    const Frame f = encode_sdo_request(3, {SdoService::download, 0x6060, 0, size, 0x0A0B0C0D});
    EXPECT_EQ(f.id, 0x603U);
    EXPECT_EQ(f.len, 8);
    EXPECT_EQ(f.data[0], cmd[size]);
    EXPECT_EQ(f.data[1], 0x60);
    EXPECT_EQ(f.data[2], 0x60);
    std::uint8_t node = 0;
    SdoRequest r;
    ASSERT_EQ(decode_sdo_request(f, node, r), DecodeResult::ok);
    EXPECT_EQ(node, 3);
    EXPECT_EQ(r.service, SdoService::download);
    EXPECT_EQ(r.size, size);
    EXPECT_EQ(r.value, size == 4 ? 0x0A0B0C0DU : (0x0A0B0C0DU & ((1U << (8 * size)) - 1)));
  }
}

TEST(Sdo, UploadRequestAndResponsesRoundTrip) {
  Frame f = encode_sdo_request(1, {SdoService::upload, 0x1018, 2, 0, 0});
  EXPECT_EQ(f.data[0], 0x40);
  std::uint8_t node = 0;
  SdoRequest r;
  ASSERT_EQ(decode_sdo_request(f, node, r), DecodeResult::ok);
  EXPECT_EQ(r.service, SdoService::upload);
  EXPECT_EQ(r.index, 0x1018);
  EXPECT_EQ(r.subindex, 2);

  for (std::uint8_t size = 0; size <= 4; ++size) {
    SdoResponse up{SdoResponseKind::upload_data, 0x1018, 2, size, 0x11223344, 0};
    f = encode_sdo_response(1, up);
    EXPECT_EQ(f.id, 0x581U);
    SdoResponse d;
    ASSERT_EQ(decode_sdo_response(f, node, d), DecodeResult::ok);
    EXPECT_EQ(d.kind, SdoResponseKind::upload_data);
    EXPECT_EQ(d.size, size);
    const std::uint32_t mask = size == 0 || size == 4 ? 0xFFFFFFFFU : (1U << (8 * size)) - 1;
    EXPECT_EQ(d.value, 0x11223344U & mask);
  }
  SdoResponse dd;
  f = encode_sdo_response(1, {SdoResponseKind::download_done, 0x6060, 0, 0, 0, 0});
  EXPECT_EQ(f.data[0], 0x60);
  ASSERT_EQ(decode_sdo_response(f, node, dd), DecodeResult::ok);
  EXPECT_EQ(dd.kind, SdoResponseKind::download_done);
  f = encode_sdo_response(1, {SdoResponseKind::abort, 0x6060, 0, 0, 0, sdo_abort::kInvalidValue});
  EXPECT_EQ(f.data[0], 0x80);
  ASSERT_EQ(decode_sdo_response(f, node, dd), DecodeResult::ok);
  EXPECT_EQ(dd.kind, SdoResponseKind::abort);
  EXPECT_EQ(dd.abort_code, sdo_abort::kInvalidValue);
  f = encode_sdo_response(1, {SdoResponseKind::segmented, 0x1008, 0, 0, 20, 0});
  ASSERT_EQ(decode_sdo_response(f, node, dd), DecodeResult::ok);
  EXPECT_EQ(dd.kind, SdoResponseKind::segmented);
}

TEST(Sdo, MalformedFramesAreRefused) {
  std::uint8_t node = 0;
  SdoResponse d;
  Frame f = encode_sdo_response(1, {SdoResponseKind::download_done, 0x6060, 0, 0, 0, 0});
  f.len = 7;
  EXPECT_EQ(decode_sdo_response(f, node, d), DecodeResult::wrong_length);
  f.len = 8;
  f.data[0] = 0xE0;  // command specifier 7: not defined
  EXPECT_EQ(decode_sdo_response(f, node, d), DecodeResult::bad_value);
  f.id = 0x601;
  EXPECT_EQ(decode_sdo_response(f, node, d), DecodeResult::wrong_id);
  SdoRequest r;
  bool aborted = false;
  f = encode_sdo_abort(0x601, 0x6060, 0, sdo_abort::kTimeout);
  EXPECT_EQ(decode_sdo_request(f, node, r, &aborted), DecodeResult::bad_value);
  EXPECT_TRUE(aborted);
}

TEST(Sdo, AbortCodesHaveNames) {
  EXPECT_STREQ(sdo_abort_name(0x06020000), "object does not exist in the object dictionary");
  EXPECT_STREQ(sdo_abort_name(0x05040000), "SDO protocol timed out");
  EXPECT_STREQ(sdo_abort_name(0x06090011), "sub-index does not exist");
  EXPECT_STREQ(sdo_abort_name(0x06010002), "attempt to write a read only object");
  EXPECT_STREQ(sdo_abort_name(0x08000022), "data cannot be transferred or stored because of the present device state");
  EXPECT_STREQ(sdo_abort_name(0x12345678), "unknown abort code");
}

TEST(SdoClient, UploadCompletes) {
  SdoClient c(4, 1000);
  Frame req;
  ASSERT_TRUE(c.upload(0x1018, 1, 0, req));
  EXPECT_EQ(req.id, 0x604U);
  EXPECT_TRUE(c.busy());
  EXPECT_FALSE(c.upload(0x1018, 2, 0, req));  // one transfer at a time
  EXPECT_FALSE(c.on_frame(encode_sdo_response(5, {SdoResponseKind::upload_data, 0x1018, 1, 4, 7, 0})));  // other node
  EXPECT_TRUE(c.on_frame(encode_sdo_response(4, {SdoResponseKind::upload_data, 0x1018, 1, 4, 0xCAFE, 0})));
  EXPECT_EQ(c.status(), SdoStatus::done);
  EXPECT_EQ(c.value(), 0xCAFEU);
  EXPECT_EQ(c.size(), 4);
}

TEST(SdoClient, AbortIsReportedWithItsCode) {
  SdoClient c(4, 1000);
  Frame req;
  ASSERT_TRUE(c.download(0x6060, 0, 10, 1, 0, req));
  EXPECT_EQ(req.data[0], 0x2F);
  c.on_frame(encode_sdo_response(4, {SdoResponseKind::abort, 0x6060, 0, 0, 0, sdo_abort::kInvalidValue}));
  EXPECT_EQ(c.status(), SdoStatus::aborted);
  EXPECT_EQ(c.abort_code(), sdo_abort::kInvalidValue);
  EXPECT_STREQ(sdo_abort_name(c.abort_code()), "invalid value for parameter");
}

TEST(SdoClient, TimeoutSendsAbortOnce) {
  SdoClient c(4, 1000);
  Frame req, abort;
  ASSERT_TRUE(c.upload(0x6061, 0, 100, req));
  EXPECT_FALSE(c.poll(1100, abort));  // exactly at the limit: still waiting
  ASSERT_TRUE(c.poll(1101, abort));
  EXPECT_EQ(c.status(), SdoStatus::timeout);
  EXPECT_EQ(abort.id, 0x604U);
  EXPECT_EQ(abort.data[0], 0x80);
  EXPECT_EQ(get_le(abort, 4, 4), sdo_abort::kTimeout);
  EXPECT_FALSE(c.poll(2000, abort));
  // A late answer changes nothing.
  c.on_frame(encode_sdo_response(4, {SdoResponseKind::upload_data, 0x6061, 0, 1, 10, 0}));
  EXPECT_EQ(c.status(), SdoStatus::timeout);
  EXPECT_EQ(c.unexpected(), 1U);
}

TEST(SdoClient, MismatchedResponsesAreProtocolErrors) {
  SdoClient c(4, 1000);
  Frame req;
  ASSERT_TRUE(c.upload(0x6061, 0, 0, req));
  c.on_frame(encode_sdo_response(4, {SdoResponseKind::upload_data, 0x6060, 0, 1, 10, 0}));  // other object
  EXPECT_EQ(c.status(), SdoStatus::protocol);
  c.reset();
  ASSERT_TRUE(c.upload(0x6061, 0, 0, req));
  c.on_frame(encode_sdo_response(4, {SdoResponseKind::download_done, 0x6061, 0, 0, 0, 0}));  // wrong service
  EXPECT_EQ(c.status(), SdoStatus::protocol);
  c.reset();
  ASSERT_TRUE(c.upload(0x1008, 0, 0, req));
  // A segmented upload offered: once a protocol error, now followed (segment request out).
  c.on_frame(encode_sdo_response(4, {SdoResponseKind::segmented, 0x1008, 0, 0, 20, 0}));
  EXPECT_EQ(c.status(), SdoStatus::pending);
  Frame next;
  ASSERT_TRUE(c.take_frame(next));
  EXPECT_EQ(next.data[0], 0x60);
  Frame bad = encode_sdo_response(4, {SdoResponseKind::download_done, 0x1008, 0, 0, 0, 0});
  bad.len = 3;
  c.on_frame(bad);  // malformed: counted, ignored (the timeout deals with a silent server)
  EXPECT_EQ(c.status(), SdoStatus::pending);
  EXPECT_EQ(c.unexpected(), 2U);  // the answer about another object, and this one
}

// ---- Segmented transfer, client side, against server frames written byte by byte from
// CiA 301 §7.2.4.3 (not with the codec under test): byte 0 of a segment is 000 t nnn c.

constexpr std::uint8_t kNode = 4;
constexpr std::uint32_t kReq = 0x604;
constexpr std::uint32_t kResp = 0x584;

Frame raw(std::uint32_t id, std::array<std::uint8_t, 8> b) {
  Frame f = make_frame(id, {});
  f.len = 8;
  for (std::size_t i = 0; i < 8; ++i) f.data[i] = b[i];
  return f;
}
Frame initiate_upload_response(std::uint16_t index, std::uint8_t sub, std::uint32_t size) {  // e = 0, s = 1
  return raw(kResp, {0x41, static_cast<std::uint8_t>(index), static_cast<std::uint8_t>(index >> 8), sub,
                     static_cast<std::uint8_t>(size), static_cast<std::uint8_t>(size >> 8),
                     static_cast<std::uint8_t>(size >> 16), static_cast<std::uint8_t>(size >> 24)});
}
Frame initiate_download_response(std::uint16_t index, std::uint8_t sub) {
  return raw(kResp, {0x60, static_cast<std::uint8_t>(index), static_cast<std::uint8_t>(index >> 8), sub, 0, 0, 0, 0});
}
Frame upload_segment(bool t, const std::uint8_t* d, std::size_t n, bool c) {
  std::array<std::uint8_t, 8> b{};
  b[0] = static_cast<std::uint8_t>((t ? 0x10 : 0) | ((7 - n) << 1) | (c ? 1 : 0));
  for (std::size_t i = 0; i < n; ++i) b[1 + i] = d[i];
  return raw(kResp, b);
}
Frame download_segment_response(bool t) { return raw(kResp, {static_cast<std::uint8_t>(t ? 0x30 : 0x20)}); }

std::vector<std::uint8_t> pattern(std::size_t n, unsigned seed) {
  std::vector<std::uint8_t> v(n);
  for (std::size_t i = 0; i < n; ++i) v[i] = static_cast<std::uint8_t>(seed * 31 + i * 7 + 1);
  return v;
}

void expect_abort(const Frame& f, std::uint16_t index, std::uint8_t sub, std::uint32_t code) {
  EXPECT_EQ(f.id, kReq);
  EXPECT_EQ(f.len, 8);
  EXPECT_EQ(f.data[0], 0x80);
  EXPECT_EQ(get_le(f, 1, 2), index);
  EXPECT_EQ(f.data[3], sub);
  EXPECT_EQ(get_le(f, 4, 4), code) << sdo_abort_name(get_le(f, 4, 4));
}

// An upload of `n` bytes the server offers segmented; the client is left in segment phase.
void start_segmented_upload(SdoClient& c, std::uint16_t index, std::uint8_t sub, std::uint32_t size) {
  Frame req;
  ASSERT_TRUE(c.upload(index, sub, 0, req));
  ASSERT_TRUE(c.on_frame(initiate_upload_response(index, sub, size), 0));
  ASSERT_EQ(c.status(), SdoStatus::pending);
  ASSERT_TRUE(c.take_frame(req));
  ASSERT_EQ(req.data[0], 0x60);
}

TEST(SdoCodec, SegmentFramesAsCiA301LaysThemOut) {
  const std::uint8_t d[7] = {1, 2, 3, 4, 5, 6, 7};
  Frame f = encode_sdo_segment(0x604, false, std::span<const std::uint8_t>(d, 7), false);
  EXPECT_EQ(f.id, 0x604U);
  EXPECT_EQ(f.len, 8);
  EXPECT_EQ(f.data[0], 0x00);
  EXPECT_EQ(f.data[7], 7);
  f = encode_sdo_segment(0x584, true, std::span<const std::uint8_t>(d, 3), true);
  EXPECT_EQ(f.data[0], 0x19);  // t = 1, n = 4, c = 1
  EXPECT_EQ(f.data[4], 0);     // unused bytes zero
  EXPECT_EQ(sdo_command::segment_length(f.data[0]), 3);
  f = encode_sdo_segment(0x584, false, {}, true);
  EXPECT_EQ(f.data[0], 0x0F);  // n = 7, c = 1: an empty last segment
  f = encode_sdo_download_initiate(4, 0x1008, 0, 300);
  EXPECT_EQ(f.data[0], 0x21);
  EXPECT_EQ(get_le(f, 4, 4), 300U);
  EXPECT_EQ(encode_sdo_upload_segment_request(4, true).data[0], 0x70);
  EXPECT_EQ(encode_sdo_download_segment_response(4, true).data[0], 0x30);
  EXPECT_EQ(encode_sdo_download_segment_response(4, true).id, 0x584U);
  // The expedited codec stays as it was: a segmented initiate is not its business.
  std::uint8_t node = 0;
  SdoRequest r;
  EXPECT_EQ(decode_sdo_request(encode_sdo_download_initiate(4, 0x1008, 0, 10), node, r), DecodeResult::bad_value);
}

TEST(SdoClient, SegmentedUploadOfADeviceName) {
  SdoClient c(kNode, 1000);
  Frame req;
  ASSERT_TRUE(c.upload(0x1008, 0, 0, req));
  EXPECT_EQ(req.data[0], 0x40);
  const std::string name = "PKM drive A1";  // 12 bytes: 7 + 5
  ASSERT_TRUE(c.on_frame(initiate_upload_response(0x1008, 0, 12), 10));
  EXPECT_TRUE(c.busy());
  EXPECT_TRUE(c.segmented());
  ASSERT_TRUE(c.take_frame(req));
  EXPECT_EQ(req.id, kReq);
  EXPECT_EQ(req.len, 8);
  EXPECT_EQ(req.data[0], 0x60);  // upload segment request, t = 0
  for (std::size_t i = 1; i < 8; ++i) EXPECT_EQ(req.data[i], 0);
  EXPECT_FALSE(c.take_frame(req));  // once
  const auto* p = reinterpret_cast<const std::uint8_t*>(name.data());
  ASSERT_TRUE(c.on_frame(upload_segment(false, p, 7, false), 20));
  ASSERT_TRUE(c.take_frame(req));
  EXPECT_EQ(req.data[0], 0x70);  // t = 1
  ASSERT_TRUE(c.on_frame(upload_segment(true, p + 7, 5, true), 30));
  EXPECT_EQ(c.status(), SdoStatus::done);
  EXPECT_FALSE(c.take_frame(req));  // nothing more to send
  const std::span<const std::uint8_t> got = c.data();
  EXPECT_EQ(std::string(got.begin(), got.end()), name);
  EXPECT_EQ(c.size(), 4);  // value() holds the first four bytes
  EXPECT_EQ(c.value(), 0x204D4B50U);
}

TEST(SdoClient, ExpeditedUploadFillsData) {
  SdoClient c(kNode, 1000);
  Frame req;
  ASSERT_TRUE(c.upload(0x6061, 0, 0, req));
  EXPECT_TRUE(c.data().empty());  // nothing until done
  c.on_frame(encode_sdo_response(kNode, {SdoResponseKind::upload_data, 0x6061, 0, 3, 0x00ABCDEF, 0}));
  ASSERT_EQ(c.status(), SdoStatus::done);
  ASSERT_EQ(c.data().size(), 3U);
  EXPECT_EQ(c.data()[0], 0xEF);
  EXPECT_EQ(c.data()[2], 0xAB);
  EXPECT_FALSE(c.segmented());
}

TEST(SdoClient, SegmentedUploadOfEveryLengthUpTo100) {
  for (std::size_t n = 0; n <= 100; ++n) {
    SCOPED_TRACE(n);
    const std::vector<std::uint8_t> obj = pattern(n, static_cast<unsigned>(n));
    SdoClient c(kNode, 1000);
    start_segmented_upload(c, 0x2000, 3, static_cast<std::uint32_t>(n));
    std::size_t off = 0;
    bool t = false;
    for (int guard = 0; guard < 20 && c.busy(); ++guard) {
      const std::size_t k = n - off < 7 ? n - off : 7;
      ASSERT_TRUE(c.on_frame(upload_segment(t, obj.data() + off, k, off + k == n), 0));
      off += k;
      t = !t;
      Frame req;
      if (c.busy()) {
        ASSERT_TRUE(c.take_frame(req));
        EXPECT_EQ(req.data[0], t ? 0x70 : 0x60);
      } else {
        EXPECT_FALSE(c.take_frame(req));
      }
    }
    ASSERT_EQ(c.status(), SdoStatus::done);
    EXPECT_EQ(std::vector<std::uint8_t>(c.data().begin(), c.data().end()), obj);
    EXPECT_EQ(c.size(), n < 4 ? n : 4);
  }
}

TEST(SdoClient, DownloadBytesOfEveryLengthUpTo100) {
  for (std::size_t n = 0; n <= 100; ++n) {
    SCOPED_TRACE(n);
    const std::vector<std::uint8_t> obj = pattern(n, 3);
    SdoClient c(kNode, 1000);
    Frame req;
    ASSERT_TRUE(c.download_bytes(0x2000, 3, obj, 0, req));
    EXPECT_EQ(req.id, kReq);
    EXPECT_EQ(get_le(req, 1, 2), 0x2000U);
    EXPECT_EQ(req.data[3], 3);
    if (n >= 1 && n <= 4) {  // expedited: 0x2F, 0x2B, 0x27, 0x23
      EXPECT_EQ(req.data[0], 0x23 | ((4 - n) << 2));
      for (std::size_t i = 0; i < n; ++i) EXPECT_EQ(req.data[4 + i], obj[i]);
      c.on_frame(initiate_download_response(0x2000, 3));
      EXPECT_EQ(c.status(), SdoStatus::done);
      EXPECT_FALSE(c.take_frame(req));
      continue;
    }
    EXPECT_EQ(req.data[0], 0x21);  // initiate, e = 0, s = 1
    EXPECT_EQ(get_le(req, 4, 4), n);
    c.on_frame(initiate_download_response(0x2000, 3));
    std::vector<std::uint8_t> sent;
    bool t = false;
    std::size_t segments = 0;
    for (int guard = 0; guard < 20 && c.busy(); ++guard) {
      ASSERT_TRUE(c.take_frame(req));
      ++segments;
      EXPECT_EQ(req.id, kReq);
      EXPECT_EQ(req.data[0] & 0xE0, 0x00);  // download segment
      EXPECT_EQ((req.data[0] & 0x10) != 0, t);
      const std::size_t k = 7 - ((req.data[0] >> 1) & 7);
      for (std::size_t i = 0; i < k; ++i) sent.push_back(req.data[1 + i]);
      for (std::size_t i = 1 + k; i < 8; ++i) EXPECT_EQ(req.data[i], 0);
      const bool last = (req.data[0] & 1) != 0;
      EXPECT_EQ(last, sent.size() == n);
      if (!last) {
        EXPECT_EQ(k, 7U);  // only the last segment is short
      }
      c.on_frame(download_segment_response(t));
      t = !t;
    }
    ASSERT_EQ(c.status(), SdoStatus::done);
    EXPECT_EQ(sent, obj);
    EXPECT_EQ(segments, n == 0 ? 1 : (n + 6) / 7);
    EXPECT_FALSE(c.take_frame(req));
    EXPECT_TRUE(c.data().empty());  // data() is for uploads
  }
}

TEST(SdoClient, DownloadBytesRefusesTooLongOrBusy) {
  SdoClient c(kNode, 1000);
  Frame req;
  req.id = 0x123;
  const std::vector<std::uint8_t> big(kSdoMaxData + 1, 1);
  EXPECT_FALSE(c.download_bytes(0x2000, 0, big, 0, req));
  EXPECT_EQ(req.id, 0x123U);  // untouched
  const std::vector<std::uint8_t> max(kSdoMaxData, 2);
  EXPECT_TRUE(c.download_bytes(0x2000, 0, max, 0, req));
  EXPECT_EQ(get_le(req, 4, 4), kSdoMaxData);
  EXPECT_FALSE(c.download_bytes(0x2000, 0, max, 0, req));  // one transfer at a time
  EXPECT_FALSE(c.upload(0x2000, 0, 0, req));
}

TEST(SdoClient, ToggleErrorAbortsAtOnce) {
  {  // upload: the server repeats toggle 0
    SdoClient c(kNode, 1000);
    start_segmented_upload(c, 0x100A, 0, 14);
    const std::uint8_t d[7] = {'1', '.', '2', '.', '3', '-', 'r'};
    c.on_frame(upload_segment(false, d, 7, false));
    Frame f;
    ASSERT_TRUE(c.take_frame(f));
    c.on_frame(upload_segment(false, d, 7, true));
    EXPECT_EQ(c.status(), SdoStatus::protocol);
    EXPECT_EQ(c.abort_code(), sdo_abort::kToggleBit);
    ASSERT_TRUE(c.take_frame(f));
    expect_abort(f, 0x100A, 0, 0x05030000);
    EXPECT_FALSE(c.take_frame(f));
  }
  {  // download: the server acknowledges with the wrong toggle
    SdoClient c(kNode, 1000);
    Frame f;
    const std::vector<std::uint8_t> obj = pattern(20, 1);
    ASSERT_TRUE(c.download_bytes(0x2000, 1, obj, 0, f));
    c.on_frame(initiate_download_response(0x2000, 1));
    ASSERT_TRUE(c.take_frame(f));  // segment 1, t = 0
    c.on_frame(download_segment_response(true));
    EXPECT_EQ(c.status(), SdoStatus::protocol);
    ASSERT_TRUE(c.take_frame(f));
    expect_abort(f, 0x2000, 1, sdo_abort::kToggleBit);
  }
  {  // the first segment response must carry t = 0
    SdoClient c(kNode, 1000);
    start_segmented_upload(c, 0x100A, 0, 3);
    const std::uint8_t d[3] = {1, 2, 3};
    c.on_frame(upload_segment(true, d, 3, true));
    EXPECT_EQ(c.abort_code(), sdo_abort::kToggleBit);
  }
}

TEST(SdoClient, ResponseForAnotherObjectAbortsAtOnce) {
  for (const SdoService service : {SdoService::upload, SdoService::download}) {
    SdoClient c(kNode, 1000);
    Frame f;
    if (service == SdoService::upload) {
      ASSERT_TRUE(c.upload(0x1008, 0, 0, f));
      c.on_frame(initiate_upload_response(0x1009, 0, 20));  // another index
    } else {
      ASSERT_TRUE(c.download(0x6060, 0, 10, 1, 0, f));
      c.on_frame(initiate_download_response(0x6060, 1));  // another sub-index
    }
    EXPECT_EQ(c.status(), SdoStatus::protocol);
    EXPECT_EQ(c.abort_code(), sdo_abort::kParameterIncompatible);
    EXPECT_EQ(c.unexpected(), 1U);
    ASSERT_TRUE(c.take_frame(f));  // at once, not at the timeout
    expect_abort(f, service == SdoService::upload ? 0x1008 : 0x6060, 0, 0x06040043);
    Frame none;
    EXPECT_FALSE(c.poll(5000, none));  // no second abort from the timeout
  }
  // A server abort naming another object is not this transfer's abort either.
  SdoClient c(kNode, 1000);
  Frame f;
  ASSERT_TRUE(c.upload(0x1008, 0, 0, f));
  c.on_frame(encode_sdo_abort(kResp, 0x1009, 0, sdo_abort::kNoObject));
  EXPECT_EQ(c.status(), SdoStatus::protocol);
  ASSERT_TRUE(c.take_frame(f));
  expect_abort(f, 0x1008, 0, sdo_abort::kParameterIncompatible);
}

TEST(SdoClient, UnexpectedSpecifierAbortsAtOnce) {
  struct Case {
    Frame response;
    bool segment_phase;  // answered while segments are expected (else at the initiate)
  };
  const Case cases[] = {
      {raw(kResp, {0xE0, 0x08, 0x10, 0}), false},        // specifier 7: undefined
      {raw(kResp, {0xC4, 0x08, 0x10, 0, 0x7F}), false},  // block upload response: not supported
      {raw(kResp, {0xA4, 0x08, 0x10, 0, 0x7F}), false},  // block download response
      {raw(kResp, {0x00, 'x'}), false},                  // a segment before any initiate response
      {initiate_download_response(0x1008, 0), false},    // the other service
      {download_segment_response(false), true},          // download ack in an upload
      {initiate_upload_response(0x1008, 0, 10), true},   // initiate again in mid-transfer
  };
  for (const Case& k : cases) {
    SCOPED_TRACE(static_cast<int>(k.response.data[0]));
    SdoClient c(kNode, 1000);
    Frame f;
    if (k.segment_phase) {
      start_segmented_upload(c, 0x1008, 0, 20);
    } else {
      ASSERT_TRUE(c.upload(0x1008, 0, 0, f));
    }
    EXPECT_TRUE(c.on_frame(k.response));
    EXPECT_EQ(c.status(), SdoStatus::protocol);
    EXPECT_EQ(c.abort_code(), sdo_abort::kCommandSpecifier);
    ASSERT_TRUE(c.take_frame(f));
    expect_abort(f, 0x1008, 0, 0x05040001);
  }
}

TEST(SdoClient, SegmentsLongerOrShorterThanAnnouncedAbort) {
  const std::uint8_t d[7] = {1, 2, 3, 4, 5, 6, 7};
  {  // 5 announced, 7 sent
    SdoClient c(kNode, 1000);
    start_segmented_upload(c, 0x1008, 0, 5);
    c.on_frame(upload_segment(false, d, 7, true));
    EXPECT_EQ(c.status(), SdoStatus::protocol);
    Frame f;
    ASSERT_TRUE(c.take_frame(f));
    expect_abort(f, 0x1008, 0, 0x06070010);
  }
  {  // 9 announced, 7 + 1 sent with c = 1
    SdoClient c(kNode, 1000);
    start_segmented_upload(c, 0x1008, 0, 9);
    Frame f;
    c.on_frame(upload_segment(false, d, 7, false));
    ASSERT_TRUE(c.take_frame(f));
    c.on_frame(upload_segment(true, d, 1, true));
    EXPECT_EQ(c.abort_code(), sdo_abort::kTypeLength);
    ASSERT_TRUE(c.take_frame(f));
    expect_abort(f, 0x1008, 0, 0x06070010);
  }
}

TEST(SdoClient, UploadLargerThanTheBufferAborts) {
  {  // announced
    SdoClient c(kNode, 1000);
    Frame f;
    ASSERT_TRUE(c.upload(0x1008, 0, 0, f));
    c.on_frame(initiate_upload_response(0x1008, 0, kSdoMaxData + 1));
    EXPECT_EQ(c.status(), SdoStatus::protocol);
    EXPECT_EQ(c.abort_code(), sdo_abort::kOutOfMemory);
    EXPECT_STREQ(sdo_abort_name(c.abort_code()), "out of memory");
    ASSERT_TRUE(c.take_frame(f));
    expect_abort(f, 0x1008, 0, 0x05040005);
  }
  {  // size not indicated (e = 0, s = 0): found out while receiving
    SdoClient c(kNode, 1000);
    Frame f;
    ASSERT_TRUE(c.upload(0x1008, 0, 0, f));
    c.on_frame(raw(kResp, {0x40, 0x08, 0x10, 0}));
    ASSERT_TRUE(c.take_frame(f));
    const std::uint8_t d[7] = {'a', 'b', 'c', 'd', 'e', 'f', 'g'};
    bool t = false;
    int segments = 0;
    while (c.busy() && segments < 100) {
      c.on_frame(upload_segment(t, d, 7, false));
      ++segments;
      t = !t;
      ASSERT_TRUE(c.take_frame(f));
    }
    EXPECT_EQ(segments, static_cast<int>(kSdoMaxData / 7) + 1);  // 36 x 7 = 252 fit, the 37th does not
    EXPECT_EQ(c.abort_code(), sdo_abort::kOutOfMemory);
    expect_abort(f, 0x1008, 0, 0x05040005);
  }
  {  // exactly kSdoMaxData fits
    SdoClient c(kNode, 1000);
    start_segmented_upload(c, 0x1008, 0, kSdoMaxData);
    const std::vector<std::uint8_t> obj = pattern(kSdoMaxData, 9);
    std::size_t off = 0;
    bool t = false;
    for (int guard = 0; guard < 50 && c.busy(); ++guard) {
      const std::size_t k = kSdoMaxData - off < 7 ? kSdoMaxData - off : 7;
      c.on_frame(upload_segment(t, obj.data() + off, k, off + k == kSdoMaxData));
      off += k;
      t = !t;
      Frame f;
      c.take_frame(f);
    }
    ASSERT_EQ(c.status(), SdoStatus::done);
    EXPECT_EQ(std::vector<std::uint8_t>(c.data().begin(), c.data().end()), obj);
  }
}

TEST(SdoClient, ServerAbortInTheMiddle) {
  SdoClient c(kNode, 1000);
  start_segmented_upload(c, 0x1008, 0, 30);
  const std::uint8_t d[7] = {};
  Frame f;
  c.on_frame(upload_segment(false, d, 7, false));
  ASSERT_TRUE(c.take_frame(f));
  c.on_frame(encode_sdo_abort(kResp, 0x1008, 0, sdo_abort::kDeviceState));
  EXPECT_EQ(c.status(), SdoStatus::aborted);
  EXPECT_EQ(c.abort_code(), sdo_abort::kDeviceState);
  EXPECT_FALSE(c.take_frame(f));  // never answer an abort
  EXPECT_TRUE(c.data().empty());
}

TEST(SdoClient, CancelInTheMiddle) {
  SdoClient c(kNode, 1000);
  start_segmented_upload(c, 0x1008, 0, 30);
  Frame f;
  ASSERT_TRUE(c.cancel(sdo_abort::kGeneral, f));
  expect_abort(f, 0x1008, 0, sdo_abort::kGeneral);
  EXPECT_EQ(c.status(), SdoStatus::idle);
  EXPECT_FALSE(c.cancel(sdo_abort::kGeneral, f));
  const std::uint8_t d[7] = {};
  c.on_frame(upload_segment(false, d, 7, false));  // late: stray
  EXPECT_EQ(c.unexpected(), 1U);
  EXPECT_FALSE(c.take_frame(f));
  EXPECT_TRUE(c.upload(0x1009, 0, 0, f));  // free for the next
}

TEST(SdoClient, TimeoutIsPerSegmentExchange) {
  {  // on_frame with a clock: each request restarts the timeout at that time
    SdoClient c(kNode, 1000);
    Frame f;
    ASSERT_TRUE(c.upload(0x1008, 0, 0, f));
    ASSERT_TRUE(c.on_frame(initiate_upload_response(0x1008, 0, 21), 900));
    ASSERT_TRUE(c.take_frame(f));
    EXPECT_FALSE(c.poll(1500, f));  // 1500 - 0 > 1000, but only 600 since the segment request
    const std::uint8_t d[7] = {};
    ASSERT_TRUE(c.on_frame(upload_segment(false, d, 7, false), 1800));
    ASSERT_TRUE(c.take_frame(f));
    EXPECT_FALSE(c.poll(2800, f));  // exactly at the limit
    ASSERT_TRUE(c.poll(2801, f));
    EXPECT_EQ(c.status(), SdoStatus::timeout);
    expect_abort(f, 0x1008, 0, 0x05040000);
    EXPECT_FALSE(c.take_frame(f));
  }
  {  // on_frame without a clock: the next poll restarts it
    SdoClient c(kNode, 1000);
    Frame f;
    ASSERT_TRUE(c.download_bytes(0x2000, 0, pattern(30, 2), 0, f));
    c.on_frame(initiate_download_response(0x2000, 0));
    ASSERT_TRUE(c.take_frame(f));
    EXPECT_FALSE(c.poll(5000, f));  // restarts at 5000
    EXPECT_FALSE(c.poll(6000, f));
    EXPECT_TRUE(c.poll(6001, f));
    expect_abort(f, 0x2000, 0, sdo_abort::kTimeout);
  }
  {  // and the whole transfer may take longer than one timeout
    SdoClient c(kNode, 1000);
    Frame f;
    const std::vector<std::uint8_t> obj = pattern(100, 4);
    ASSERT_TRUE(c.download_bytes(0x2000, 0, obj, 0, f));
    std::int64_t now = 0;
    bool t = false;
    c.on_frame(initiate_download_response(0x2000, 0), now += 900);
    for (int guard = 0; guard < 30 && c.busy(); ++guard) {
      ASSERT_FALSE(c.poll(now, f));
      ASSERT_TRUE(c.take_frame(f));
      c.on_frame(download_segment_response(t), now += 900);
      t = !t;
    }
    EXPECT_EQ(c.status(), SdoStatus::done);
    EXPECT_GT(now, 10'000);
  }
}

TEST(SdoClient, ResetAndNewTransferDropAnUndrainedFrame) {
  SdoClient c(kNode, 1000);
  start_segmented_upload(c, 0x1008, 0, 30);
  c.on_frame(download_segment_response(false));  // protocol error: abort queued, not drained
  EXPECT_TRUE(c.has_frame());
  Frame f;
  ASSERT_TRUE(c.upload(0x1009, 0, 0, f));  // the stale abort must not follow the new initiate
  EXPECT_FALSE(c.has_frame());
  c.reset();
  EXPECT_EQ(c.status(), SdoStatus::idle);
  EXPECT_FALSE(c.take_frame(f));
}

// Random frames into a client in the middle of a segmented transfer, mixed with the right
// next server frame (so that transfers get far and some complete among the noise): the client
// consumes exactly its own identifier, hands out at most one frame per frame, every frame it
// hands out is a well-formed request of the transfer or its abort, it never reports more than
// kSdoMaxData bytes, and a poll long after always ends a transfer that is still open.
TEST(SdoClient, RandomFramesMidTransferNeverBreakIt) {
  std::mt19937 rng(20240611);
  auto rnd = [&rng](std::uint32_t n) { return static_cast<std::uint32_t>(rng() % n); };
  auto byte = [&] { return static_cast<std::uint8_t>(rng()); };
  int protocol = 0, done = 0, aborted = 0, timeouts = 0;
  for (int round = 0; round < 3000; ++round) {
    SdoClient c(kNode, 1000);
    Frame f;
    const bool up = (round & 1) == 0;
    const std::uint16_t index = (round & 2) != 0 ? 0x1008 : static_cast<std::uint16_t>(rng());
    std::size_t remaining = 0;  // upload: bytes the server still has to send
    if (up) {                   // sizes past kSdoMaxData included: aborted at the initiate
      remaining = rnd(300);
      ASSERT_TRUE(c.upload(index, 0, 0, f));
      c.on_frame(initiate_upload_response(index, 0, static_cast<std::uint32_t>(remaining)), 0);
    } else {
      ASSERT_TRUE(c.download_bytes(index, 0, pattern(5 + rnd(100), round), 0, f));
      c.on_frame(initiate_download_response(index, 0), 0);
    }
    bool t = false;  // toggle of the client's last request: the right response carries it
    if (c.take_frame(f)) t = (f.data[0] & 0x10) != 0;
    const int noise_percent = static_cast<int>(rnd(60));  // from clean runs to mostly noise
    std::int64_t now = 0;
    for (int k = 0; k < 80 && c.busy(); ++k) {
      Frame g;
      if (static_cast<int>(rnd(100)) >= noise_percent) {  // the right next frame
        const std::uint8_t d[7] = {1, 2, 3, 4, 5, 6, 7};
        const std::size_t n = remaining < 7 ? remaining : 7;
        g = up ? upload_segment(t, d, n, n == remaining) : download_segment_response(t);
      } else {
        const unsigned pick = rnd(10);
        g.id = pick < 8 ? kResp : (pick == 8 ? kReq : rnd(0x800));
        g.len = rnd(4) == 0 ? static_cast<std::uint8_t>(rnd(9)) : 8;
        if (rnd(16) == 0) g.flags = static_cast<std::uint8_t>(1U << rnd(6));
        for (std::size_t i = 0; i < 8; ++i) g.data[i] = byte();
        if (rnd(2) == 0) {  // plausible: a real specifier, the right object
          g.data[0] = static_cast<std::uint8_t>((rnd(5) << 5) | (g.data[0] & 0x1F));
          put_le(g, 1, 2, index);
          g.data[3] = 0;
        }
      }
      const bool mine = g.id == kResp && g.is_standard_data();
      EXPECT_EQ(c.on_frame(g, now += 10), mine);
      int out = 0;
      while (c.take_frame(f) && out < 3) {
        ++out;
        EXPECT_EQ(f.id, kReq);
        EXPECT_EQ(f.len, 8);
        const std::uint8_t cs = f.data[0] & 0xE0;
        if (c.status() == SdoStatus::protocol) {
          EXPECT_EQ(cs, 0x80);
          EXPECT_EQ(get_le(f, 4, 4), c.abort_code());
        } else {
          EXPECT_EQ(c.status(), SdoStatus::pending);
          EXPECT_EQ(cs, up ? 0x60 : 0x00);
          EXPECT_NE((f.data[0] & 0x10) != 0, t);  // the toggle alternates
          t = (f.data[0] & 0x10) != 0;
          // The server's segment was taken: what it carried is no longer to come.
          if (up) remaining -= std::min<std::size_t>(remaining, sdo_command::segment_length(g.data[0]));
        }
      }
      EXPECT_LE(out, 1);
      EXPECT_LE(c.data().size(), kSdoMaxData);
    }
    if (c.busy()) {
      EXPECT_FALSE(c.poll(now, f));  // a frame may just have restarted the timer
      EXPECT_TRUE(c.poll(now + 1001, f));
      EXPECT_EQ(c.status(), SdoStatus::timeout);
    }
    protocol += c.status() == SdoStatus::protocol;
    done += c.status() == SdoStatus::done;
    aborted += c.status() == SdoStatus::aborted;
    timeouts += c.status() == SdoStatus::timeout;
  }
  // The sweep reaches every outcome, not only the first error.
  EXPECT_GT(protocol, 300);
  EXPECT_GT(aborted, 30);
  EXPECT_GT(done, 300);
  EXPECT_GE(protocol + done + aborted + timeouts, 3000);
}

}  // namespace
}  // namespace pkmd::canopen
