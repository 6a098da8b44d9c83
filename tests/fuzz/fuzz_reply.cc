// A worker's REQ socket: the learner's replies (run config, weights).
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "common/codec.h"
#include "common/weights_blob.h"

#include <stdexcept>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  macmappo::common::ReplyDecoded out;
  if (!macmappo::common::DecodeReply(std::string_view(reinterpret_cast<const char*>(data), size), out).empty()) return 0;
  // the worker then parses the actor weights it carries
  if (out.hello) {
    try {
      (void)macmappo::common::WeightsBlob::Parse(out.hello->weights.actor_blob);
    } catch (const std::invalid_argument&) {
    }
  }
  return 0;
}
