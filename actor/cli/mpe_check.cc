#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <stdexcept>

#include <spdlog/spdlog.h>

#include "actor/cli/commands.h"
#include "actor/env/golden.h"

namespace macmappo::actor {

int RunMpeCheck(const std::string& dir, int verbose_failures) {
  namespace fs = std::filesystem;
  if (!fs::is_directory(dir)) {
    throw std::invalid_argument("--golden " + dir + ": not a directory");
  }
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.is_regular_file() && entry.path().extension() == ".json") files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  int passed = 0, failed = 0, traces = 0;
  for (const fs::path& f : files) {
    const std::string name = f.filename().string();
    try {
      const env::GoldenFileResult r = env::ReplayGoldenFile(f.string());
      ++traces;
      passed += r.episodes_passed;
      failed += r.episodes_failed;
      std::printf("%s: %s: %d episodes (%d discrete, %d continuous), %lld values: %d passed, %d failed\n",
                  name.c_str(), r.scenario.c_str(), r.episodes_passed + r.episodes_failed,
                  r.discrete_episodes, r.continuous_episodes,
                  static_cast<long long>(r.values_compared), r.episodes_passed, r.episodes_failed);
      const int shown = std::min<int>(verbose_failures, static_cast<int>(r.failures.size()));
      for (int i = 0; i < shown; ++i) std::printf("  %s\n", r.failures[i].c_str());
    } catch (const env::NotATraceError&) {
      std::printf("%s: skipped (not a trace file)\n", name.c_str());
    } catch (const std::exception& e) {
      // an unreadable or mismatched file counts as one failure and the check goes on
      ++failed;
      std::printf("%s: error: %s\n", name.c_str(), e.what());
    }
  }
  if (traces == 0 && failed == 0) {
    throw std::runtime_error("no golden trace files (*.json with \"episodes\") in " + dir);
  }
  std::printf("%d passed, %d failed\n", passed, failed);
  std::fflush(stdout);
  return failed == 0 ? 0 : 1;
}

}  // namespace macmappo::actor
