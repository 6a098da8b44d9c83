// Invariant checks for bugs (STYLE §5.1): RL_CHECK(cond) << "why" logs and aborts. Never caught.
#pragma once

#include <sstream>
#include <string>

namespace macmappo::common {

// Collects the streamed message of a failed check and aborts the process in its destructor.
// Only RL_CHECK constructs it; it is not thread-hostile (each failure owns its own instance).
class CheckFailure {
 public:
  // `file` and `line` locate the check; `condition` is its source text.
  CheckFailure(const char* file, int line, const char* condition);
  // Logs "file:line: check failed: condition: message" to stderr and calls std::abort().
  [[noreturn]] ~CheckFailure();

  // Appends `value` to the failure message.
  template <typename T>
  CheckFailure& operator<<(const T& value) {
    stream_ << value;
    return *this;
  }

 private:
  std::ostringstream stream_;
};

}  // namespace macmappo::common

// Aborts with a message when `cond` is false; stream extra context with <<.
#define RL_CHECK(cond) \
  if (cond) {          \
  } else               \
    ::macmappo::common::CheckFailure(__FILE__, __LINE__, #cond)
