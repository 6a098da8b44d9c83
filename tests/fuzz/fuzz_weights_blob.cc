// The actor weights inside a weights message; what parses must serialize back to the same bytes.
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string_view>

#include "common/weights_blob.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  try {
    const macmappo::common::WeightsBlob b = macmappo::common::WeightsBlob::Parse(bytes);
    if (b.Serialize() != bytes) __builtin_trap();
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
