// SPDX-License-Identifier: Apache-2.0
#pragma once
// Outside text (a file's bytes, a name a client chose) quoted in a message or a log line, and
// bounded: escaped as escaped.hpp does, then cut, so that no input makes a message much longer
// than the sentence around it. (A 32 MiB line of 0xff quoted whole was a 128 MiB message: four
// bytes per \xNN, five once JSON escapes the backslash, and seconds of the supervisor.)
#include <cstddef>
#include <string>
#include <string_view>

#include "pkmd/common/escaped.hpp"

namespace pkmd {

// Bytes of outside text a message quotes at most (a field, a header, a key).
inline constexpr std::size_t kQuotedBytes = 40;
// Bytes of a file name a message shows at most (head and tail; a PATH_MAX name is 4095).
inline constexpr std::size_t kShownPathBytes = 200;

namespace detail {
// The length of a prefix of `s` of at most `n` bytes that does not end inside a UTF-8 sequence.
inline std::size_t utf8_prefix(std::string_view s, std::size_t n) {
  if (n >= s.size()) return s.size();
  std::size_t k = n;
  // Back over continuation bytes (10xxxxxx) to the lead byte, at most 3 of them.
  while (k > 0 && n - k < 3 && (static_cast<unsigned char>(s[k]) & 0xC0) == 0x80) --k;
  return (static_cast<unsigned char>(s[k]) & 0xC0) == 0x80 ? n : k;
}
// The start of a suffix of at most `n` bytes that does not begin inside a UTF-8 sequence.
inline std::size_t utf8_suffix_start(std::string_view s, std::size_t n) {
  if (n >= s.size()) return 0;
  std::size_t k = s.size() - n;
  const std::size_t first = k;
  while (k < s.size() && k - first < 3 && (static_cast<unsigned char>(s[k]) & 0xC0) == 0x80) ++k;
  return k;
}
}  // namespace detail

// A piece of text that should be a number or a keyword (a CSV field, a header): every byte
// outside printable ASCII as \xNN; beyond `max_bytes` bytes its first ones and how long it was.
inline std::string quoted_text(std::string_view s, std::size_t max_bytes = kQuotedBytes) {
  if (s.size() <= max_bytes) return escaped(s, true);
  return escaped(s.substr(0, max_bytes), true) + "... (" + std::to_string(s.size()) + " bytes)";
}

// A file name: control bytes as \xNN (bytes above ASCII kept: names in UTF-8 are common; a
// reply replaces what is not UTF-8); beyond `max_bytes` bytes its head and its tail (the file's
// own name) with the middle left out and counted.
inline std::string shown_path(std::string_view s, std::size_t max_bytes = kShownPathBytes) {
  if (s.size() <= max_bytes) return escaped(s);
  const std::size_t head = detail::utf8_prefix(s, max_bytes / 2);
  const std::size_t tail = detail::utf8_suffix_start(s, max_bytes / 2);
  return escaped(s.substr(0, head)) + "...(" + std::to_string(tail - head) + " bytes left out)..." +
         escaped(s.substr(tail));
}

}  // namespace pkmd
