#include "common/weights_blob.h"

#include <cstring>
#include <stdexcept>

namespace macmappo::common {
namespace {

constexpr char kMagic[4] = {'M', 'M', 'W', '1'};
constexpr uint64_t kMaxBlobFloats = uint64_t{1} << 28;  // 1 GiB of floats: far above any MLP here

template <typename T>
void Put(std::string& out, const T& v) {
  out.append(reinterpret_cast<const char*>(&v), sizeof(T));
}

template <typename T>
T Get(std::string_view& in) {
  if (in.size() < sizeof(T)) throw std::invalid_argument("weights blob truncated");
  T v;
  std::memcpy(&v, in.data(), sizeof(T));
  in.remove_prefix(sizeof(T));
  return v;
}

}  // namespace

std::string WeightsBlob::Serialize() const {
  std::string out(kMagic, 4);
  Put<int64_t>(out, version);
  Put<uint32_t>(out, static_cast<uint32_t>(roles.size()));
  for (size_t r = 0; r < roles.size(); ++r) {
    Put<uint32_t>(out, static_cast<uint32_t>(roles[r].size()));
    out += roles[r];
    Put<uint64_t>(out, params[r].size());
    out.append(reinterpret_cast<const char*>(params[r].data()), params[r].size() * sizeof(float));
  }
  return out;
}

WeightsBlob WeightsBlob::Parse(std::string_view in) {
  if (in.size() < 4 || std::memcmp(in.data(), kMagic, 4) != 0) {
    throw std::invalid_argument("weights blob: bad magic (expected MMW1)");
  }
  in.remove_prefix(4);
  WeightsBlob b;
  b.version = Get<int64_t>(in);
  const uint32_t n = Get<uint32_t>(in);
  if (n > 1024) throw std::invalid_argument("weights blob: " + std::to_string(n) + " roles");
  for (uint32_t r = 0; r < n; ++r) {
    const uint32_t len = Get<uint32_t>(in);
    if (len > in.size()) throw std::invalid_argument("weights blob truncated (role name)");
    b.roles.emplace_back(in.substr(0, len));
    in.remove_prefix(len);
    const uint64_t count = Get<uint64_t>(in);
    if (count > kMaxBlobFloats || count * sizeof(float) > in.size()) {
      throw std::invalid_argument("weights blob truncated (role " + b.roles.back() + ")");
    }
    std::vector<float> p(count);
    if (count > 0) std::memcpy(p.data(), in.data(), count * sizeof(float));  // (data() may be null)
    in.remove_prefix(count * sizeof(float));
    b.params.push_back(std::move(p));
  }
  if (!in.empty()) throw std::invalid_argument("weights blob has trailing bytes");
  return b;
}

}  // namespace macmappo::common
