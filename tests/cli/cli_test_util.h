// Runs the built `macmappo` binary and captures its output, for CLI tests.
#pragma once

#include <cstdio>
#include <string>
#include <sys/wait.h>

namespace macmappo::testing {

struct CliResult {
  int exit_code = -1;   // process exit status, or -1 when it did not exit normally
  std::string output;   // stdout and stderr together
};

// Runs `[PREFIX] macmappo ARGS` through /bin/sh with stderr merged into stdout (PREFIX: e.g.
// "ip netns exec NS").
inline CliResult RunCli(const std::string& args, const std::string& prefix = "") {
  CliResult r;
  const std::string cmd = prefix + " " + std::string(MACMAPPO_CLI_PATH) + " " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  if (p == nullptr) return r;
  char buf[4096];
  size_t n = 0;
  while ((n = fread(buf, 1, sizeof(buf), p)) > 0) r.output.append(buf, n);
  const int status = pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

// The first line of `output` that starts with '{' (a command's JSON result; logs go to stderr,
// which RunCli merges), or "" when there is none.
inline std::string JsonLine(const std::string& output) {
  size_t at = output.rfind("\n{", std::string::npos);
  at = output.rfind('{', 0) == 0 ? 0 : (at == std::string::npos ? at : at + 1);
  if (at == std::string::npos) return "";
  const size_t end = output.find('\n', at);
  return output.substr(at, end == std::string::npos ? std::string::npos : end - at);
}

}  // namespace macmappo::testing
