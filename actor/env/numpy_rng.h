// A bit-exact port of numpy's default generator as MPE uses it:
// numpy.random.Generator(PCG64(SeedSequence(seed))) with `uniform` and bounded `integers`.
// Sources: numpy/random/bit_generator.pyx (SeedSequence), numpy/random/src/pcg64/pcg64.h
// (PCG64 XSL-RR 128/64), numpy/random/src/distributions/distributions.c (random_standard_uniform,
// buffered_bounded_lemire_uint32). Verified against the golden traces' reset seeds.
#pragma once

#include <cstdint>

namespace macmappo::actor::env {

// 128-bit unsigned arithmetic (GCC/Clang extension) for the PCG64 state.
__extension__ typedef unsigned __int128 Uint128;

// One PCG64 stream seeded through numpy's SeedSequence. Single-threaded; no allocation.
class NumpyRng {
 public:
  // Seeds like `numpy.random.default_rng(seed)` (SeedSequence entropy = seed, no spawn key).
  explicit NumpyRng(uint64_t seed = 0);

  // Re-seeds in place, as the constructor does.
  void Seed(uint64_t seed);

  // Next raw 64-bit output (PCG64 step, then XSL-RR output).
  uint64_t NextUint64();

  // Next 32-bit output: the low half of a 64-bit draw, then its buffered high half.
  uint32_t NextUint32();

  // Uniform double in [0, 1): (next64 >> 11) * 2^-53.
  double NextDouble();

  // `rng.uniform(lo, hi)`: lo + (hi - lo) * NextDouble().
  double Uniform(double lo, double hi);

  // `rng.integers(0, n)` / `rng.choice(n items)` for 1 <= n < 2^32 (Lemire's bounded method on
  // 32-bit draws, as numpy does for ranges below 2^32).
  uint32_t Integers(uint32_t n);

 private:
  Uint128 state_ = 0;
  Uint128 inc_ = 0;
  bool has_uint32_ = false;
  uint32_t uinteger_ = 0;
};

}  // namespace macmappo::actor::env
