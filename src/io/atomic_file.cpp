// SPDX-License-Identifier: MIT
#include "kiloservo/io/atomic_file.hpp"

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <vector>

#include <sys/stat.h>
#include <unistd.h>

namespace kiloservo::io {

Expected<AtomicFile> AtomicFile::create(const std::string& path) {
  if (path.empty()) return Error("output file: the name is empty");
  std::string pattern = path + ".tmp-XXXXXX";
  std::vector<char> buffer(pattern.begin(), pattern.end());
  buffer.push_back('\0');
  const int fd = ::mkstemp(buffer.data());
  if (fd < 0) {
    return Error(path + ": cannot create the output file: " + std::strerror(errno));
  }
  ::fchmod(fd, 0644);  // mkstemp makes 0600; an output file is an ordinary file
  std::FILE* file = ::fdopen(fd, "wb");
  if (file == nullptr) {
    ::close(fd);
    ::unlink(buffer.data());
    return Error(path + ": cannot open the output file: " + std::strerror(errno));
  }
  return AtomicFile(path, std::string(buffer.data()), file);
}

AtomicFile::AtomicFile(AtomicFile&& other) noexcept
    : path_(std::move(other.path_)), temp_path_(std::move(other.temp_path_)), file_(other.file_) {
  other.file_ = nullptr;
  other.temp_path_.clear();
}

AtomicFile::~AtomicFile() {
  if (file_ != nullptr) std::fclose(file_);
  if (!temp_path_.empty()) ::unlink(temp_path_.c_str());
}

Expected<void> AtomicFile::commit() {
  if (file_ == nullptr) return Error(path_ + ": the output file was already closed");
  const bool write_ok = std::ferror(file_) == 0 && std::fflush(file_) == 0;
  const bool close_ok = std::fclose(file_) == 0;
  file_ = nullptr;
  if (!write_ok || !close_ok) {
    return Error(path_ + ": writing failed: " + std::strerror(errno));
  }
  if (std::rename(temp_path_.c_str(), path_.c_str()) != 0) {
    return Error(path_ + ": cannot replace the output file: " + std::strerror(errno));
  }
  temp_path_.clear();
  return {};
}

Expected<void> write_file_atomically(const std::string& path, std::string_view content) {
  auto file = AtomicFile::create(path);
  if (!file) return file.error();
  if (std::fwrite(content.data(), 1, content.size(), file->stream()) != content.size()) {
    return Error(path + ": writing failed: " + std::strerror(errno));
  }
  return file->commit();
}

}  // namespace kiloservo::io
