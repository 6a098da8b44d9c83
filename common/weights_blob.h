// The actor weights the learner broadcasts: a flat, versioned blob (no LibTorch needed to read
// or write it, so it can be checked and fuzzed on its own).
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace macmappo::common {

// Actor weights at one policy version, as sent from learner to workers.
struct WeightsBlob {
  int64_t version = 0;                      // policy version, grows by one per update
  std::vector<std::string> roles;           // role names, in PolicyBank order
  std::vector<std::vector<float>> params;   // per role, FlattenParameters order

  // Serializes to bytes ("MMW1" magic, little-endian).
  std::string Serialize() const;
  // Parses bytes; throws std::invalid_argument on a bad magic, truncation or absurd sizes.
  static WeightsBlob Parse(std::string_view bytes);
};

}  // namespace macmappo::common
