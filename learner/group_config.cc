#include "learner/group_config.h"

#include <stdexcept>

namespace macmappo::learner {

void ValidateGroupConfig(const GroupConfig& g) {
  if (g.size < 1 || g.size > 1024) {
    throw std::invalid_argument("--group-size " + std::to_string(g.size) + ": allowed 1 to 1024");
  }
  if (g.rank < 0 || g.rank >= g.size) {
    throw std::invalid_argument("--rank " + std::to_string(g.rank) + ": allowed 0 to --group-size - 1 (" +
                                std::to_string(g.size - 1) + ")");
  }
  if (!(g.timeout_s >= 1.0 && g.timeout_s <= 86400.0)) {
    throw std::invalid_argument("--group-timeout " + std::to_string(g.timeout_s) + ": allowed 1 to 86400 s");
  }
  if (!g.enabled()) return;
  const auto [host, port] = ParseGroupAddress(g.address);
  if (port == 0 && g.rank != 0) {
    throw std::invalid_argument("--group " + g.address + ": port 0 (any free port) is for rank 0 only; give the "
                                "other ranks the port rank 0 logged");
  }
}

std::pair<std::string, int> ParseGroupAddress(const std::string& a) {
  const std::string bad = "--group '" + a + "': expected tcp://HOST:PORT (rank 0's host and a port for the group's store)";
  if (a.rfind("tcp://", 0) != 0) throw std::invalid_argument(bad);
  const std::string rest = a.substr(6);
  const size_t colon = rest.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == rest.size()) throw std::invalid_argument(bad);
  std::string host = rest.substr(0, colon);
  if (host.size() > 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  const std::string port = rest.substr(colon + 1);
  if (port.find_first_not_of("0123456789") != std::string::npos || port.size() > 5) throw std::invalid_argument(bad);
  const int p = std::stoi(port);
  if (p > 65535) throw std::invalid_argument(bad);
  return {host, p};
}

}  // namespace macmappo::learner
