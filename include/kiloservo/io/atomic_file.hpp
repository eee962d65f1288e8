// SPDX-License-Identifier: MIT
// AtomicFile: an output file that appears whole or not at all.
//
// Writes go to a temporary file beside the target ("NAME.tmp-XXXXXX"); commit() flushes it and
// renames it over the target. If commit() is never called, or fails, the temporary is removed
// and the target is left as it was: a failed command leaves no half-written output.
#pragma once

#include <cstdio>
#include <string>
#include <string_view>

#include "kiloservo/core/expected.hpp"

namespace kiloservo::io {

class AtomicFile {
 public:
  static Expected<AtomicFile> create(const std::string& path);
  AtomicFile(AtomicFile&& other) noexcept;
  AtomicFile& operator=(AtomicFile&&) = delete;
  AtomicFile(const AtomicFile&) = delete;
  ~AtomicFile();

  [[nodiscard]] std::FILE* stream() const noexcept { return file_; }
  [[nodiscard]] const std::string& temp_path() const noexcept { return temp_path_; }
  Expected<void> commit();

 private:
  AtomicFile(std::string path, std::string temp_path, std::FILE* file)
      : path_(std::move(path)), temp_path_(std::move(temp_path)), file_(file) {}
  std::string path_;
  std::string temp_path_;
  std::FILE* file_ = nullptr;
};

// Writes `content` to `path` atomically.
Expected<void> write_file_atomically(const std::string& path, std::string_view content);

}  // namespace kiloservo::io
