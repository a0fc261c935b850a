#include <gtest/gtest.h>

#include <filesystem>

#include "stiffscope/recordings/atomic_file.hpp"

namespace fs = std::filesystem;
using namespace stiffscope::recordings;

TEST(AtomicFile, WritesAndReadsBack) {
  fs::path dir = fs::temp_directory_path() / "stiffscope_atomic_test";
  fs::create_directories(dir);
  write_file_atomically(dir / "a.json", "{\"x\":1}");
  EXPECT_EQ(read_text_file(dir / "a.json"), "{\"x\":1}");
  write_file_atomically(dir / "a.json", "{\"x\":2}");
  EXPECT_EQ(read_text_file(dir / "a.json"), "{\"x\":2}");
  // No temporary file is left behind.
  int n = 0;
  for (auto& e : fs::directory_iterator(dir)) { (void)e; ++n; }
  EXPECT_EQ(n, 1);
  fs::remove_all(dir);
}

TEST(AtomicFile, MissingFolderIsANamedError) {
  try {
    write_file_atomically("/nonexistent_folder_xyz/out.json", "x");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent_folder_xyz"), std::string::npos);
  }
  EXPECT_THROW(read_text_file("/nonexistent_folder_xyz/in.json"), std::runtime_error);
}
