// SPDX-License-Identifier: Apache-2.0
#include "pkmd/canopen/sdo_server.hpp"

namespace pkmd::canopen {
namespace {

namespace cmd = sdo_command;

std::uint32_t little_endian(const std::uint8_t* bytes, std::size_t n) {
  std::uint32_t v = 0;
  for (std::size_t i = 0; i < n && i < 4; ++i) v |= static_cast<std::uint32_t>(bytes[i]) << (8U * i);
  return v;
}

bool toggle_of(std::uint8_t command) { return (command & cmd::kToggle) != 0; }

}  // namespace

bool SdoServer::on_request(const Frame& f, SdoObjectAccess& od, std::int64_t now_ns, Frame& response) noexcept {
  if (f.id != sdo_request_id(node_) || !f.is_standard_data()) return false;
  if (f.fd() || f.len != 8) {
    ++counters_.malformed;  // not an SDO frame at all: no answer (the client's timeout handles it)
    return false;
  }
  ++counters_.requests;
  switch (f.data[0] & cmd::kSpecifierMask) {
    case cmd::kAbort:
      ++counters_.client_aborts;
      phase_ = Phase::idle;  // the client gave up: drop the transfer, never answer an abort
      return false;
    case cmd::kInitiateDownload: response = initiate_download(f, od, now_ns); return true;
    case cmd::kDownloadSegment: response = download_segment(f, od, now_ns); return true;
    case cmd::kInitiateUpload: response = initiate_upload(f, od, now_ns); return true;
    case cmd::kUploadSegment: response = upload_segment(f, now_ns); return true;
    default:  // block upload, block download (not supported), specifier 7 (undefined)
      response = abort(static_cast<std::uint16_t>(get_le(f, 1, 2)), f.data[3], sdo_abort::kCommandSpecifier);
      return true;
  }
}

Frame SdoServer::abort(std::uint16_t index, std::uint8_t sub, std::uint32_t code) noexcept {
  ++counters_.aborts_sent;
  phase_ = Phase::idle;  // an abort ends the transfer on both sides
  return encode_sdo_abort(sdo_response_id(node_), index, sub, code);
}

Frame SdoServer::initiate_download(const Frame& f, SdoObjectAccess& od, std::int64_t now_ns) noexcept {
  phase_ = Phase::idle;  // a new initiate starts afresh
  const std::uint8_t command = f.data[0];
  const auto index = static_cast<std::uint16_t>(get_le(f, 1, 2));
  const std::uint8_t sub = f.data[3];
  const bool size_indicated = (command & cmd::kSizeIndicated) != 0;
  if ((command & cmd::kExpedited) != 0) {
    // Size not indicated: all four bytes (as decode_sdo_request reads it).
    const std::size_t n = size_indicated ? 4U - ((command >> 2) & 0x03U) : 4U;
    const std::uint32_t code = od.sdo_write(index, sub, std::span<const std::uint8_t>(f.data.data() + 4, n));
    if (code != 0) return abort(index, sub, code);
    ++counters_.downloads;
    return encode_sdo_response(node_, {SdoResponseKind::download_done, index, sub, 0, 0, 0});
  }
  size_indicated_ = size_indicated;
  announced_ = size_indicated ? get_le(f, 4, 4) : 0;
  if (size_indicated_ && announced_ > kSdoMaxData) return abort(index, sub, sdo_abort::kOutOfMemory);
  phase_ = Phase::download;
  index_ = index;
  sub_ = sub;
  toggle_ = false;
  length_ = 0;
  last_ns_ = now_ns;
  return encode_sdo_response(node_, {SdoResponseKind::download_done, index, sub, 0, 0, 0});
}

Frame SdoServer::download_segment(const Frame& f, SdoObjectAccess& od, std::int64_t now_ns) noexcept {
  if (phase_ != Phase::download) {
    return busy() ? abort(index_, sub_, sdo_abort::kCommandSpecifier) : abort(0, 0, sdo_abort::kCommandSpecifier);
  }
  const std::uint8_t command = f.data[0];
  if (toggle_of(command) != toggle_) return abort(index_, sub_, sdo_abort::kToggleBit);
  const std::size_t n = cmd::segment_length(command);
  if (size_indicated_ && length_ + n > announced_) return abort(index_, sub_, sdo_abort::kTypeLength);
  if (length_ + n > kSdoMaxData) return abort(index_, sub_, sdo_abort::kOutOfMemory);
  for (std::size_t i = 0; i < n; ++i) buffer_[length_ + i] = f.data[1 + i];
  length_ += n;
  last_ns_ = now_ns;
  const bool toggle = toggle_;
  if ((command & cmd::kLastSegment) == 0) {
    toggle_ = !toggle_;
    return encode_sdo_download_segment_response(node_, toggle);
  }
  if (size_indicated_ && length_ != announced_) return abort(index_, sub_, sdo_abort::kTypeLength);
  phase_ = Phase::idle;
  const std::uint32_t code = od.sdo_write(index_, sub_, std::span<const std::uint8_t>(buffer_.data(), length_));
  if (code != 0) return abort(index_, sub_, code);
  ++counters_.downloads;
  return encode_sdo_download_segment_response(node_, toggle);
}

Frame SdoServer::initiate_upload(const Frame& f, SdoObjectAccess& od, std::int64_t now_ns) noexcept {
  phase_ = Phase::idle;  // a new initiate starts afresh
  const auto index = static_cast<std::uint16_t>(get_le(f, 1, 2));
  const std::uint8_t sub = f.data[3];
  std::size_t len = 0;
  const std::uint32_t code = od.sdo_read(index, sub, std::span<std::uint8_t>(buffer_), len);
  if (code != 0) return abort(index, sub, code);
  if (len > buffer_.size()) return abort(index, sub, sdo_abort::kOutOfMemory);
  if (len >= 1 && len <= 4) {
    ++counters_.uploads;
    return encode_sdo_response(node_, {SdoResponseKind::upload_data, index, sub, static_cast<std::uint8_t>(len),
                                       little_endian(buffer_.data(), len), 0});
  }
  // 0 or 5.. bytes: segmented (an empty object is one segment with n = 7, c = 1).
  phase_ = Phase::upload;
  index_ = index;
  sub_ = sub;
  toggle_ = false;
  length_ = len;
  offset_ = 0;
  last_ns_ = now_ns;
  return encode_sdo_response(node_, {SdoResponseKind::segmented, index, sub, 0, static_cast<std::uint32_t>(len), 0});
}

Frame SdoServer::upload_segment(const Frame& f, std::int64_t now_ns) noexcept {
  if (phase_ != Phase::upload) {
    return busy() ? abort(index_, sub_, sdo_abort::kCommandSpecifier) : abort(0, 0, sdo_abort::kCommandSpecifier);
  }
  if (toggle_of(f.data[0]) != toggle_) return abort(index_, sub_, sdo_abort::kToggleBit);
  const std::size_t left = length_ - offset_;
  const std::size_t n = left < 7 ? left : 7;
  const bool last = offset_ + n == length_;
  const Frame r = encode_sdo_segment(sdo_response_id(node_), toggle_,
                                     std::span<const std::uint8_t>(buffer_.data() + offset_, n), last);
  offset_ += n;
  last_ns_ = now_ns;
  toggle_ = !toggle_;
  if (last) {
    phase_ = Phase::idle;
    ++counters_.uploads;
  }
  return r;
}

bool SdoServer::poll(std::int64_t now_ns, Frame& abort_out) noexcept {
  if (phase_ == Phase::idle || now_ns - last_ns_ <= timeout_ns_) return false;
  ++counters_.timeouts;
  abort_out = abort(index_, sub_, sdo_abort::kTimeout);
  return true;
}

}  // namespace pkmd::canopen
