// The learner group's shared secret: how a rank proves it belongs to the group when it joins, and
// rank 0 proves the same back (HMAC-SHA256 from libsodium over the join's nonces). It keeps a
// process without the secret out of the group; it does not encrypt or authenticate the store's
// or Gloo's traffic afterwards (docs/distributed.md says what is and is not protected).
#pragma once

#include <string>

namespace macmappo::learner {

// The secret in `path` (trailing white space dropped). Throws std::invalid_argument naming the
// file when it cannot be read or holds fewer than 16 bytes.
std::string ReadGroupSecret(const std::string& path);

// `bytes` random bytes, hex-encoded (libsodium's randombytes).
std::string RandomHex(size_t bytes);

// HMAC-SHA256 of `message` under `secret`, hex-encoded.
std::string GroupProof(const std::string& secret, const std::string& message);

// Constant-time equality of two proofs.
bool SameProof(const std::string& a, const std::string& b);

}  // namespace macmappo::learner
