// The macmappo CLI: git-style subcommands registered by each library. Exit codes: 0 ok,
// 1 runtime failure, 2 bad usage (flags, config, key=value overrides).
#include <malloc.h>

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <stdexcept>

#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "actor/cli/commands.h"
#include "bench/commands.h"
#include "app/plot_command.h"
#include "app/render_command.h"
#include "app/run_commands.h"

int main(int argc, char** argv) {
  // glibc's defaults return freed memory to the kernel eagerly and mmap every block over 128 KiB
  // afresh; LibTorch's per-call tensors and the wire batches then pay for page faults on every
  // update and batch (measured: learning-on throughput doubles with these, docs/benchmarks.md).
  // Memory stays with the process instead: RSS holds at its high-water mark.
  mallopt(M_MMAP_THRESHOLD, 64 << 20);
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
  mallopt(M_TOP_PAD, 16 << 20);
  // LibTorch takes its AVX2 kernels on a CPU with AVX-512 unless told otherwise; its AVX-512 ones
  // run tanh and its gradient about 1.8x faster and lift learning-on throughput by ~20%
  // (docs/benchmarks.md). Chosen before the first LibTorch call (it reads this once), only when
  // the CPU has every extension those kernels use, and never over the user's own choice.
  if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
      __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512dq")) {
    setenv("ATEN_CPU_CAPABILITY", "avx512", /*overwrite=*/0);
  }
  // logs go to stderr; stdout is only for each command's output
  spdlog::set_default_logger(spdlog::stderr_color_mt("macmappo"));
  spdlog::set_pattern("[%H:%M:%S.%e] [%^%l%$] %v");

  CLI::App app{"macmappo: Macro-Action MAPPO on the Multi-Agent Particle Environments"};
  app.require_subcommand(1);
  app.fallthrough(false);
  int exit_code = 0;
  macmappo::actor::RegisterActorCommands(app, exit_code);
  macmappo::bench::RegisterBenchCommands(app, exit_code);
  macmappo::app::RegisterRunCommands(app, exit_code);
  macmappo::app::RegisterEvalCommands(app, exit_code);
  macmappo::app::RegisterPlotCommand(app, exit_code);
  macmappo::app::RegisterRenderCommand(app, exit_code);

  macmappo::app::SetCommandLine(argc, argv);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  } catch (const std::invalid_argument& e) {
    spdlog::error("{}", e.what());
    return 2;
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    return 1;
  }
  return exit_code;
}
