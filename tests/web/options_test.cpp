// SPDX-License-Identifier: Apache-2.0
// pkm-web's start-up checks (web/options.hpp): the listen address and the token file.
#include "pkmd/web/options.hpp"

#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <string>

#include "pkmd/common/unique_fd.hpp"
#include "pkmd/web/http_policy.hpp"
#include "temp_dir.hpp"

namespace pkmd::web {
namespace {

using pkmd::test::TempDir;

TEST(WebListen, LoopbackAddressesAreLoopback) {
  for (const char* t :
       {"127.0.0.1:8080", "127.0.0.1:0", "127.1.2.3:80", "localhost:8080", "[::1]:8080", "[::ffff:127.0.0.1]:8080"}) {
    const ListenParse p = parse_listen(t);
    ASSERT_TRUE(p.ok) << t << ": " << p.error;
    EXPECT_TRUE(p.address.loopback) << t;
  }
  const ListenParse v6 = parse_listen("[::1]:8080");
  EXPECT_TRUE(v6.address.ipv6);
  EXPECT_EQ(v6.address.host, "::1");
  EXPECT_EQ(v6.address.url(8080), "http://[::1]:8080/");
  EXPECT_EQ(parse_listen("localhost:81").address.host, "127.0.0.1");
  EXPECT_EQ(parse_listen("127.0.0.1:0").address.url(4242), "http://127.0.0.1:4242/");
}

TEST(WebListen, AnyOrLanAddressesAreNotLoopback) {
  for (const char* t : {"0.0.0.0:8080", "[::]:8080", "192.168.1.10:8080", "10.0.0.1:80", "[fe80::1]:80",
                        "[::ffff:10.0.0.1]:80", "128.0.0.1:80"}) {
    const ListenParse p = parse_listen(t);
    ASSERT_TRUE(p.ok) << t << ": " << p.error;
    EXPECT_FALSE(p.address.loopback) << t;
  }
}

TEST(WebListen, MalformedAddressesAreRefusedWithAReason) {
  for (const char* t :
       {"", "8080", "127.0.0.1", "127.0.0.1:", ":8080", "127.0.0.1:65536", "127.0.0.1:-1", "127.0.0.1:80x",
        "example.com:80", "::1:8080", "[::1:8080", "[zz]:80", "127.0.0.1:1234567", "256.0.0.1:80"}) {
    const ListenParse p = parse_listen(t);
    EXPECT_FALSE(p.ok) << t;
    EXPECT_FALSE(p.error.empty()) << t;
  }
}

class WebToken : public ::testing::Test {
 protected:
  std::string write(const std::string& text, mode_t mode) {
    const std::string p = dir_.write("token", text);
    EXPECT_EQ(::chmod(p.c_str(), mode), 0);
    return p;
  }
  TempDir dir_{"pkm-web-token"};
};

TEST_F(WebToken, APrivateFileGivesItsFirstLine) {
  const TokenRead t = read_token_file(write("abcdefghijklmnopqrstuvwx\n", 0600));
  ASSERT_TRUE(t.ok) << t.error;
  EXPECT_EQ(t.token, "abcdefghijklmnopqrstuvwx");
  EXPECT_TRUE(read_token_file(write("abcdefghijklmnopqrstuvwx\r\n", 0640)).ok);
  EXPECT_TRUE(read_token_file(write("abcdefghijklmnop", 0400)).ok);
}

TEST_F(WebToken, AFileOthersCanReachIsRefused) {
  for (const mode_t m : {0644, 0604, 0602, 0601, 0666}) {
    const TokenRead t = read_token_file(write("abcdefghijklmnopqrstuvwx\n", m));
    EXPECT_FALSE(t.ok) << std::oct << m;
    EXPECT_NE(t.error.find("others"), std::string::npos) << t.error;
    EXPECT_EQ(t.error.find("abcdefghijklmnop"), std::string::npos) << "the token must not be echoed";
  }
}

TEST_F(WebToken, ShortEmptyMultiLineOversizedOrBinaryTokensAreRefused) {
  EXPECT_FALSE(read_token_file(write("", 0600)).ok);
  EXPECT_FALSE(read_token_file(write("\n", 0600)).ok);
  EXPECT_FALSE(read_token_file(write("short", 0600)).ok);
  EXPECT_FALSE(read_token_file(write("abcdefghijklmnop\nqrstuvwx", 0600)).ok);
  EXPECT_FALSE(read_token_file(write("abcdefgh ijklmnopq", 0600)).ok);
  EXPECT_FALSE(read_token_file(write(std::string("abcdefghijklmnop\0q", 18), 0600)).ok);
  EXPECT_FALSE(read_token_file(write("abcdefghijklmnop\xc3\xa9", 0600)).ok);
  EXPECT_FALSE(read_token_file(write(std::string(kMaxTokenBytes + 1, 'a'), 0600)).ok);
  EXPECT_TRUE(read_token_file(write(std::string(kMaxTokenBytes, 'a'), 0600)).ok);
}

TEST_F(WebToken, OnlyARegularFileIsAccepted) {
  EXPECT_FALSE(read_token_file(dir_.file("missing")).ok);
  EXPECT_FALSE(read_token_file(dir_.path()).ok);  // a directory
  EXPECT_FALSE(read_token_file("/dev/null").ok);  // a device
  const std::string fifo = dir_.file("fifo");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const TokenRead f = read_token_file(fifo);  // must not block waiting for a writer
  EXPECT_FALSE(f.ok);
  EXPECT_NE(f.error.find("regular"), std::string::npos) << f.error;
  // A symlink to a private file is followed (systemd's credentials); the file is what counts.
  const std::string target = write("abcdefghijklmnopqrstuvwx", 0600);
  const std::string link = dir_.file("link");
  ASSERT_EQ(::symlink(target.c_str(), link.c_str()), 0);
  EXPECT_TRUE(read_token_file(link).ok);
  ASSERT_EQ(::chmod(target.c_str(), 0644), 0);
  EXPECT_FALSE(read_token_file(link).ok);
  // A Unix socket.
  const std::string sock = dir_.file("sock");
  UniqueFd s(::socket(AF_UNIX, SOCK_STREAM, 0));
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::snprintf(a.sun_path, sizeof a.sun_path, "%s", sock.c_str());
  ASSERT_EQ(::bind(s.get(), reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  EXPECT_FALSE(read_token_file(sock).ok);
}

}  // namespace
}  // namespace pkmd::web
