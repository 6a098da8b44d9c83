# macmappo::learner_nets — the LibTorch networks the learner trains (actors, critics, the critic
# ensemble, the policy bank) and their fused kernels. Only targets that need LibTorch link it.
macmappo_add_library(learner_nets
  act_norm.cc
  dense_blocks.cc
  networks.cc
  norm_rows.cc
  policy_bank.cc
  tanh_rows.cc
)
# libxsmm (Debian's static build): JIT small-matrix kernels for the fused dense layers; its
# fallback for large products is the system BLAS's sgemm_
find_package(PkgConfig REQUIRED)
pkg_check_modules(XSMM REQUIRED IMPORTED_TARGET libxsmm)
find_library(MACMAPPO_BLAS blas REQUIRED)
target_link_libraries(macmappo_learner_nets PUBLIC macmappo::common_policy ${TORCH_LIBRARIES}
                      PRIVATE PkgConfig::XSMM ${MACMAPPO_BLAS})
# the fused activation + LayerNorm's row loops (norm_rows.cc) and the block loops that inline the
# bias rows (act_norm.cc): `omp simd` vectorizes their sums (no OpenMP runtime)
# -Wno-psabi: the row sums pass 64-byte vectors between always-inline helpers (no ABI crossed)
set_source_files_properties(act_norm.cc norm_rows.cc PROPERTIES COMPILE_OPTIONS "-fopenmp-simd;-Wno-psabi")
# tanh's division as a reciprocal estimate + Newton step (tanh_rows.cc says why)
set_source_files_properties(tanh_rows.cc PROPERTIES COMPILE_OPTIONS
  "-fopenmp-simd;-funsafe-math-optimizations;-ffinite-math-only;-fno-trapping-math;-mrecip")
