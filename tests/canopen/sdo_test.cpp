#include "pkmd/canopen/sdo.hpp"

#include <gtest/gtest.h>

#include <string>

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
  c.on_frame(encode_sdo_response(4, {SdoResponseKind::segmented, 0x1008, 0, 0, 20, 0}));
  EXPECT_EQ(c.status(), SdoStatus::protocol);
  Frame bad = encode_sdo_response(4, {SdoResponseKind::download_done, 0x1008, 0, 0, 0, 0});
  bad.len = 3;
  c.on_frame(bad);
  EXPECT_EQ(c.unexpected(), 2U);  // the answer about another object, and this one
}

}  // namespace
}  // namespace pkmd::canopen
