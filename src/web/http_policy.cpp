// SPDX-License-Identifier: Apache-2.0
#include "pkmd/web/http_policy.hpp"

#include <algorithm>
#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>

namespace pkmd::web {

namespace {

char lower(char c) noexcept { return (c >= 'A' && c <= 'Z') ? static_cast<char>(c - 'A' + 'a') : c; }

bool iequal(std::string_view a, std::string_view b) noexcept {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (lower(a[i]) != lower(b[i])) return false;
  return true;
}

bool icontains(std::string_view hay, std::string_view needle) noexcept {
  if (needle.size() > hay.size()) return false;
  for (std::size_t i = 0; i + needle.size() <= hay.size(); ++i)
    if (iequal(hay.substr(i, needle.size()), needle)) return true;
  return false;
}

std::string_view trim(std::string_view s) noexcept {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

// Every header named `name` (case-insensitive).
std::vector<std::string_view> headers_named(const HttpRequest& req, std::string_view name) {
  std::vector<std::string_view> out;
  for (const Header& h : req.headers)
    if (iequal(h.name, name)) out.emplace_back(h.value);
  return out;
}

bool clean_header_bytes(std::string_view s) noexcept {
  return std::none_of(s.begin(), s.end(), [](char c) { return c == '\0' || c == '\r' || c == '\n'; });
}

// An error as pkmd's replies look, so that the page reads one shape: {"ok":false,"error":{...}}.
HttpResponse error(int status, const char* code, const char* message) {
  HttpResponse r;
  r.status = status;
  r.headers = security_headers();
  r.headers.push_back({"Cache-Control", "no-store"});
  r.headers.push_back({"Content-Type", "application/json"});
  nlohmann::json j = {{"ok", false}, {"error", {{"code", code}, {"message", message}}}};
  r.body = j.dump() + "\n";
  return r;
}

HttpResponse method_not_allowed(const char* allow) {
  HttpResponse r = error(405, "method_not_allowed", "method not allowed here");
  r.headers.push_back({"Allow", allow});
  return r;
}

bool is_get_or_head(std::string_view m) noexcept { return m == "GET" || m == "HEAD"; }

HttpResponse decide_command(const HttpRequest& req, const Policy& policy, std::string_view host_value) {
  if (!policy.commands_enabled || policy.token.empty())
    return error(403, "forbidden",
                 "commands are disabled: pkm-web runs read-only (start it with --allow-commands --token-file FILE)");
  // A page of another origin cannot send Authorization without a CORS preflight (refused: no
  // CORS), so the token alone would do; these make the refusal explicit and logged.
  for (std::string_view origin : headers_named(req, "Origin")) {
    const std::string own = "http://" + std::string(host_value);
    if (!iequal(trim(origin), own)) return error(403, "forbidden", "cross-origin command refused");
  }
  for (std::string_view site : headers_named(req, "Sec-Fetch-Site")) {
    const std::string_view s = trim(site);
    if (!iequal(s, "same-origin") && !iequal(s, "none")) return error(403, "forbidden", "cross-site command refused");
  }
  const auto auth = headers_named(req, "Authorization");
  if (auth.size() != 1) return error(403, "forbidden", "a command needs the header Authorization: Bearer <token>");
  std::string_view a = trim(auth.front());
  constexpr std::string_view scheme = "Bearer ";
  if (a.size() < scheme.size() || !iequal(a.substr(0, scheme.size()), scheme))
    return error(403, "forbidden", "a command needs the header Authorization: Bearer <token>");
  a = trim(a.substr(scheme.size()));
  if (!token_equal(policy.token, a)) return error(403, "forbidden", "wrong token");
  const auto type = headers_named(req, "Content-Type");
  if (type.size() != 1)
    return error(415, "unsupported_media_type", "a command is a JSON body (Content-Type: application/json)");
  std::string_view media = type.front();
  media = trim(media.substr(0, std::min(media.find(';'), media.size())));
  if (!iequal(media, "application/json"))
    return error(415, "unsupported_media_type", "a command is a JSON body (Content-Type: application/json)");
  auto [command, why] = canonical_command(req.body);
  if (command.empty()) {
    HttpResponse r = error(400, "bad_request", "invalid command");
    nlohmann::json j = {{"ok", false}, {"error", {{"code", "bad_request"}, {"message", why}}}};
    r.body = j.dump() + "\n";
    return r;
  }
  HttpResponse r;
  r.status = 200;
  r.route = Route::command;
  r.command = std::move(command);
  r.headers = security_headers();
  r.headers.push_back({"Cache-Control", "no-store"});
  r.headers.push_back({"Content-Type", "application/json"});
  return r;
}

HttpResponse decide_unchecked(const HttpRequest& req, const Policy& policy, const AssetState& assets) {
  const std::string_view method = req.method;
  if (method.empty() || method.size() > kMaxMethodBytes ||
      !std::all_of(method.begin(), method.end(), [](char c) { return c >= 'A' && c <= 'Z'; }))
    return error(400, "bad_request", "malformed method");
  const std::string_view target = req.target;
  if (target.size() > kMaxTargetBytes) return error(414, "uri_too_long", "request target too long");
  // Origin-form only ("/path?query"): no absolute URL, no fragment, no control or non-ASCII
  // byte, no backslash. Nothing here is decoded: an encoded byte is just not a table entry.
  if (target.empty() || target.front() != '/') return error(400, "bad_request", "malformed request target");
  for (const char ch : target) {
    const auto c = static_cast<unsigned char>(ch);
    if (c <= 0x20 || c >= 0x7f || c == '\\' || c == '#') return error(400, "bad_request", "malformed request target");
  }
  for (const Header& h : req.headers)
    if (h.name.empty() || !clean_header_bytes(h.name) || !clean_header_bytes(h.value))
      return error(400, "bad_request", "malformed header");
  const auto hosts = headers_named(req, "Host");
  if (hosts.size() != 1) return error(400, "bad_request", "exactly one Host header required");
  const std::string_view host_value = trim(hosts.front());
  if (host_of(host_value).empty()) return error(400, "bad_request", "malformed Host header");
  if (!host_allowed(host_value, policy))
    return error(403, "forbidden", "Host not allowed: pkm-web answers to localhost, 127.0.0.1 and [::1] only");
  if (req.body.size() > kMaxBodyBytes) return error(413, "payload_too_large", "request body over 4096 bytes");

  const std::size_t q = target.find('?');
  const std::string_view path = target.substr(0, q);
  const std::string_view query = q == std::string_view::npos ? std::string_view() : target.substr(q + 1);
  if (icontains(query, "token"))
    return error(400, "bad_request", "a token never goes in a URL: send it as Authorization: Bearer <token>");

  for (std::size_t i = 0; i < kAssets.size(); ++i) {
    if (kAssets[i].url != path) continue;
    if (!is_get_or_head(method)) return method_not_allowed("GET, HEAD");
    if (!assets.present[i]) return error(404, "not_found", "not installed on this machine");
    HttpResponse r;
    r.headers = security_headers();
    r.headers.push_back({"Cache-Control", "no-cache"});
    r.headers.push_back({"ETag", assets.etag[i]});
    for (std::string_view tag : headers_named(req, "If-None-Match")) {
      if (!assets.etag[i].empty() && trim(tag) == assets.etag[i]) {
        r.status = 304;
        return r;
      }
    }
    r.status = 200;
    r.route = Route::asset;
    r.asset = i;
    r.headers.push_back({"Content-Type", std::string(kAssets[i].content_type)});
    return r;
  }
  if (path == "/api/stream") {
    if (method != "GET") return method_not_allowed("GET");
    HttpResponse r;
    r.status = 200;
    r.route = Route::stream;
    r.headers = security_headers();
    r.headers.push_back({"Cache-Control", "no-store"});
    r.headers.push_back({"Content-Type", "text/event-stream"});
    r.headers.push_back({"X-Accel-Buffering", "no"});
    return r;
  }
  if (path == "/api/status") {
    if (!is_get_or_head(method)) return method_not_allowed("GET, HEAD");
    HttpResponse r;
    r.status = 200;
    r.route = Route::status;
    r.headers = security_headers();
    r.headers.push_back({"Cache-Control", "no-store"});
    r.headers.push_back({"Content-Type", "application/json"});
    return r;
  }
  if (path == "/api/command") {
    if (method != "POST") return method_not_allowed("POST");
    return decide_command(req, policy, host_value);
  }
  return error(404, "not_found", "not found");
}

// SAX reader of the command body: exactly one object whose members are all strings, no
// duplicate key, nothing nested. Building no DOM keeps a hostile body cheap.
class CommandSax : public nlohmann::json_sax<nlohmann::json> {
 public:
  std::map<std::string, std::string> members;
  std::string why;

  bool null() override { return fail("every value must be a string"); }
  bool boolean(bool) override { return fail("every value must be a string"); }
  bool number_integer(number_integer_t) override { return fail("every value must be a string"); }
  bool number_unsigned(number_unsigned_t) override { return fail("every value must be a string"); }
  bool number_float(number_float_t, const string_t&) override { return fail("every value must be a string"); }
  bool binary(binary_t&) override { return fail("every value must be a string"); }
  bool string(string_t& val) override {
    if (depth_ != 1 || !key_) return fail("the body must be one JSON object");
    members.emplace(std::move(*key_), std::move(val));
    key_.reset();
    return true;
  }
  bool start_object(std::size_t) override {
    if (depth_ != 0 || started_) return fail("the body must be one JSON object of strings");
    started_ = true;
    ++depth_;
    return true;
  }
  bool key(string_t& val) override {
    if (members.count(val) != 0) return fail("duplicate key");
    key_ = std::move(val);
    return true;
  }
  bool end_object() override {
    --depth_;
    return true;
  }
  bool start_array(std::size_t) override { return fail("the body must be one JSON object of strings"); }
  bool end_array() override { return fail("the body must be one JSON object of strings"); }
  bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception&) override {
    if (why.empty()) why = "the body is not valid JSON";
    return false;
  }

 private:
  bool fail(const char* w) {
    if (why.empty()) why = w;
    return false;
  }
  int depth_ = 0;
  bool started_ = false;
  std::optional<std::string> key_;
};

}  // namespace

std::string HttpResponse::header(std::string_view name) const {
  for (const Header& h : headers)
    if (iequal(h.name, name)) return h.value;
  return {};
}

const std::vector<Header>& security_headers() {
  static const std::vector<Header> h = {
      // style-src: the one style attribute dygraphs sets (its legend measures 1em with it) is
      // allowed by its hash, no other inline style.
      {"Content-Security-Policy",
       "default-src 'self'; script-src 'self'; "
       "style-src 'self' 'unsafe-hashes' 'sha256-MJyOH6fkfzWPCLv2CfAAYjOtxkqoLBYZsmiMyy1D4sc='; "
       "img-src 'self' data:; connect-src 'self'; object-src 'none'; base-uri 'none'; form-action 'none'; "
       "frame-ancestors 'none'"},
      {"X-Content-Type-Options", "nosniff"},
      {"X-Frame-Options", "DENY"},
      {"Referrer-Policy", "no-referrer"},
      {"Cross-Origin-Resource-Policy", "same-origin"},
      {"Cross-Origin-Opener-Policy", "same-origin"},
  };
  return h;
}

bool token_equal(std::string_view expected, std::string_view given) noexcept {
  if (expected.empty()) return false;
  // Accumulate every byte's difference; no early exit. A length mismatch is folded in too.
  unsigned diff = expected.size() == given.size() ? 0U : 1U;
  for (std::size_t i = 0; i < expected.size(); ++i) {
    const auto g = i < given.size() ? static_cast<unsigned char>(given[i]) : 0U;
    diff |= static_cast<unsigned char>(expected[i]) ^ g;
  }
  return diff == 0;
}

std::string host_of(std::string_view v) {
  if (v.empty()) return {};
  std::string_view host, rest;
  if (v.front() == '[') {
    const auto close = v.find(']');
    if (close == std::string_view::npos || close < 2) return {};
    host = v.substr(1, close - 1);
    rest = v.substr(close + 1);
    if (!std::all_of(host.begin(), host.end(), [](char c) {
          return (c >= '0' && c <= '9') || (lower(c) >= 'a' && lower(c) <= 'f') || c == ':' || c == '.';
        }))
      return {};
  } else {
    const auto colon = v.find(':');
    host = v.substr(0, colon);
    rest = colon == std::string_view::npos ? std::string_view() : v.substr(colon);
    if (host.empty() || !std::all_of(host.begin(), host.end(), [](char c) {
          return (c >= '0' && c <= '9') || (lower(c) >= 'a' && lower(c) <= 'z') || c == '.' || c == '-' || c == '_';
        }))
      return {};
  }
  if (!rest.empty()) {
    if (rest.front() != ':' || rest.size() < 2 || rest.size() > 6) return {};
    const std::string_view port = rest.substr(1);
    if (!std::all_of(port.begin(), port.end(), [](char c) { return c >= '0' && c <= '9'; })) return {};
  }
  std::string out(host);
  for (char& c : out) c = lower(c);
  return out;
}

bool host_allowed(std::string_view host_header, const Policy& policy) {
  const std::string h = host_of(host_header);
  if (h.empty()) return false;
  if (policy.allow_remote) return true;
  if (h == "localhost" || h == "127.0.0.1" || h == "::1") return true;
  return std::find(policy.extra_hosts.begin(), policy.extra_hosts.end(), h) != policy.extra_hosts.end();
}

std::pair<std::string, std::string> canonical_command(std::string_view body) {
  CommandSax sax;
  bool ok = false;
  try {
    ok = nlohmann::json::sax_parse(body.begin(), body.end(), &sax, nlohmann::json::input_format_t::json, true);
  } catch (const std::exception&) {
    ok = false;
  }
  if (!ok) return {{}, sax.why.empty() ? "the body is not valid JSON" : sax.why};
  const auto& m = sax.members;
  const auto cmd = m.find("cmd");
  if (cmd == m.end()) return {{}, "missing \"cmd\""};
  const std::string& c = cmd->second;
  if (c == "stop" || c == "enable" || c == "disable") {
    if (m.size() != 1) return {{}, c + " takes no arguments"};
    return {R"({"cmd":")" + c + R"("})", {}};
  }
  if (c == "mode") {
    const auto mode = m.find("mode");
    if (m.size() != 2 || mode == m.end()) return {{}, R"(mode takes "mode": "pid" | "feedforward" | "decoupled")"};
    const std::string& v = mode->second;
    if (v != "pid" && v != "feedforward" && v != "decoupled")
      return {{}, R"(mode takes "mode": "pid" | "feedforward" | "decoupled")"};
    return {R"({"cmd":"mode","mode":")" + v + R"("})", {}};
  }
  if (c == "run") {
    const auto t = m.find("trajectory");
    const bool bare = m.size() == 1;
    const bool benchmark = m.size() == 2 && t != m.end() && t->second == "benchmark";
    if (!bare && !benchmark) return {{}, R"(run from the web view takes only "trajectory": "benchmark")"};
    return {R"({"cmd":"run","trajectory":"benchmark"})", {}};
  }
  return {{}, "not a command of the web view (stop, enable, disable, mode, run)"};
}

HttpResponse decide(const HttpRequest& req, const Policy& policy, const AssetState& assets) noexcept {
  try {
    return decide_unchecked(req, policy, assets);
  } catch (...) {
    // Only allocation can fail here; answer without allocating much.
    HttpResponse r;
    r.status = 500;
    return r;
  }
}

}  // namespace pkmd::web
