#pragma once

// GCC function multiversioning for the hand-vectorized kernels: one clone per listed target,
// chosen at load time by an ifunc resolver. Sanitizer builds (cmake -DMACMAPPO_SANITIZE=...) define
// MACMAPPO_NO_TARGET_CLONES: the resolvers run before the sanitizer's runtime is up and crash, so
// there the kernels build once, for the baseline target, and are instrumented like the rest.
#if defined(MACMAPPO_NO_TARGET_CLONES)
#define MACMAPPO_TARGET_CLONES(...)
#else
#define MACMAPPO_TARGET_CLONES(...) __attribute__((target_clones(__VA_ARGS__)))
#endif

// Always inlined: the small helpers of the kernels above (each clone inlines its own copy).
#define MACMAPPO_INLINE inline __attribute__((always_inline))
