// SPDX-License-Identifier: MIT
// Expected<T>: the result of every set-up call that validates outside input.
//
// Either a value or an Error. An Error holds every violation found, not only the first, each a
// one-line message that names the input, the value and the rule:
//   "config.toml: camera.width_px = 0: must be in [8, 8192]"
// GCC 12 in C++20 has no std::expected; this is the small subset kiloservo uses, with the same
// member names so it can become std::expected later. Not for the per-frame path (it allocates).
#pragma once

#include <cassert>
#include <string>
#include <utility>
#include <variant>
#include <vector>

namespace kiloservo {

class Error {
 public:
  Error() = default;
  explicit Error(std::string message) { messages_.push_back(std::move(message)); }

  void add(std::string message) { messages_.push_back(std::move(message)); }
  void merge(const Error& other) {
    messages_.insert(messages_.end(), other.messages_.begin(), other.messages_.end());
  }
  [[nodiscard]] bool empty() const noexcept { return messages_.empty(); }
  [[nodiscard]] const std::vector<std::string>& messages() const noexcept { return messages_; }
  // All violations, one per line.
  [[nodiscard]] std::string what() const {
    std::string out;
    for (const auto& m : messages_) {
      if (!out.empty()) out += '\n';
      out += m;
    }
    return out;
  }

 private:
  std::vector<std::string> messages_;
};

template <typename T>
class [[nodiscard]] Expected {
 public:
  Expected(T value) : state_(std::move(value)) {}     // NOLINT: implicit by design
  Expected(Error error) : state_(std::move(error)) {  // NOLINT: implicit by design
    assert(!std::get<Error>(state_).empty());
  }

  [[nodiscard]] bool has_value() const noexcept { return state_.index() == 0; }
  explicit operator bool() const noexcept { return has_value(); }

  T& value() & { return std::get<T>(state_); }
  const T& value() const& { return std::get<T>(state_); }
  T&& value() && { return std::get<T>(std::move(state_)); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }

  [[nodiscard]] const Error& error() const { return std::get<Error>(state_); }

 private:
  std::variant<T, Error> state_;
};

template <>
class [[nodiscard]] Expected<void> {
 public:
  Expected() = default;
  Expected(Error error) : error_(std::move(error)) {}  // NOLINT: implicit by design
  [[nodiscard]] bool has_value() const noexcept { return error_.empty(); }
  explicit operator bool() const noexcept { return has_value(); }
  [[nodiscard]] const Error& error() const { return error_; }

 private:
  Error error_;
};

// Ends an Expected<void>-returning validation: success when nothing was collected.
inline Expected<void> to_expected(Error errors) {
  if (errors.empty()) return {};
  return errors;
}

}  // namespace kiloservo
