// SHA-256 against the FIPS 180-2 test vectors and against coreutils' sha256sum (a second implementation).
#include <gtest/gtest.h>

#include <opencv2/core.hpp>

#include "session_fixture.hpp"

using namespace stiffscope::test;

TEST(Sha256, Fips180Vectors) {
  EXPECT_EQ(sha256_hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(sha256_hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(sha256_hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(sha256_hex(std::string(1000000, 'a')), "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

TEST(Sha256, FileDigestMatchesCoreutils) {
  const fs::path d = fresh_dir("sha256");
  std::string bytes(300001, '\0');  // more than one read block, not a multiple of it
  cv::RNG rng(5);
  for (char& c : bytes) c = static_cast<char>(rng.uniform(0, 256));
  write_text(d / "blob.bin", bytes);
  const std::string out = coreutils_sha256(d / "blob.bin");
  ASSERT_EQ(out.size(), 64u);
  EXPECT_EQ(sha256_file(d / "blob.bin"), out);
  EXPECT_EQ(sha256_hex(bytes), out);
  EXPECT_TRUE(is_sha256_hex(out));
  EXPECT_FALSE(is_sha256_hex(out.substr(1)));
  EXPECT_FALSE(is_sha256_hex(std::string(64, 'A')));
  EXPECT_THROW(sha256_file(d / "missing.bin"), std::runtime_error);
  EXPECT_THROW(sha256_file(d), std::runtime_error);  // a folder
  fs::remove_all(d);
}
