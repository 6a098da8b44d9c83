// ZeroMQ CURVE keys: generating, writing and reading key files, and the learner's allow-list.
// Keys are Z85 text (40 characters, 32 bytes). Key files are key=value text:
//   NAME.key   public=... and secret=...   (mode 0600; the secret never leaves the machine)
//   NAME.pub   public=...                  (give this to the other side)
// An allow-list is one .pub file, or a directory whose *.pub files are all read.
#pragma once

#include <string>
#include <vector>

namespace macmappo::common {

struct CurveKeyPair {
  std::string public_key;  // Z85, 40 characters
  std::string secret_key;  // Z85, 40 characters
};

// True when this libzmq was built with CURVE (libsodium).
bool CurveAvailable();

// A new key pair from libzmq's CSPRNG. Throws std::runtime_error when CURVE is unavailable.
CurveKeyPair GenerateCurveKeyPair();

// Writes PREFIX.key (mode 0600) and PREFIX.pub; refuses to overwrite unless `force`.
// Throws std::runtime_error naming the file.
void WriteCurveKeyFiles(const std::string& prefix, const CurveKeyPair& keys, bool force);

// Writes a .pub file holding `public_key` (overwrites).
void WriteCurvePublicFile(const std::string& path, const std::string& public_key);

// Reads a .key file (both keys, checked to belong together). Throws std::invalid_argument naming
// the file and what is wrong.
CurveKeyPair ReadCurveSecretFile(const std::string& path);

// Reads the public key of a .pub (or .key) file. Throws std::invalid_argument naming the file.
std::string ReadCurvePublicFile(const std::string& path);

// The public keys of an allow-list: one file, or every *.pub file of a directory (at least one).
// Throws std::invalid_argument naming the path.
std::vector<std::string> ReadCurveAllowList(const std::string& path);

// Throws std::invalid_argument unless `key` is 40 characters of valid Z85; `what` names it.
void CheckZ85Key(const std::string& key, const std::string& what);

}  // namespace macmappo::common
