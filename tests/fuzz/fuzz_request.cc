// The learner's REP socket: config requests and hellos (with their task specs).
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "common/codec.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  macmappo::common::RequestDecoded out;
  (void)macmappo::common::DecodeRequest(std::string_view(reinterpret_cast<const char*>(data), size), out);
  return 0;
}
