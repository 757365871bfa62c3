// SPDX-License-Identifier: Apache-2.0
// pkm-web's admission and routing decision (web/http_policy.hpp): every rule, traversal
// attempts of every kind, oversized and malformed requests, the token and Host checks, the
// command body's validation and the security headers.
#include "pkmd/web/http_policy.hpp"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace pkmd::web {
namespace {

constexpr const char* kToken = "s3cret-token-0123456789";

AssetState all_assets() {
  AssetState a;
  for (std::size_t i = 0; i < kAssets.size(); ++i) {
    a.present[i] = true;
    a.etag[i] = "\"etag" + std::to_string(i) + "\"";
  }
  return a;
}

Policy read_only() { return Policy{}; }

Policy with_commands() {
  Policy p;
  p.commands_enabled = true;
  p.token = kToken;
  return p;
}

HttpRequest get(std::string target, std::string host = "127.0.0.1:8080") {
  HttpRequest r;
  r.method = "GET";
  r.target = std::move(target);
  r.headers.push_back({"Host", std::move(host)});
  return r;
}

HttpRequest command(std::string body, std::string token = kToken) {
  HttpRequest r;
  r.method = "POST";
  r.target = "/api/command";
  r.headers.push_back({"Host", "127.0.0.1:8080"});
  r.headers.push_back({"Content-Type", "application/json"});
  if (!token.empty()) r.headers.push_back({"Authorization", "Bearer " + token});
  r.body = std::move(body);
  return r;
}

HttpResponse decide_ro(const HttpRequest& r) { return decide(r, read_only(), all_assets()); }
HttpResponse decide_cmd(const HttpRequest& r) { return decide(r, with_commands(), all_assets()); }

void expect_security_headers(const HttpResponse& r) {
  EXPECT_NE(r.header("Content-Security-Policy").find("default-src 'self'"), std::string::npos) << r.status;
  EXPECT_EQ(r.header("X-Content-Type-Options"), "nosniff");
  EXPECT_EQ(r.header("X-Frame-Options"), "DENY");
  EXPECT_NE(r.header("Content-Security-Policy").find("frame-ancestors 'none'"), std::string::npos);
  EXPECT_EQ(r.header("Referrer-Policy"), "no-referrer");
  for (const Header& h : r.headers) EXPECT_NE(h.name.rfind("Access-Control-", 0), 0U) << "no CORS, ever: " << h.name;
}

// ---- the page and the assets --------------------------------------------------------------

TEST(WebPolicy, ServesThePageAndEveryAssetOfTheTable) {
  for (std::size_t i = 0; i < kAssets.size(); ++i) {
    const HttpResponse r = decide_ro(get(std::string(kAssets[i].url)));
    EXPECT_EQ(r.status, 200) << kAssets[i].url;
    EXPECT_EQ(r.route, Route::asset);
    EXPECT_EQ(r.asset, i);
    EXPECT_EQ(r.header("Content-Type"), kAssets[i].content_type);
    EXPECT_EQ(r.header("ETag"), "\"etag" + std::to_string(i) + "\"");
    EXPECT_EQ(r.header("Cache-Control"), "no-cache");
    expect_security_headers(r);
  }
  HttpRequest head = get("/assets/pkm-web.js");
  head.method = "HEAD";
  EXPECT_EQ(decide_ro(head).route, Route::asset);
}

TEST(WebPolicy, TheAssetTableNamesNoPathThatCouldLeaveItsDirectory) {
  for (const AssetSpec& a : kAssets) {
    EXPECT_EQ(a.file.find(".."), std::string_view::npos) << a.file;
    EXPECT_NE(a.file.front(), '/') << a.file;
    EXPECT_EQ(a.url.find('%'), std::string_view::npos);
  }
}

TEST(WebPolicy, AQueryIsIgnoredForRoutingAndAMatchingEtagIs304) {
  EXPECT_EQ(decide_ro(get("/assets/pkm-web.css?v=3")).route, Route::asset);
  HttpRequest r = get("/assets/pkm-web.css");
  r.headers.push_back({"If-None-Match", "\"etag2\""});
  const HttpResponse d = decide_ro(r);
  EXPECT_EQ(d.status, 304);
  EXPECT_EQ(d.route, Route::none);
  EXPECT_TRUE(d.body.empty());
}

TEST(WebPolicy, AnAssetNotInstalledIs404) {
  AssetState a = all_assets();
  a.present[3] = false;  // three.min.js
  const HttpResponse r = decide(get("/assets/three.min.js"), read_only(), a);
  EXPECT_EQ(r.status, 404);
  EXPECT_EQ(r.route, Route::none);
}

TEST(WebPolicy, TraversalAttemptsNeverReachAnAsset) {
  // Each is 400 (malformed target) or 404 (not a table entry); none is served.
  const std::vector<std::string> attempts = {
      "/assets/../../etc/passwd",
      "/assets/..%2f..%2fetc%2fpasswd",
      "/assets/%2e%2e/%2e%2e/etc/passwd",
      "/assets/%252e%252e/etc/passwd",  // double-encoded
      "//etc/passwd",
      "/../etc/passwd",
      "/assets//pkm-web.js",
      "/assets/./pkm-web.js",
      "/assets/pkm-web.js/",
      "/assets/pkm-web.js/..",
      "/assets/PKM-WEB.JS",
      "/assets/pkm-web.js%00.png",
      "/assets/three/three.min.js",
      "/assets/dygraphs/dygraph.min.js",
      "/index.html",
      "/web/index.html",
      "/assets/",
      "/assets",
      "/%2f",
      "/assets/%c0%ae%c0%ae/etc/passwd",  // overlong UTF-8 '.'
      "/assets/..\\..\\etc\\passwd",
      "/assets\\pkm-web.js",
      std::string("/assets/pkm-web.js\0", 19),
      std::string("/\0", 2),
      "/assets/pkm-web.js\r\nX: y",
      "/assets/pkm-web.js#frag",
      "http://127.0.0.1:8080/assets/pkm-web.js",
      "*",
      "",
      "assets/pkm-web.js",
      "/assets/pkm-web.js\xff",
      "/ass ets/pkm-web.js",
  };
  for (const std::string& t : attempts) {
    const HttpResponse r = decide_ro(get(t));
    EXPECT_NE(r.route, Route::asset) << "served: " << t;
    EXPECT_TRUE(r.status == 400 || r.status == 404) << t << " -> " << r.status;
    expect_security_headers(r);
  }
}

TEST(WebPolicy, OverlongTargetIs414) {
  EXPECT_EQ(decide_ro(get("/" + std::string(kMaxTargetBytes, 'a'))).status, 414);
  EXPECT_EQ(decide_ro(get("/" + std::string(kMaxTargetBytes - 1, 'a'))).status, 404);
}

TEST(WebPolicy, UnknownPathsAre404AndWrongMethods405) {
  EXPECT_EQ(decide_ro(get("/nothing")).status, 404);
  EXPECT_EQ(decide_ro(get("/api")).status, 404);
  EXPECT_EQ(decide_ro(get("/api/streams")).status, 404);
  EXPECT_EQ(decide_ro(get("/API/STREAM")).status, 404);
  for (const char* m : {"POST", "PUT", "DELETE", "PATCH", "OPTIONS", "TRACE"}) {
    HttpRequest r = get("/");
    r.method = m;
    const HttpResponse d = decide_ro(r);
    EXPECT_EQ(d.status, 405) << m;
    EXPECT_EQ(d.header("Allow"), "GET, HEAD");
  }
  HttpRequest s = get("/api/stream");
  s.method = "HEAD";
  EXPECT_EQ(decide_ro(s).status, 405);
  EXPECT_EQ(decide_ro(get("/api/command")).status, 405);
  EXPECT_EQ(decide_ro(get("/api/command")).header("Allow"), "POST");
  // CORS preflight: no Access-Control-* answer (so a foreign page cannot send a command).
  HttpRequest o = get("/api/command");
  o.method = "OPTIONS";
  o.headers.push_back({"Origin", "http://evil.example"});
  o.headers.push_back({"Access-Control-Request-Method", "POST"});
  const HttpResponse od = decide_ro(o);
  EXPECT_EQ(od.status, 405);
  expect_security_headers(od);
}

TEST(WebPolicy, MalformedMethodsAre400) {
  for (const std::string& m :
       std::vector<std::string>{"", "get", "G ET", "GE\x01T", "ABCDEFGHIJKLMNOPQ", std::string("G\0T", 3)}) {
    HttpRequest r = get("/");
    r.method = m;
    EXPECT_EQ(decide_ro(r).status, 400) << m;
  }
}

TEST(WebPolicy, TheStreamAndTheStatusRoutes) {
  const HttpResponse s = decide_ro(get("/api/stream"));
  EXPECT_EQ(s.status, 200);
  EXPECT_EQ(s.route, Route::stream);
  EXPECT_EQ(s.header("Content-Type"), "text/event-stream");
  EXPECT_EQ(s.header("Cache-Control"), "no-store");
  expect_security_headers(s);
  const HttpResponse st = decide_ro(get("/api/status"));
  EXPECT_EQ(st.route, Route::status);
  EXPECT_EQ(st.header("Cache-Control"), "no-store");
  EXPECT_EQ(st.header("Content-Type"), "application/json");
}

// ---- Host (DNS rebinding) -----------------------------------------------------------------

TEST(WebPolicy, HostMustBeLoopbackOrTheListenAddressWhateverThePort) {
  for (const char* h :
       {"127.0.0.1:8080", "127.0.0.1", "localhost", "LOCALHOST:9000", "localhost:1", "[::1]:8080", "[::1]"})
    EXPECT_EQ(decide_ro(get("/", h)).status, 200) << h;
  for (const char* h : {"evil.example", "evil.example:8080", "127.0.0.1.evil.example", "localhost.evil.example",
                        "192.168.1.10:8080", "0.0.0.0:8080", "127.0.0.2:8080", "[::2]:8080"})
    EXPECT_EQ(decide_ro(get("/", h)).status, 403) << h;
  Policy p;
  p.extra_hosts = {"127.0.0.2"};
  EXPECT_EQ(decide(get("/", "127.0.0.2:8080"), p, all_assets()).status, 200);
}

TEST(WebPolicy, MalformedOrMissingOrDoubleHostIs400) {
  for (const char* h : {"", "127.0.0.1:", "127.0.0.1:80a", "127.0.0.1:123456", "[::1", "[]:80", "a b", "a:1:2",
                        "[::1]x", "[::g]:80", "user@localhost"})
    EXPECT_EQ(decide_ro(get("/", h)).status, 400) << h;
  HttpRequest none = get("/");
  none.headers.clear();
  EXPECT_EQ(decide_ro(none).status, 400);
  HttpRequest two = get("/");
  two.headers.push_back({"host", "localhost"});
  EXPECT_EQ(decide_ro(two).status, 400);
}

TEST(WebPolicy, AllowRemoteAcceptsAnyWellFormedHost) {
  Policy p;
  p.allow_remote = true;
  EXPECT_EQ(decide(get("/", "machine.lan:8080"), p, all_assets()).status, 200);
  EXPECT_EQ(decide(get("/", "bad host"), p, all_assets()).status, 400);
}

TEST(WebPolicy, HostIsCheckedBeforeAnythingIsRevealed) {
  // A rebinding page learns nothing, not even which paths exist.
  EXPECT_EQ(decide_ro(get("/nothing", "evil.example")).status, 403);
  EXPECT_EQ(decide_cmd(command(R"({"cmd":"stop"})")).status, 200);
  HttpRequest c = command(R"({"cmd":"stop"})");
  c.headers[0].value = "evil.example";
  EXPECT_EQ(decide_cmd(c).status, 403);
  EXPECT_EQ(decide_cmd(c).route, Route::none);
}

TEST(WebPolicy, HostOfParsesTheForms) {
  EXPECT_EQ(host_of("LocalHost:80"), "localhost");
  EXPECT_EQ(host_of("[::1]:8080"), "::1");
  EXPECT_EQ(host_of("[::FFFF:127.0.0.1]"), "::ffff:127.0.0.1");
  EXPECT_EQ(host_of("10.0.0.1"), "10.0.0.1");
  EXPECT_EQ(host_of(":80"), "");
  EXPECT_EQ(host_of("a:"), "");
}

// ---- headers, bodies, queries --------------------------------------------------------------

TEST(WebPolicy, ControlBytesInHeadersAre400) {
  HttpRequest r = get("/");
  r.headers.push_back({"X-A", std::string("a\0b", 3)});
  EXPECT_EQ(decide_ro(r).status, 400);
  HttpRequest r2 = get("/");
  r2.headers.push_back({"X-A\r\nInjected", "1"});
  EXPECT_EQ(decide_ro(r2).status, 400);
  HttpRequest r3 = get("/");
  r3.headers.push_back({"", "1"});
  EXPECT_EQ(decide_ro(r3).status, 400);
}

TEST(WebPolicy, BodiesOver4KiBAre413OnEveryRoute) {
  HttpRequest big = command(std::string(kMaxBodyBytes + 1, ' '));
  EXPECT_EQ(decide_cmd(big).status, 413);
  HttpRequest g = get("/");
  g.body.assign(kMaxBodyBytes + 1, 'x');
  EXPECT_EQ(decide_ro(g).status, 413);
  // Exactly the limit is read and judged as JSON (here: whitespace around a valid command).
  std::string body = R"({"cmd":"stop"})";
  body.append(kMaxBodyBytes - body.size(), ' ');
  EXPECT_EQ(decide_cmd(command(body)).status, 200);
}

TEST(WebPolicy, ATokenInAUrlIsRefused) {
  EXPECT_EQ(decide_ro(get("/?token=abc")).status, 400);
  EXPECT_EQ(decide_ro(get("/api/stream?x=1&TOKEN=abc")).status, 400);
  EXPECT_EQ(decide_ro(get("/?v=2")).status, 200);
}

// ---- commands ------------------------------------------------------------------------------

TEST(WebPolicy, CommandsAreRefusedReadOnlyWhateverTheToken) {
  for (const char* b : {R"({"cmd":"stop"})", R"({"cmd":"enable"})"}) {
    const HttpResponse r = decide_ro(command(b));
    EXPECT_EQ(r.status, 403) << b;
    EXPECT_EQ(r.route, Route::none);
    EXPECT_TRUE(r.command.empty());
  }
  Policy no_token;
  no_token.commands_enabled = true;  // enabled but no token: still refused
  EXPECT_EQ(decide(command(R"({"cmd":"stop"})", "x"), no_token, all_assets()).status, 403);
  EXPECT_EQ(decide(command(R"({"cmd":"stop"})", ""), no_token, all_assets()).status, 403);
}

TEST(WebPolicy, CommandsNeedTheExactBearerToken) {
  EXPECT_EQ(decide_cmd(command(R"({"cmd":"stop"})", "")).status, 403);
  EXPECT_EQ(decide_cmd(command(R"({"cmd":"stop"})", "wrong")).status, 403);
  EXPECT_EQ(decide_cmd(command(R"({"cmd":"stop"})", std::string(kToken) + "x")).status, 403);
  EXPECT_EQ(decide_cmd(command(R"({"cmd":"stop"})", std::string(kToken).substr(1))).status, 403);
  HttpRequest basic = command(R"({"cmd":"stop"})", "");
  basic.headers.push_back({"Authorization", std::string("Basic ") + kToken});
  EXPECT_EQ(decide_cmd(basic).status, 403);
  HttpRequest twice = command(R"({"cmd":"stop"})");
  twice.headers.push_back({"Authorization", std::string("Bearer ") + kToken});
  EXPECT_EQ(decide_cmd(twice).status, 403);
  HttpRequest lower = command(R"({"cmd":"stop"})", "");
  lower.headers.push_back({"authorization", std::string("bearer  ") + kToken + " "});
  EXPECT_EQ(decide_cmd(lower).status, 200);
  const HttpResponse ok = decide_cmd(command(R"({"cmd":"stop"})"));
  EXPECT_EQ(ok.status, 200);
  EXPECT_EQ(ok.route, Route::command);
  EXPECT_EQ(ok.command, R"({"cmd":"stop"})");
  EXPECT_EQ(ok.header("Cache-Control"), "no-store");
  expect_security_headers(ok);
}

TEST(WebPolicy, ForeignOriginsAndCrossSiteFetchesAreRefused) {
  HttpRequest evil = command(R"({"cmd":"stop"})");
  evil.headers.push_back({"Origin", "http://evil.example"});
  EXPECT_EQ(decide_cmd(evil).status, 403);
  HttpRequest null_origin = command(R"({"cmd":"stop"})");
  null_origin.headers.push_back({"Origin", "null"});
  EXPECT_EQ(decide_cmd(null_origin).status, 403);
  HttpRequest own = command(R"({"cmd":"stop"})");
  own.headers.push_back({"Origin", "http://127.0.0.1:8080"});
  own.headers.push_back({"Sec-Fetch-Site", "same-origin"});
  EXPECT_EQ(decide_cmd(own).status, 200);
  HttpRequest cross = command(R"({"cmd":"stop"})");
  cross.headers.push_back({"Sec-Fetch-Site", "cross-site"});
  EXPECT_EQ(decide_cmd(cross).status, 403);
}

TEST(WebPolicy, ACommandIsAJsonBody) {
  HttpRequest form = command(R"({"cmd":"stop"})");
  form.headers[1].value = "application/x-www-form-urlencoded";
  EXPECT_EQ(decide_cmd(form).status, 415);
  HttpRequest text = command(R"({"cmd":"stop"})");
  text.headers[1].value = "text/plain";
  EXPECT_EQ(decide_cmd(text).status, 415);
  HttpRequest charset = command(R"({"cmd":"stop"})");
  charset.headers[1].value = "application/json; charset=utf-8";
  EXPECT_EQ(decide_cmd(charset).status, 200);
  HttpRequest none = command(R"({"cmd":"stop"})");
  none.headers.erase(none.headers.begin() + 1);
  EXPECT_EQ(decide_cmd(none).status, 415);
}

TEST(WebPolicy, OnlyTheFiveCommandsPassAndEachIsMadeCanonical) {
  const std::vector<std::pair<std::string, std::string>> ok = {
      {R"({"cmd":"stop"})", R"({"cmd":"stop"})"},
      {R"( { "cmd" : "enable" } )", R"({"cmd":"enable"})"},
      {R"({"cmd":"disable"})", R"({"cmd":"disable"})"},
      {R"({"cmd":"mode","mode":"decoupled"})", R"({"cmd":"mode","mode":"decoupled"})"},
      {R"({"mode":"pid","cmd":"mode"})", R"({"cmd":"mode","mode":"pid"})"},
      {R"({"cmd":"run"})", R"({"cmd":"run","trajectory":"benchmark"})"},
      {R"({"cmd":"run","trajectory":"benchmark"})", R"({"cmd":"run","trajectory":"benchmark"})"},
  };
  for (const auto& [body, canon] : ok) {
    const HttpResponse r = decide_cmd(command(body));
    EXPECT_EQ(r.status, 200) << body << ": " << r.body;
    EXPECT_EQ(r.command, canon);
  }
  const std::vector<std::string> bad = {
      "",
      "null",
      "[]",
      R"("stop")",
      "{}",
      R"({"cmd":"move","pose":[0,0,0.8,0,0,0]})",
      R"({"cmd":"home"})",
      R"({"cmd":"reload"})",
      R"({"cmd":"record","action":"start","file":"/tmp/x.csv"})",
      R"({"cmd":"run","file":"/etc/passwd"})",
      R"({"cmd":"run","trajectory":"other"})",
      R"({"cmd":"subscribe"})",
      R"({"cmd":"status"})",
      R"({"cmd":"STOP"})",
      R"({"cmd":"stop","id":1})",
      R"({"cmd":"stop","extra":"x"})",
      R"({"cmd":"stop","cmd":"enable"})",
      R"({"cmd":"stop"} {"cmd":"enable"})",
      R"({"cmd":"stop"}x)",
      R"({"cmd":"mode","mode":"fast"})",
      R"({"cmd":"mode"})",
      R"({"cmd":"mode","mode":1})",
      R"({"cmd":["stop"]})",
      R"({"cmd":{"a":"stop"}})",
      R"({"cmd":null})",
      R"({"cmd":true})",
      R"({"cmd":"st\u0000op"})",
      "{\"cmd\":\"st\xff\"}",
      R"({"cmd":"stop")",
      std::string(2000, '[') + std::string(2000, ']'),
      "{\"cmd\":\"stop\"}\n{\"cmd\":\"run\"}",
  };
  for (const std::string& body : bad) {
    const HttpResponse r = decide_cmd(command(body));
    EXPECT_EQ(r.status, 400) << body;
    EXPECT_EQ(r.route, Route::none) << body;
    EXPECT_TRUE(r.command.empty()) << body;
    const auto j = nlohmann::json::parse(r.body, nullptr, false);
    ASSERT_TRUE(j.is_object()) << r.body;
    EXPECT_FALSE(j.value("ok", true));
  }
}

TEST(WebPolicy, ErrorBodiesAreJsonInPkmdsReplyShape) {
  const HttpResponse r = decide_ro(get("/nothing"));
  const auto j = nlohmann::json::parse(r.body);
  EXPECT_FALSE(j["ok"].get<bool>());
  EXPECT_EQ(j["error"]["code"], "not_found");
  EXPECT_EQ(r.header("Content-Type"), "application/json");
  EXPECT_EQ(r.header("Cache-Control"), "no-store");
}

TEST(WebPolicy, TokenEqualIsExact) {
  EXPECT_TRUE(token_equal("abc", "abc"));
  EXPECT_FALSE(token_equal("abc", "abd"));
  EXPECT_FALSE(token_equal("abc", "ab"));
  EXPECT_FALSE(token_equal("abc", "abcd"));
  EXPECT_FALSE(token_equal("abc", std::string("abc\0", 4)));
  EXPECT_FALSE(token_equal("", ""));  // no token: nothing matches
  EXPECT_FALSE(token_equal("", "x"));
}

}  // namespace
}  // namespace pkmd::web
