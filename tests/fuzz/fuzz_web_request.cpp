// SPDX-License-Identifier: Apache-2.0
// Hostile HTTP requests at pkm-web's decision (web/http_policy.hpp): any bytes, split into a
// request as an HTTP server would hand it over, must give a complete response, and the
// response must keep every promise of the policy whatever the input:
//   - an asset only for a GET/HEAD of exactly its table path, and only if it is installed;
//   - the stream only for GET /api/stream; a command only with commands on and the token;
//   - a Host that is not allowed (without --allow-remote) never gets past 4xx;
//   - the security headers on every response, never a CORS header, no CR/LF in a header;
//   - an error body is JSON {"ok": false, ...}.
//
// Input: byte 0 chooses the policy (bit 0 commands on, bit 1 remote allowed, bit 2 three.js
// not installed); the rest is "METHOD TARGET\n" then "Name: value" lines up to an empty line,
// then the body, as is.
#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "fuzz_bytes.hpp"
#include "pkmd/web/http_policy.hpp"

using namespace pkmd::web;

namespace {

constexpr std::string_view kToken = "fuzz-token-0123456789";

bool has_header(const HttpResponse& r, std::string_view name) {
  for (const Header& h : r.headers)
    if (h.name == name) return true;
  return false;
}

std::string_view path_of(std::string_view target) { return target.substr(0, target.find('?')); }

HttpRequest split(std::string_view in) {
  HttpRequest r;
  auto line = [&in]() {
    const auto nl = in.find('\n');
    std::string_view l = in.substr(0, nl);
    in = nl == std::string_view::npos ? std::string_view() : in.substr(nl + 1);
    return l;
  };
  const std::string_view first = line();
  const auto sp = first.find(' ');
  r.method = std::string(first.substr(0, sp));
  r.target = sp == std::string_view::npos ? std::string() : std::string(first.substr(sp + 1));
  for (int i = 0; i < 64 && !in.empty(); ++i) {
    const std::string_view h = line();
    if (h.empty()) break;
    const auto colon = h.find(':');
    std::string_view value = colon == std::string_view::npos ? std::string_view() : h.substr(colon + 1);
    while (!value.empty() && value.front() == ' ') value.remove_prefix(1);
    r.headers.push_back({std::string(h.substr(0, colon)), std::string(value)});
  }
  r.body = std::string(in);
  return r;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  pkmd::fuzz::Bytes b(data, size);
  const std::uint8_t flags = b.u8();
  Policy policy;
  policy.commands_enabled = (flags & 1U) != 0;
  policy.allow_remote = (flags & 2U) != 0;
  if (policy.commands_enabled) policy.token = std::string(kToken);
  AssetState assets;
  for (std::size_t i = 0; i < kAssets.size(); ++i) {
    assets.present[i] = !(i == 3 && (flags & 4U) != 0);
    assets.etag[i] = "\"e" + std::to_string(i) + "\"";
  }
  const std::string_view rest(reinterpret_cast<const char*>(data) + (size - b.remaining()), b.remaining());
  const HttpRequest req = split(rest);
  const HttpResponse r = decide(req, policy, assets);

  PKMD_FUZZ_CHECK(r.status >= 200 && r.status <= 599);
  for (const Header& sh : security_headers()) PKMD_FUZZ_CHECK(has_header(r, sh.name));
  for (const Header& h : r.headers) {
    PKMD_FUZZ_CHECK(h.name.rfind("Access-Control-", 0) != 0);
    PKMD_FUZZ_CHECK(h.name.find_first_of("\r\n") == std::string::npos);
    PKMD_FUZZ_CHECK(h.value.find_first_of("\r\n") == std::string::npos);
  }
  const bool host_ok = [&] {
    int hosts = 0;
    std::string value;
    for (const Header& h : req.headers) {
      std::string n = h.name;
      for (char& c : n) c = static_cast<char>(c >= 'A' && c <= 'Z' ? c - 'A' + 'a' : c);
      if (n == "host") {
        ++hosts;
        value = h.value;
      }
    }
    // Optional whitespace around a header value is not part of it (RFC 9110 5.5).
    while (!value.empty() && (value.back() == ' ' || value.back() == '\t')) value.pop_back();
    while (!value.empty() && (value.front() == ' ' || value.front() == '\t')) value.erase(0, 1);
    return hosts == 1 && host_allowed(value, policy);
  }();
  if (!host_ok) PKMD_FUZZ_CHECK(r.status >= 400 && r.route == Route::none);

  switch (r.route) {
    case Route::asset:
      PKMD_FUZZ_CHECK(r.status == 200);
      PKMD_FUZZ_CHECK(r.asset < kAssets.size() && assets.present[r.asset]);
      PKMD_FUZZ_CHECK(req.method == "GET" || req.method == "HEAD");
      PKMD_FUZZ_CHECK(path_of(req.target) == kAssets[r.asset].url);
      break;
    case Route::stream: PKMD_FUZZ_CHECK(req.method == "GET" && path_of(req.target) == "/api/stream"); break;
    case Route::status:
      PKMD_FUZZ_CHECK((req.method == "GET" || req.method == "HEAD") && path_of(req.target) == "/api/status");
      break;
    case Route::command: {
      PKMD_FUZZ_CHECK(policy.commands_enabled && req.method == "POST" && path_of(req.target) == "/api/command");
      PKMD_FUZZ_CHECK(req.body.size() <= kMaxBodyBytes);
      bool token_seen = false;
      for (const Header& h : req.headers)
        if (h.value.find(kToken) != std::string::npos) token_seen = true;
      PKMD_FUZZ_CHECK(token_seen);
      const std::string& c = r.command;
      PKMD_FUZZ_CHECK(c == R"({"cmd":"stop"})" || c == R"({"cmd":"enable"})" || c == R"({"cmd":"disable"})" ||
                      c == R"({"cmd":"mode","mode":"pid"})" || c == R"({"cmd":"mode","mode":"feedforward"})" ||
                      c == R"({"cmd":"mode","mode":"decoupled"})" || c == R"({"cmd":"run","trajectory":"benchmark"})");
      break;
    }
    case Route::none:
      PKMD_FUZZ_CHECK(r.command.empty());
      if (r.status >= 400) {
        const auto j = nlohmann::json::parse(r.body, nullptr, false);
        PKMD_FUZZ_CHECK(j.is_object() && j.contains("ok") && j["ok"] == false);
      }
      break;
  }
  // What a command body is turned into never depends on more than the body.
  if (!req.body.empty() && req.body.size() <= kMaxBodyBytes) {
    const auto [canon, why] = canonical_command(req.body);
    PKMD_FUZZ_CHECK(canon.empty() != why.empty());
  }
  return 0;
}
