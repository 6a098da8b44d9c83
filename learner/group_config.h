// What a learner process needs to know to be one rank of a learner group (learner/group.h runs
// the group): rank 0's address, the group's size, this rank, the timeout and the shared secret;
// and their validation. No LibTorch: the CLI and the server's configuration include this.
#pragma once

#include <string>
#include <utility>

namespace macmappo::learner {

struct GroupConfig {
  std::string address;     // tcp://HOST:PORT where rank 0 serves the store; port 0 (rank 0 only): a free one
  int size = 1;            // ranks, >= 1 (1: no group)
  int rank = 0;            // this process, in [0, size)
  double timeout_s = 60.0; // bound on joining and on every collective [s]
  // the group's shared secret (--group-secret; "": none): every rank proves it when it joins and
  // rank 0 proves it back; a process without it is refused and the group waits on for the rank
  std::string secret;
  bool enabled() const { return size > 1; }
};

// Throws std::invalid_argument naming the flag and what is allowed.
void ValidateGroupConfig(const GroupConfig& g);

// tcp://HOST:PORT -> (HOST, PORT) (brackets around an IPv6 host dropped); throws
// std::invalid_argument naming --group and the form expected.
std::pair<std::string, int> ParseGroupAddress(const std::string& a);

}  // namespace macmappo::learner
