#include "common/check.h"

#include <cstdio>
#include <cstdlib>

namespace macmappo::common {

CheckFailure::CheckFailure(const char* file, int line, const char* condition) {
  stream_ << file << ":" << line << ": check failed: " << condition << ": ";
}

CheckFailure::~CheckFailure() {
  // stderr directly: spdlog may itself be the thing that broke
  std::fprintf(stderr, "%s\n", stream_.str().c_str());
  std::fflush(stderr);
  std::abort();
}

}  // namespace macmappo::common
