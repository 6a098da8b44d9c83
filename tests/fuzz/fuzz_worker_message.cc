// The learner's PULL socket: any bytes, decoded against the task spec (and without one).
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "common/codec.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const macmappo::common::TaskSpec spec = macmappo::fuzz::Spec();
  static macmappo::common::WorkerMessageDecoded out;  // reused, as the learner reuses it
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  const std::string why = macmappo::common::DecodeWorkerMessage(bytes, &spec, out);
  // a message either decodes completely or is refused with a reason and nothing half-filled
  if (!why.empty() && (out.rollout || out.heartbeat || out.goodbye)) __builtin_trap();
  macmappo::common::WorkerMessageDecoded no_spec;
  (void)macmappo::common::DecodeWorkerMessage(bytes, nullptr, no_spec);
  return 0;
}
