// SPDX-License-Identifier: Apache-2.0
#pragma once
// pkm-web's admission and routing decision as one pure function: a request (method, raw
// target, headers, body) and the server's fixed policy in, a response out. No I/O, no clock,
// no allocation limits beyond the inputs' own sizes; total (noexcept: any byte string gives a
// response, which is what tests/fuzz/fuzz_web_request checks).
//
// The server (web/server.hpp) only carries out what the decision says: it sends the response
// as it is, or, for the routes it alone can finish (the event stream, pkmd's status, a
// command), does that with the headers the decision chose.
//
// Security properties, each by construction:
//   - No part of a URL ever reaches the file system: the page and its assets are a fixed
//     table of exact paths (kAssets) whose bytes were loaded at start-up. Anything else is 404.
//   - DNS rebinding: unless remote access was allowed, the Host header must name a loopback
//     name (localhost, 127.0.0.1, [::1]) or the listen address; its port is not compared
//     (an SSH tunnel maps ports).
//   - Commands need --allow-commands, `Authorization: Bearer <token>` (compared in constant
//     time), a JSON body of one of five commands, and no foreign Origin. No CORS: no
//     Access-Control-* header is ever sent, so another site's page cannot read a reply, nor
//     send the Authorization header at all.
//   - Every response carries the security headers (security_headers()).
#include <array>
#include <cstddef>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace pkmd::web {

// ---- limits -------------------------------------------------------------------------------

inline constexpr std::size_t kMaxBodyBytes = 4096;    // a request body [bytes]; over it: 413
inline constexpr std::size_t kMaxTargetBytes = 2048;  // the request target [bytes]; over it: 414
inline constexpr std::size_t kMaxTokenBytes = 4096;   // the token file [bytes]
inline constexpr std::size_t kMinTokenChars = 16;     // a shorter token is refused at start-up
inline constexpr std::size_t kMaxMethodBytes = 16;    // an HTTP method token [bytes]

// ---- the request and the response ----------------------------------------------------------

struct Header {
  std::string name;
  std::string value;
  bool operator==(const Header&) const = default;
};

struct HttpRequest {
  std::string method;           // as sent ("GET", ...)
  std::string target;           // the raw request target, undecoded ("/assets/x.js?v=1")
  std::vector<Header> headers;  // as sent, in order, names in any case, duplicates kept
  std::string body;             // the body as received (the server stops reading at the limit)
};

// What the server must do beyond sending the response.
enum class Route {
  none,     // send the response as it is (an error, a 304, a 405, ...)
  asset,    // send the asset `asset` (index into kAssets) as the body
  stream,   // open the event stream (text/event-stream) with these headers
  status,   // send pkmd's last status reply
  command,  // send `command` to pkmd and answer its reply
};

struct HttpResponse {
  int status = 500;
  std::vector<Header> headers;  // every header to send (the security headers included)
  std::string body;             // Route::none: the body (short, text/plain or JSON)
  Route route = Route::none;
  std::size_t asset = 0;  // Route::asset: index into kAssets
  std::string command;    // Route::command: the canonical pkmd request, one JSON object
                          // without "id" and without '\n' (e.g. {"cmd":"stop"})

  // The value of the first header `name` (case-insensitive), or "" when absent.
  std::string header(std::string_view name) const;
};

// ---- the fixed asset table ------------------------------------------------------------------

enum class AssetRoot {
  assets,  // --assets DIR (the page's own files: web/ in the source, share/pkmd/web installed)
  js       // --js-dir DIR (Debian's /usr/share/javascript)
};

struct AssetSpec {
  std::string_view url;           // exact request path
  AssetRoot root;                 // which directory it is read from at start-up
  std::string_view file;          // its path below that directory (a constant: never a URL)
  std::string_view content_type;  // as sent
  bool required;                  // start-up fails without it (the page's own files)
};

inline constexpr std::array<AssetSpec, 6> kAssets = {{
    {"/", AssetRoot::assets, "index.html", "text/html; charset=utf-8", true},
    {"/assets/pkm-web.js", AssetRoot::assets, "pkm-web.js", "text/javascript; charset=utf-8", true},
    {"/assets/pkm-web.css", AssetRoot::assets, "pkm-web.css", "text/css; charset=utf-8", true},
    {"/assets/three.min.js", AssetRoot::js, "three/three.min.js", "text/javascript; charset=utf-8", false},
    {"/assets/dygraph.min.js", AssetRoot::js, "dygraphs/dygraph.min.js", "text/javascript; charset=utf-8", false},
    {"/assets/dygraph.min.css", AssetRoot::js, "dygraphs/dygraph.min.css", "text/css; charset=utf-8", false},
}};

// Which assets were loaded and their entity tags (the bytes themselves stay with the server).
struct AssetState {
  std::array<bool, kAssets.size()> present{};
  std::array<std::string, kAssets.size()> etag{};  // quoted, e.g. "\"1f3a...\""
};

// ---- the policy -----------------------------------------------------------------------------

struct Policy {
  // Host names (lower case, IPv6 without brackets) a request's Host header may name besides
  // localhost, 127.0.0.1 and ::1: the listen address's host.
  std::vector<std::string> extra_hosts;
  bool allow_remote = false;      // --allow-remote: any Host is accepted
  bool commands_enabled = false;  // --allow-commands (with a token)
  std::string token;              // the bearer token (empty: every command refused)
};

// The whole decision. Never throws; any input gives a complete response.
HttpResponse decide(const HttpRequest& req, const Policy& policy, const AssetState& assets) noexcept;

// ---- the pieces, public for their tests ----------------------------------------------------

// The headers every response carries (CSP default-src 'self', nosniff, no framing, no
// referrer, same-origin resource policy). Cache-Control is added per route.
const std::vector<Header>& security_headers();

// Constant-time comparison: the time depends only on expected.size(), never on where the
// strings differ nor on given's length.
bool token_equal(std::string_view expected, std::string_view given) noexcept;

// The host part of a Host header value, lower case, IPv6 without its brackets; "" when the
// value is not `host[:port]` (port 1..5 digits) or `[v6][:port]`.
std::string host_of(std::string_view host_header);

// True when a Host header's host may reach this server under `policy`.
bool host_allowed(std::string_view host_header, const Policy& policy);

// The command body (JSON) checked and made canonical: {"cmd":"stop"|"enable"|"disable"},
// {"cmd":"mode","mode":"pid"|"feedforward"|"decoupled"}, {"cmd":"run"} or
// {"cmd":"run","trajectory":"benchmark"}. first: the canonical pkmd request (empty when
// refused), second: why it was refused.
std::pair<std::string, std::string> canonical_command(std::string_view body);

}  // namespace pkmd::web
