#include "actor/env/numpy_rng.h"

#include <array>

namespace macmappo::actor::env {
namespace {

// SeedSequence hashing constants (numpy/random/bit_generator.pyx)
constexpr uint32_t kInitA = 0x43b0d7e5;
constexpr uint32_t kMultA = 0x931e8875;
constexpr uint32_t kInitB = 0x8b51f9dd;
constexpr uint32_t kMultB = 0x58f38ded;
constexpr uint32_t kMixMultL = 0xca01f9dd;
constexpr uint32_t kMixMultR = 0x4973f715;
constexpr int kXShift = 16;
constexpr int kPoolSize = 4;

uint32_t HashMix(uint32_t value, uint32_t& hash_const) {
  value ^= hash_const;
  hash_const *= kMultA;
  value *= hash_const;
  value ^= value >> kXShift;
  return value;
}

uint32_t Mix(uint32_t x, uint32_t y) {
  uint32_t result = kMixMultL * x - kMixMultR * y;
  result ^= result >> kXShift;
  return result;
}

// SeedSequence(seed).generate_state(4, uint64): four 64-bit words.
std::array<uint64_t, 4> SeedSequenceState(uint64_t seed) {
  // entropy as little-endian 32-bit words; 0 is one zero word
  std::array<uint32_t, 2> entropy{static_cast<uint32_t>(seed), static_cast<uint32_t>(seed >> 32)};
  const int n_entropy = (seed >> 32) != 0 ? 2 : 1;

  // mix_entropy: fill the pool, then mix every word into every other
  std::array<uint32_t, kPoolSize> pool{};
  uint32_t hash_const = kInitA;
  for (int i = 0; i < kPoolSize; ++i) {
    pool[i] = HashMix(i < n_entropy ? entropy[i] : 0u, hash_const);
  }
  for (int src = 0; src < kPoolSize; ++src) {
    for (int dst = 0; dst < kPoolSize; ++dst) {
      if (src != dst) pool[dst] = Mix(pool[dst], HashMix(pool[src], hash_const));
    }
  }

  // generate_state: 8 uint32 words cycling over the pool, viewed as 4 little-endian uint64
  std::array<uint32_t, 8> words{};
  uint32_t hash_b = kInitB;
  for (int i = 0; i < 8; ++i) {
    uint32_t v = pool[i % kPoolSize];
    v ^= hash_b;
    hash_b *= kMultB;
    v *= hash_b;
    v ^= v >> kXShift;
    words[i] = v;
  }
  std::array<uint64_t, 4> out{};
  for (int i = 0; i < 4; ++i) {
    out[i] = static_cast<uint64_t>(words[2 * i]) | (static_cast<uint64_t>(words[2 * i + 1]) << 32);
  }
  return out;
}

constexpr Uint128 Make128(uint64_t high, uint64_t low) {
  return (static_cast<Uint128>(high) << 64) | low;
}

// PCG_DEFAULT_MULTIPLIER_128
constexpr Uint128 kPcgMultiplier =
    Make128(2549297995355413924ULL, 4865540595714422341ULL);

}  // namespace

NumpyRng::NumpyRng(uint64_t seed) { Seed(seed); }

void NumpyRng::Seed(uint64_t seed) {
  // pcg64_set_seed(state, seed = words[0..1], inc = words[2..3]) -> pcg_setseq_128_srandom_r
  const std::array<uint64_t, 4> w = SeedSequenceState(seed);
  const Uint128 initstate = Make128(w[0], w[1]);
  const Uint128 initseq = Make128(w[2], w[3]);
  state_ = 0;
  inc_ = (initseq << 1) | 1;
  state_ = state_ * kPcgMultiplier + inc_;
  state_ += initstate;
  state_ = state_ * kPcgMultiplier + inc_;
  has_uint32_ = false;
  uinteger_ = 0;
}

uint64_t NumpyRng::NextUint64() {
  // step, then XSL-RR output of the new state
  state_ = state_ * kPcgMultiplier + inc_;
  const uint64_t xored = static_cast<uint64_t>(state_ >> 64) ^ static_cast<uint64_t>(state_);
  const unsigned rot = static_cast<unsigned>(state_ >> 122);
  return (xored >> rot) | (xored << ((64 - rot) & 63));
}

uint32_t NumpyRng::NextUint32() {
  if (has_uint32_) {
    has_uint32_ = false;
    return uinteger_;
  }
  const uint64_t next = NextUint64();
  has_uint32_ = true;
  uinteger_ = static_cast<uint32_t>(next >> 32);
  return static_cast<uint32_t>(next & 0xffffffffULL);
}

double NumpyRng::NextDouble() {
  return static_cast<double>(NextUint64() >> 11) * (1.0 / 9007199254740992.0);
}

double NumpyRng::Uniform(double lo, double hi) { return lo + (hi - lo) * NextDouble(); }

uint32_t NumpyRng::Integers(uint32_t n) {
  // buffered_bounded_lemire_uint32 with rng = n - 1, rng_excl = n
  const uint32_t rng_excl = n;
  uint64_t m = static_cast<uint64_t>(NextUint32()) * rng_excl;
  uint32_t leftover = static_cast<uint32_t>(m & 0xffffffffULL);
  if (leftover < rng_excl) {
    const uint32_t threshold = static_cast<uint32_t>((0xffffffffULL - (n - 1)) % rng_excl);
    while (leftover < threshold) {
      m = static_cast<uint64_t>(NextUint32()) * rng_excl;
      leftover = static_cast<uint32_t>(m & 0xffffffffULL);
    }
  }
  return static_cast<uint32_t>(m >> 32);
}

}  // namespace macmappo::actor::env
