// Status and StatusOr: the one error type for expected failures in lodsmith (bad input, limits,
// cancellation, I/O). Broken invariants are asserts, not Status. Modelled on absl/Draco.
#pragma once

#include <cassert>
#include <optional>
#include <string>
#include <utility>

namespace lodsmith {

enum class StatusCode {
  kOk = 0,
  kInvalidArgument,    // the input is malformed or inconsistent
  kNotFound,           // a referenced file or object does not exist
  kOutOfRange,         // an index or value is outside what the input allows
  kResourceExhausted,  // a configured limit (size, count, memory) would be exceeded
  kUnimplemented,      // a valid input uses a feature lodsmith does not support
  kCancelled,          // the caller's cancel token fired
  kPermissionDenied,   // a path or URI outside the asset bundle
  kInternal,           // a third-party library failed in an unexpected way
  kIoError,            // reading or writing a file failed
};

const char* StatusCodeName(StatusCode code);

// `text` with every byte sequence that is not UTF-8 replaced by U+FFFD: names and messages from
// files (OBJ/MTL/PLY are free bytes) travel into JSON reports, glTF and protobuf strings, which
// all require UTF-8. Valid text comes back unchanged.
std::string ValidUtf8(std::string text);

class [[nodiscard]] Status {
 public:
  Status() = default;
  // Messages are kept valid UTF-8 (they name things from user files).
  Status(StatusCode code, std::string message) : code_(code), message_(ValidUtf8(std::move(message))) {}

  static Status Ok() { return Status(); }
  bool ok() const { return code_ == StatusCode::kOk; }
  StatusCode code() const { return code_; }
  const std::string& message() const { return message_; }
  // "INVALID_ARGUMENT: message"
  std::string ToString() const;
  // Returns a copy with `context + ": "` put before the message (for naming the file).
  Status WithContext(const std::string& context) const {
    return ok() ? *this : Status(code_, context + ": " + message_);
  }

 private:
  StatusCode code_ = StatusCode::kOk;
  std::string message_;
};

inline Status InvalidArgument(std::string m) { return {StatusCode::kInvalidArgument, std::move(m)}; }
inline Status NotFound(std::string m) { return {StatusCode::kNotFound, std::move(m)}; }
inline Status OutOfRange(std::string m) { return {StatusCode::kOutOfRange, std::move(m)}; }
inline Status ResourceExhausted(std::string m) { return {StatusCode::kResourceExhausted, std::move(m)}; }
inline Status Unimplemented(std::string m) { return {StatusCode::kUnimplemented, std::move(m)}; }
inline Status Cancelled(std::string m) { return {StatusCode::kCancelled, std::move(m)}; }
inline Status PermissionDenied(std::string m) { return {StatusCode::kPermissionDenied, std::move(m)}; }
inline Status Internal(std::string m) { return {StatusCode::kInternal, std::move(m)}; }
inline Status IoError(std::string m) { return {StatusCode::kIoError, std::move(m)}; }

template <typename T>
class [[nodiscard]] StatusOr {
 public:
  StatusOr(Status status) : status_(std::move(status)) { assert(!status_.ok()); }  // NOLINT
  StatusOr(T value) : value_(std::move(value)) {}                                 // NOLINT

  bool ok() const { return status_.ok(); }
  const Status& status() const { return status_; }
  T& value() & { assert(ok()); return *value_; }
  const T& value() const& { assert(ok()); return *value_; }
  T&& value() && { assert(ok()); return std::move(*value_); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }

 private:
  Status status_;
  std::optional<T> value_;
};

}  // namespace lodsmith

#define LODSMITH_CONCAT_INNER(a, b) a##b
#define LODSMITH_CONCAT(a, b) LODSMITH_CONCAT_INNER(a, b)

#define RETURN_IF_ERROR(expr)                      \
  do {                                             \
    ::lodsmith::Status _st = (expr);               \
    if (!_st.ok()) return _st;                     \
  } while (0)

#define ASSIGN_OR_RETURN_IMPL(tmp, lhs, expr) \
  auto tmp = (expr);                          \
  if (!tmp.ok()) return tmp.status();         \
  lhs = std::move(tmp).value()

#define ASSIGN_OR_RETURN(lhs, expr) ASSIGN_OR_RETURN_IMPL(LODSMITH_CONCAT(_sor_, __LINE__), lhs, expr)
