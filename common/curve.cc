#include "common/curve.h"

#include <sys/stat.h>
#include <zmq.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <stdexcept>

namespace macmappo::common {
namespace {

namespace fs = std::filesystem;

// key=value lines of a key file; lines starting with '#' are comments.
std::map<std::string, std::string> ReadKeyFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::invalid_argument("key file '" + path + "': cannot be read");
  std::map<std::string, std::string> kv;
  std::string line;
  while (std::getline(in, line)) {
    const auto trim = [](std::string s) {
      s.erase(0, s.find_first_not_of(" \t\r"));
      s.erase(s.find_last_not_of(" \t\r") + 1);
      return s;
    };
    line = trim(line);
    if (line.empty() || line[0] == '#') continue;  // (Z85 itself uses '#' and '=')
    const size_t eq = line.find('=');
    if (eq == std::string::npos) {
      throw std::invalid_argument("key file '" + path + "': line '" + line + "' is not key=value");
    }
    kv[trim(line.substr(0, eq))] = trim(line.substr(eq + 1));
  }
  return kv;
}

std::string Field(const std::map<std::string, std::string>& kv, const std::string& key, const std::string& path) {
  const auto it = kv.find(key);
  if (it == kv.end()) throw std::invalid_argument("key file '" + path + "': no '" + key + "=' line");
  CheckZ85Key(it->second, "key file '" + path + "': " + key);
  return it->second;
}

}  // namespace

bool CurveAvailable() { return zmq_has("curve") != 0; }

void CheckZ85Key(const std::string& key, const std::string& what) {
  uint8_t raw[32];
  if (key.size() != 40 || zmq_z85_decode(raw, key.c_str()) == nullptr) {
    throw std::invalid_argument(what + " is not a CURVE key (40 characters of Z85, as `macmappo keygen` writes)");
  }
}

CurveKeyPair GenerateCurveKeyPair() {
  if (!CurveAvailable()) throw std::runtime_error("this libzmq was built without CURVE (libsodium)");
  char pub[41] = {}, sec[41] = {};
  if (zmq_curve_keypair(pub, sec) != 0) throw std::runtime_error("zmq_curve_keypair failed");
  return {pub, sec};
}

void WriteCurveKeyFiles(const std::string& prefix, const CurveKeyPair& keys, bool force) {
  const std::string key_path = prefix + ".key", pub_path = prefix + ".pub";
  for (const std::string& p : {key_path, pub_path}) {
    if (!force && fs::exists(p)) throw std::runtime_error("'" + p + "' exists (--force overwrites it)");
  }
  const fs::path dir = fs::path(key_path).parent_path();
  if (!dir.empty()) fs::create_directories(dir);
  {
    // created with 0600 before the secret is written
    std::ofstream(key_path, std::ios::trunc).close();
    if (::chmod(key_path.c_str(), S_IRUSR | S_IWUSR) != 0) {
      throw std::runtime_error("cannot restrict '" + key_path + "' to its owner");
    }
    std::ofstream out(key_path, std::ios::trunc);
    out << "# macmappo CURVE key pair: keep this file secret (mode 0600)\n"
        << "public=" << keys.public_key << "\nsecret=" << keys.secret_key << "\n";
    if (!out) throw std::runtime_error("cannot write '" + key_path + "'");
  }
  WriteCurvePublicFile(pub_path, keys.public_key);
}

void WriteCurvePublicFile(const std::string& path, const std::string& public_key) {
  std::ofstream out(path, std::ios::trunc);
  out << "# macmappo CURVE public key\npublic=" << public_key << "\n";
  if (!out) throw std::runtime_error("cannot write '" + path + "'");
}

CurveKeyPair ReadCurveSecretFile(const std::string& path) {
  const auto kv = ReadKeyFile(path);
  CurveKeyPair k{Field(kv, "public", path), Field(kv, "secret", path)};
  char derived[41] = {};
  if (zmq_curve_public(derived, k.secret_key.c_str()) != 0 || k.public_key != derived) {
    throw std::invalid_argument("key file '" + path + "': its public key does not belong to its secret key");
  }
  return k;
}

std::string ReadCurvePublicFile(const std::string& path) { return Field(ReadKeyFile(path), "public", path); }

std::vector<std::string> ReadCurveAllowList(const std::string& path) {
  std::vector<std::string> keys;
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(path)) {
      if (e.is_regular_file() && e.path().extension() == ".pub") files.push_back(e.path());
    }
    std::sort(files.begin(), files.end());
    for (const fs::path& f : files) keys.push_back(ReadCurvePublicFile(f.string()));
    if (keys.empty()) throw std::invalid_argument("allow-list directory '" + path + "' holds no *.pub files");
  } else {
    keys.push_back(ReadCurvePublicFile(path));
  }
  return keys;
}

}  // namespace macmappo::common
