// SPDX-License-Identifier: Apache-2.0
#include "pkmd/canopen/sdo.hpp"

namespace pkmd::canopen {
namespace {

// Command byte layout (CiA 301 §7.2.4.3.3): bits 7..5 command specifier, bits 3..2 n
// (number of bytes in 4..7 that carry no data), bit 1 e (expedited), bit 0 s (size indicated).
constexpr std::uint8_t kCcsDownload = 1U << 5;  // initiate download request
constexpr std::uint8_t kCcsUpload = 2U << 5;    // initiate upload request
constexpr std::uint8_t kScsUpload = 2U << 5;    // initiate upload response
constexpr std::uint8_t kScsDownload = 3U << 5;  // initiate download response
constexpr std::uint8_t kCsAbort = 4U << 5;
constexpr std::uint8_t kExpedited = 0x02;
constexpr std::uint8_t kSizeIndicated = 0x01;

constexpr std::uint8_t expedited_command(std::uint8_t cs, std::uint8_t size) {
  return static_cast<std::uint8_t>(cs | ((4U - size) << 2) | kExpedited | kSizeIndicated);
}

Frame sdo_frame(std::uint32_t id, std::uint8_t command, std::uint16_t index, std::uint8_t sub) {
  Frame f = make_frame(id, {});
  f.len = 8;  // SDO frames always carry 8 bytes (unused ones zero)
  f.data[0] = command;
  put_le(f, 1, 2, index);
  f.data[3] = sub;
  return f;
}

std::uint32_t mask_to(std::uint32_t v, std::uint8_t size) { return size >= 4 ? v : v & ((1U << (8U * size)) - 1U); }

}  // namespace

const char* sdo_abort_name(std::uint32_t code) noexcept {
  switch (code) {
    case sdo_abort::kToggleBit: return "toggle bit not alternated";
    case sdo_abort::kTimeout: return "SDO protocol timed out";
    case sdo_abort::kCommandSpecifier: return "client/server command specifier not valid or unknown";
    case 0x05040002: return "invalid block size";
    case 0x05040003: return "invalid sequence number";
    case 0x05040004: return "CRC error";
    case sdo_abort::kOutOfMemory: return "out of memory";
    case sdo_abort::kUnsupportedAccess: return "unsupported access to an object";
    case sdo_abort::kWriteOnly: return "attempt to read a write only object";
    case sdo_abort::kReadOnly: return "attempt to write a read only object";
    case sdo_abort::kNoObject: return "object does not exist in the object dictionary";
    case sdo_abort::kNotMappable: return "object cannot be mapped to the PDO";
    case sdo_abort::kPdoLength: return "number and length of objects to be mapped exceed the PDO length";
    case sdo_abort::kParameterIncompatible: return "general parameter incompatibility";
    case sdo_abort::kInternalIncompatible: return "general internal incompatibility in the device";
    case sdo_abort::kHardware: return "access failed due to a hardware error";
    case sdo_abort::kTypeLength: return "data type does not match, length of service parameter does not match";
    case sdo_abort::kTypeLengthHigh: return "data type does not match, length of service parameter too high";
    case sdo_abort::kTypeLengthLow: return "data type does not match, length of service parameter too low";
    case sdo_abort::kNoSubindex: return "sub-index does not exist";
    case sdo_abort::kInvalidValue: return "invalid value for parameter";
    case sdo_abort::kValueTooHigh: return "value of parameter written too high";
    case sdo_abort::kValueTooLow: return "value of parameter written too low";
    case sdo_abort::kMaxLessThanMin: return "maximum value is less than minimum value";
    case sdo_abort::kNoResource: return "resource not available: SDO connection";
    case sdo_abort::kGeneral: return "general error";
    case sdo_abort::kCannotStore: return "data cannot be transferred or stored to the application";
    case sdo_abort::kLocalControl: return "data cannot be transferred or stored because of local control";
    case sdo_abort::kDeviceState: return "data cannot be transferred or stored because of the present device state";
    case sdo_abort::kNoDictionary: return "object dictionary dynamic generation failed or no object dictionary";
    case sdo_abort::kNoData: return "no data available";
    default: return "unknown abort code";
  }
}

const char* to_string(SdoStatus s) noexcept {
  switch (s) {
    case SdoStatus::idle: return "idle";
    case SdoStatus::pending: return "pending";
    case SdoStatus::done: return "done";
    case SdoStatus::aborted: return "aborted";
    case SdoStatus::timeout: return "timeout";
    case SdoStatus::protocol: return "protocol error";
  }
  return "?";
}

Frame encode_sdo_request(std::uint8_t node, const SdoRequest& r) noexcept {
  if (r.service == SdoService::upload) return sdo_frame(sdo_request_id(node), kCcsUpload, r.index, r.subindex);
  const std::uint8_t size = r.size >= 1 && r.size <= 4 ? r.size : 4;
  Frame f = sdo_frame(sdo_request_id(node), expedited_command(kCcsDownload, size), r.index, r.subindex);
  put_le(f, 4, size, r.value);
  return f;
}

Frame encode_sdo_abort(std::uint32_t cob_id, std::uint16_t index, std::uint8_t subindex, std::uint32_t code) noexcept {
  Frame f = sdo_frame(cob_id, kCsAbort, index, subindex);
  put_le(f, 4, 4, code);
  return f;
}

Frame encode_sdo_download_initiate(std::uint8_t node, std::uint16_t index, std::uint8_t subindex,
                                   std::uint32_t size) noexcept {
  Frame f = sdo_frame(sdo_request_id(node), static_cast<std::uint8_t>(kCcsDownload | kSizeIndicated), index, subindex);
  put_le(f, 4, 4, size);
  return f;
}

Frame encode_sdo_segment(std::uint32_t cob_id, bool toggle, std::span<const std::uint8_t> data, bool last) noexcept {
  const std::size_t n = data.size() < 7 ? data.size() : 7;
  Frame f = make_frame(cob_id, {});
  f.len = 8;
  f.data[0] = static_cast<std::uint8_t>((toggle ? sdo_command::kToggle : 0U) | ((7U - n) << 1) |
                                        (last ? sdo_command::kLastSegment : 0U));
  for (std::size_t i = 0; i < n; ++i) f.data[1 + i] = data[i];
  return f;
}

Frame encode_sdo_upload_segment_request(std::uint8_t node, bool toggle) noexcept {
  Frame f = make_frame(sdo_request_id(node), {});
  f.len = 8;
  f.data[0] = static_cast<std::uint8_t>(sdo_command::kUploadSegment | (toggle ? sdo_command::kToggle : 0U));
  return f;
}

Frame encode_sdo_download_segment_response(std::uint8_t node, bool toggle) noexcept {
  Frame f = make_frame(sdo_response_id(node), {});
  f.len = 8;
  f.data[0] = static_cast<std::uint8_t>(sdo_command::kDownloadSegmentResponse | (toggle ? sdo_command::kToggle : 0U));
  return f;
}

Frame encode_sdo_response(std::uint8_t node, const SdoResponse& r) noexcept {
  const std::uint32_t id = sdo_response_id(node);
  switch (r.kind) {
    case SdoResponseKind::upload_data: {
      if (r.size == 0) {  // expedited, size not indicated: all four bytes
        Frame f = sdo_frame(id, static_cast<std::uint8_t>(kScsUpload | kExpedited), r.index, r.subindex);
        put_le(f, 4, 4, r.value);
        return f;
      }
      const std::uint8_t size = r.size <= 4 ? r.size : 4;
      Frame f = sdo_frame(id, expedited_command(kScsUpload, size), r.index, r.subindex);
      put_le(f, 4, size, r.value);
      return f;
    }
    case SdoResponseKind::download_done: return sdo_frame(id, kScsDownload, r.index, r.subindex);
    case SdoResponseKind::abort: return encode_sdo_abort(id, r.index, r.subindex, r.abort_code);
    case SdoResponseKind::segmented: {
      Frame f = sdo_frame(id, static_cast<std::uint8_t>(kScsUpload | kSizeIndicated), r.index, r.subindex);
      put_le(f, 4, 4, r.value);  // the total size of the segmented transfer
      return f;
    }
  }
  return sdo_frame(id, kCsAbort, r.index, r.subindex);
}

DecodeResult decode_sdo_request(const Frame& f, std::uint8_t& node, SdoRequest& out, bool* aborted) noexcept {
  if (aborted != nullptr) *aborted = false;
  if (!f.is_standard_data()) return DecodeResult::not_data;
  if (function_of(f.id) != kSdoRequestBase || node_of(f.id) == 0) return DecodeResult::wrong_id;
  if (f.fd() || f.len != 8) return DecodeResult::wrong_length;
  const std::uint8_t cmd = f.data[0];
  const std::uint8_t cs = cmd & 0xE0U;
  node = node_of(f.id);
  out.index = static_cast<std::uint16_t>(get_le(f, 1, 2));
  out.subindex = f.data[3];
  if (cs == kCcsUpload) {
    out.service = SdoService::upload;
    out.size = 0;
    out.value = 0;
    return DecodeResult::ok;
  }
  if (cs == kCcsDownload) {
    if ((cmd & kExpedited) == 0) return DecodeResult::bad_value;  // segmented: SdoServer reads those itself
    out.service = SdoService::download;
    out.size = (cmd & kSizeIndicated) != 0 ? static_cast<std::uint8_t>(4U - ((cmd >> 2) & 0x03U)) : 4;
    out.value = mask_to(get_le(f, 4, 4), out.size);
    return DecodeResult::ok;
  }
  if (cs == kCsAbort && aborted != nullptr) *aborted = true;
  return DecodeResult::bad_value;
}

DecodeResult decode_sdo_response(const Frame& f, std::uint8_t& node, SdoResponse& out) noexcept {
  if (!f.is_standard_data()) return DecodeResult::not_data;
  if (function_of(f.id) != kSdoResponseBase || node_of(f.id) == 0) return DecodeResult::wrong_id;
  if (f.fd() || f.len != 8) return DecodeResult::wrong_length;
  const std::uint8_t cmd = f.data[0];
  const std::uint8_t cs = cmd & 0xE0U;
  node = node_of(f.id);
  out = {};
  out.index = static_cast<std::uint16_t>(get_le(f, 1, 2));
  out.subindex = f.data[3];
  if (cs == kScsUpload) {
    if ((cmd & kExpedited) == 0) {
      out.kind = SdoResponseKind::segmented;
      out.value = get_le(f, 4, 4);
      return DecodeResult::ok;
    }
    out.kind = SdoResponseKind::upload_data;
    out.size = (cmd & kSizeIndicated) != 0 ? static_cast<std::uint8_t>(4U - ((cmd >> 2) & 0x03U)) : 0;
    out.value = mask_to(get_le(f, 4, 4), out.size == 0 ? 4 : out.size);
    return DecodeResult::ok;
  }
  if (cs == kScsDownload) {
    out.kind = SdoResponseKind::download_done;
    return DecodeResult::ok;
  }
  if (cs == kCsAbort) {
    out.kind = SdoResponseKind::abort;
    out.abort_code = get_le(f, 4, 4);
    return DecodeResult::ok;
  }
  return DecodeResult::bad_value;
}

namespace {

std::uint32_t little_endian(std::span<const std::uint8_t> bytes) {
  std::uint32_t v = 0;
  for (std::size_t i = 0; i < bytes.size() && i < 4; ++i) v |= static_cast<std::uint32_t>(bytes[i]) << (8U * i);
  return v;
}

}  // namespace

bool SdoClient::begin(const SdoRequest& r, std::int64_t now_ns) noexcept {
  if (busy()) return false;
  request_ = r;
  status_ = SdoStatus::pending;
  phase_ = Phase::initiate;
  segmented_download_ = false;
  toggle_ = false;
  size_indicated_ = false;
  restart_timer_ = false;
  has_outbox_ = false;  // an undrained frame belongs to the previous transfer
  sent_ns_ = now_ns;
  value_ = 0;
  size_ = 0;
  abort_code_ = 0;
  announced_ = 0;
  length_ = 0;
  offset_ = 0;
  return true;
}

bool SdoClient::upload(std::uint16_t index, std::uint8_t subindex, std::int64_t now_ns, Frame& out) noexcept {
  if (!begin({SdoService::upload, index, subindex, 0, 0}, now_ns)) return false;
  out = encode_sdo_request(node_, request_);
  return true;
}

bool SdoClient::download(std::uint16_t index, std::uint8_t subindex, std::uint32_t value, std::uint8_t size,
                         std::int64_t now_ns, Frame& out) noexcept {
  if (size < 1 || size > 4) return false;
  if (!begin({SdoService::download, index, subindex, size, mask_to(value, size)}, now_ns)) return false;
  out = encode_sdo_request(node_, request_);
  return true;
}

bool SdoClient::download_bytes(std::uint16_t index, std::uint8_t subindex, std::span<const std::uint8_t> data,
                               std::int64_t now_ns, Frame& out) noexcept {
  if (data.size() > kSdoMaxData) return false;
  if (data.size() >= 1 && data.size() <= 4) {
    return download(index, subindex, little_endian(data), static_cast<std::uint8_t>(data.size()), now_ns, out);
  }
  if (!begin({SdoService::download, index, subindex, 0, 0}, now_ns)) return false;
  segmented_download_ = true;
  for (std::size_t i = 0; i < data.size(); ++i) buffer_[i] = data[i];
  length_ = data.size();
  out = encode_sdo_download_initiate(node_, index, subindex, static_cast<std::uint32_t>(length_));
  return true;
}

void SdoClient::fail(std::uint32_t code) noexcept {
  status_ = SdoStatus::protocol;
  abort_code_ = code;
  queue(encode_sdo_abort(sdo_request_id(node_), request_.index, request_.subindex, code));
}

void SdoClient::finish_upload() noexcept {
  const std::size_t n = length_ < 4 ? length_ : 4;
  value_ = little_endian(std::span<const std::uint8_t>(buffer_.data(), n));
  size_ = static_cast<std::uint8_t>(n);
  status_ = SdoStatus::done;
}

void SdoClient::queue_download_segment() noexcept {
  const std::size_t left = length_ - offset_;
  const std::size_t n = left < 7 ? left : 7;
  const bool last = offset_ + n == length_;
  queue(encode_sdo_segment(sdo_request_id(node_), toggle_, std::span<const std::uint8_t>(buffer_.data() + offset_, n),
                           last));
  offset_ += n;
}

bool SdoClient::consume(const Frame& f, bool& continued) noexcept {
  namespace cmd = sdo_command;
  continued = false;
  if (f.id != sdo_response_id(node_) || !f.is_standard_data()) return false;
  if (f.fd() || f.len != 8 || status_ != SdoStatus::pending) {
    ++unexpected_;  // malformed, or nothing asked: a stray answer changes nothing
    return true;
  }
  const std::uint8_t command = f.data[0];
  const std::uint8_t cs = command & cmd::kSpecifierMask;
  // Initiate responses and aborts name the object; segments do not.
  const bool ours = get_le(f, 1, 2) == request_.index && f.data[3] == request_.subindex;
  if (cs == cmd::kAbort) {
    if (!ours) {  // an abort of some other transfer: a late reply, or a confused server
      ++unexpected_;
      fail(sdo_abort::kParameterIncompatible);
      return true;
    }
    abort_code_ = get_le(f, 4, 4);
    status_ = SdoStatus::aborted;
    return true;
  }
  switch (phase_) {
    case Phase::initiate: {
      const bool up = request_.service == SdoService::upload;
      if (cs != (up ? cmd::kInitiateUploadResponse : cmd::kInitiateDownloadResponse)) {
        fail(sdo_abort::kCommandSpecifier);  // the other service, a segment, a block response
        return true;
      }
      if (!ours) {
        // An answer about another object: a late reply to an aborted request, or a confused
        // server. CANopenNode's client aborts this with the same code.
        ++unexpected_;
        fail(sdo_abort::kParameterIncompatible);
        return true;
      }
      if (!up) {
        if (!segmented_download_) {
          status_ = SdoStatus::done;
          return true;
        }
        phase_ = Phase::download_segments;
        toggle_ = false;
        queue_download_segment();
        continued = true;
        return true;
      }
      if ((command & cmd::kExpedited) != 0) {
        const std::size_t n = (command & cmd::kSizeIndicated) != 0 ? 4U - ((command >> 2) & 0x03U) : 4U;
        for (std::size_t i = 0; i < n; ++i) buffer_[i] = f.data[4 + i];
        length_ = n;
        finish_upload();
        return true;
      }
      size_indicated_ = (command & cmd::kSizeIndicated) != 0;
      announced_ = size_indicated_ ? get_le(f, 4, 4) : 0;
      if (size_indicated_ && announced_ > kSdoMaxData) {
        fail(sdo_abort::kOutOfMemory);
        return true;
      }
      phase_ = Phase::upload_segments;
      toggle_ = false;
      length_ = 0;
      queue(encode_sdo_upload_segment_request(node_, toggle_));
      continued = true;
      return true;
    }
    case Phase::upload_segments: {
      if (cs != cmd::kUploadSegmentResponse) {
        fail(sdo_abort::kCommandSpecifier);
        return true;
      }
      if (((command & cmd::kToggle) != 0) != toggle_) {
        fail(sdo_abort::kToggleBit);
        return true;
      }
      const std::size_t n = cmd::segment_length(command);
      if (size_indicated_ && length_ + n > announced_) {
        fail(sdo_abort::kTypeLength);  // more than announced
        return true;
      }
      if (length_ + n > kSdoMaxData) {
        fail(sdo_abort::kOutOfMemory);  // size not indicated and too long for the buffer
        return true;
      }
      for (std::size_t i = 0; i < n; ++i) buffer_[length_ + i] = f.data[1 + i];
      length_ += n;
      if ((command & cmd::kLastSegment) != 0) {
        if (size_indicated_ && length_ != announced_) {
          fail(sdo_abort::kTypeLength);  // fewer than announced
          return true;
        }
        finish_upload();
        return true;
      }
      toggle_ = !toggle_;
      queue(encode_sdo_upload_segment_request(node_, toggle_));
      continued = true;
      return true;
    }
    case Phase::download_segments: {
      if (cs != cmd::kDownloadSegmentResponse) {
        fail(sdo_abort::kCommandSpecifier);
        return true;
      }
      if (((command & cmd::kToggle) != 0) != toggle_) {
        fail(sdo_abort::kToggleBit);
        return true;
      }
      if (offset_ == length_) {  // the last segment was acknowledged
        status_ = SdoStatus::done;
        return true;
      }
      toggle_ = !toggle_;
      queue_download_segment();
      continued = true;
      return true;
    }
  }
  return true;
}

bool SdoClient::on_frame(const Frame& f, std::int64_t now_ns) noexcept {
  bool continued = false;
  const bool mine = consume(f, continued);
  if (continued) {
    sent_ns_ = now_ns;  // a new exchange: its own timeout
    restart_timer_ = false;
  }
  return mine;
}

bool SdoClient::on_frame(const Frame& f) noexcept {
  bool continued = false;
  const bool mine = consume(f, continued);
  if (continued) restart_timer_ = true;  // no clock here: the next poll() restarts it
  return mine;
}

bool SdoClient::take_frame(Frame& out) noexcept {
  if (!has_outbox_) return false;
  out = outbox_;
  has_outbox_ = false;
  return true;
}

bool SdoClient::poll(std::int64_t now_ns, Frame& abort_out) noexcept {
  if (status_ != SdoStatus::pending) return false;
  if (restart_timer_) {
    restart_timer_ = false;
    sent_ns_ = now_ns;
    return false;
  }
  if (now_ns - sent_ns_ <= timeout_ns_) return false;
  status_ = SdoStatus::timeout;
  abort_code_ = sdo_abort::kTimeout;
  has_outbox_ = false;  // an undrained request is moot now
  abort_out = encode_sdo_abort(sdo_request_id(node_), request_.index, request_.subindex, sdo_abort::kTimeout);
  return true;
}

bool SdoClient::cancel(std::uint32_t code, Frame& abort_out) noexcept {
  if (status_ != SdoStatus::pending) return false;
  abort_out = encode_sdo_abort(sdo_request_id(node_), request_.index, request_.subindex, code);
  reset();
  return true;
}

void SdoClient::reset() noexcept {
  status_ = SdoStatus::idle;
  phase_ = Phase::initiate;
  segmented_download_ = false;
  restart_timer_ = false;
  has_outbox_ = false;
  length_ = 0;
  offset_ = 0;
}

std::span<const std::uint8_t> SdoClient::data() const noexcept {
  if (status_ != SdoStatus::done || request_.service != SdoService::upload) return {};
  return {buffer_.data(), length_};
}

}  // namespace pkmd::canopen
